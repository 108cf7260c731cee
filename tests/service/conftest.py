"""Fixtures for the service tests: the real clusterbake-server binary on a free loopback port.

The binary is $CLUSTERBAKE_SERVER, or build/clusterbake-server in the repository this file is
in. Each server gets its own cache directory under pytest's tmp_path unless a test gives one
(restarts share theirs), is started with --port 0, and is ready once it has printed its
"listening on" line; it is stopped (SIGTERM, then SIGKILL) after the test.
"""

import sys
from pathlib import Path

import pytest
import requests

REPO = Path(__file__).resolve().parents[2]
SHARED_SCENES = REPO.parent / "shared" / "scenes"

sys.path.insert(0, str(Path(__file__).resolve().parent))

from server_process import ServerProcess  # noqa: E402


class Server(ServerProcess):
    """A server with request helpers for the service tests."""

    # A new connection per request (no shared Session): tests call from many threads at once.
    def url(self, path):
        return self.base_url + path

    @staticmethod
    def _defaults(kw, timeout):
        kw.setdefault("timeout", timeout)
        # No idle keep-alive connections left behind: a stop would wait for them to time out.
        kw["headers"] = {"Connection": "close", **kw.get("headers", {})}

    def get(self, path, **kw):
        self._defaults(kw, 60)
        return requests.get(self.url(path), **kw)

    def post(self, path, **kw):
        self._defaults(kw, 120)
        return requests.post(self.url(path), **kw)

    def delete(self, path, **kw):
        self._defaults(kw, 60)
        return requests.delete(self.url(path), **kw)

    def peak_rss_kb(self):
        """VmHWM of the running server, kB (Linux)."""
        with open(f"/proc/{self.pid}/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
        return None

    def healthy(self):
        response = self.get("/healthz", timeout=10)
        return response.status_code == 200 and response.json() == {"status": "ok"}


def assert_no_sanitizer_report(server):
    """A server built with ASan/UBSan (CLUSTERBAKE_SANITIZE) said nothing about a fault."""
    log = server.log()
    for marker in ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:"):
        assert marker not in log, log[log.index(marker) - 200:][:6000]


@pytest.fixture
def start_server(tmp_path):
    """A factory: start_server(*flags, cache_dir=None) -> Server, all stopped after the test."""
    servers = []

    def start(*args, cache_dir=None):
        server = Server(cache_dir or tmp_path / f"cache{len(servers)}", args)
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.stop()
        assert_no_sanitizer_report(server)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A server shared by a test module: 2 workers, a 2 MiB upload cap."""
    instance = Server(tmp_path_factory.mktemp("cache"), ["--workers", "2", "--max-upload-mb", "2"])
    yield instance
    code = instance.stop()
    assert_no_sanitizer_report(instance)
    assert code == 0, "the server did not stop cleanly on SIGTERM:\n" + instance.log()[-4000:]


@pytest.fixture(scope="session")
def shared_scenes():
    if not SHARED_SCENES.is_dir():
        pytest.skip(f"{SHARED_SCENES} is absent: the shared scenes are not on this machine")
    return SHARED_SCENES
