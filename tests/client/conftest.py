"""Fixtures for the client tests: the real clusterbake-server binary on a free loopback port
(tests/service/server_process.py), the client package importable from client/
without a pip install, and a runner for the command line.

The binary is $CLUSTERBAKE_SERVER, or build/clusterbake-server in this repository.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CLIENT_DIR = REPO / "client"
SERVICE_TESTS = REPO / "tests" / "service"  # scenes.py: the generated test scenes (read only)
SHARED_SCENES = REPO.parent / "shared" / "scenes"

for path in (CLIENT_DIR, SERVICE_TESTS, Path(__file__).resolve().parent):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from clusterbake_client import Client  # noqa: E402
from server_process import ServerProcess  # noqa: E402


class Server(ServerProcess):
    """The server as the client tests use it: `url` is its base URL."""

    @property
    def url(self):
        return self.base_url


@pytest.fixture
def start_server(tmp_path):
    """A factory: start_server(*flags) -> Server, all stopped after the test."""
    servers = []

    def start(*args):
        server = Server(tmp_path / f"cache{len(servers)}", args)
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.stop()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A server shared by a test module: 2 workers, a 2 MiB upload cap."""
    instance = Server(tmp_path_factory.mktemp("cache"), ["--workers", "2", "--max-upload-mb", "2"])
    yield instance
    code = instance.stop()
    assert code == 0, "the server did not stop cleanly on SIGTERM:\n" + instance.log()[-4000:]


@pytest.fixture
def client(server):
    """A Client of the module's server, quick to poll."""
    with Client(server.url, poll_interval=0.05) as instance:
        yield instance


@pytest.fixture(scope="session")
def shared_scenes():
    if not SHARED_SCENES.is_dir():
        pytest.skip(f"{SHARED_SCENES} is absent: the shared scenes are not on this machine")
    return SHARED_SCENES


class CliResult:
    def __init__(self, completed):
        self.code = completed.returncode
        self.stdout = completed.stdout
        self.stderr = completed.stderr

    @property
    def json(self):
        lines = [line for line in self.stdout.splitlines() if line.strip()]
        assert len(lines) == 1, f"expected one JSON line on stdout, got: {self.stdout!r}"
        return json.loads(lines[0])

    def __repr__(self):
        return f"CliResult(code={self.code}, stdout={self.stdout[-2000:]!r}, " \
               f"stderr={self.stderr[-2000:]!r})"


def run_cli(*args, env=None, timeout=180, cwd=None):
    """`python3 -m clusterbake_client ARGS` with client/ on PYTHONPATH; a CliResult."""
    environment = dict(os.environ)
    environment.pop("CLUSTERBAKE_URL", None)
    environment.pop("CLUSTERBAKE_TOKEN", None)
    environment.update(env or {})
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(CLIENT_DIR)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    completed = subprocess.run([sys.executable, "-m", "clusterbake_client", *map(str, args)],
                               capture_output=True, text=True, env=environment, timeout=timeout,
                               cwd=cwd, stdin=subprocess.DEVNULL)
    return CliResult(completed)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def make_client(start_server):
    """A factory of Clients (quick to poll) that are closed before the servers stop, so that
    no idle keep-alive connection holds a stopping server up."""
    clients = []

    def make(url, **kw):
        kw.setdefault("poll_interval", 0.05)
        clients.append(Client(url, **kw))
        return clients[-1]

    yield make
    for instance in clients:
        instance.close()
