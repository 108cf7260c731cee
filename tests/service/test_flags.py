"""The command line: --help, bad flags, and where it listens by default."""

import subprocess

from server_process import SERVER_BINARY


def run(*args):
    return subprocess.run([str(SERVER_BINARY), *args], capture_output=True, text=True, timeout=30)


def test_help_lists_every_flag():
    result = run("--help")
    assert result.returncode == 0, result.stderr
    for flag in ("--host", "--port", "--cache-dir", "--workers", "--max-queue", "--max-upload-mb",
                 "--max-triangles", "--job-timeout-s", "--token", "--cache-max-mb"):
        assert flag in result.stdout, flag


def test_bad_flags_exit_2_with_a_message(tmp_path):
    for args, mentions in ((["--port", "http"], "--port"), (["--workers", "0"], "--workers"),
                           (["--frobnicate", "1"], "unknown flag"), (["--port"], "needs a value")):
        result = run("--cache-dir", str(tmp_path), *args)
        assert result.returncode == 2, (args, result.stderr)
        assert mentions in result.stderr, (args, result.stderr)


def test_listens_on_localhost_by_default(start_server):
    server = start_server()
    assert server.base_url.startswith("http://127.0.0.1:")
    assert server.port > 0
