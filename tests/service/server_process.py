"""One running clusterbake-server process, for the service and client tests: started with
--port 0 and its own cache directory, ready once it has printed its "listening on" line, its
stderr (the access log) kept in order, stopped with SIGTERM (SIGKILL after a timeout).

The binary is $CLUSTERBAKE_SERVER (relative to the working directory), or
build/clusterbake-server in the repository this file is in.
"""

import json
import os
import re
import signal
import subprocess
import threading
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SERVER_BINARY = Path(os.environ.get("CLUSTERBAKE_SERVER", REPO / "build" / "clusterbake-server"))
if not SERVER_BINARY.is_absolute():
    SERVER_BINARY = (Path.cwd() / SERVER_BINARY).resolve()
LISTENING = re.compile(r"clusterbake-server: listening on (http://\S+):(\d+)")


class ServerProcess:
    def __init__(self, cache_dir, args=(), start_timeout=30.0):
        if not SERVER_BINARY.exists():
            raise RuntimeError(f"{SERVER_BINARY} does not exist: build the clusterbake-server "
                               "target first, or set CLUSTERBAKE_SERVER")
        self.cache_dir = Path(cache_dir)
        self.args = list(args)
        self.lines = []
        self._lock = threading.Lock()
        self._ready = threading.Event()
        self.base_url = None
        self.port = None
        self.process = subprocess.Popen(
            [str(SERVER_BINARY), "--port", "0", "--cache-dir", str(self.cache_dir), *self.args],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self._reader = threading.Thread(target=self._read_log, daemon=True)
        self._reader.start()
        if not self._ready.wait(start_timeout):
            self.stop(signal.SIGKILL)
            raise RuntimeError("the server did not print its listening line:\n" + self.log())

    def _read_log(self):
        for raw in self.process.stderr:
            line = raw.decode("utf-8", "replace").rstrip("\n")
            with self._lock:
                self.lines.append(line)
            match = LISTENING.search(line)
            if match and not self._ready.is_set():
                self.base_url = f"{match.group(1)}:{match.group(2)}"
                self.port = int(match.group(2))
                self._ready.set()

    @property
    def pid(self):
        return self.process.pid

    def log(self):
        with self._lock:
            return "\n".join(self.lines)

    def access_lines(self, path_part=""):
        """The decoded access lines whose path contains `path_part`."""
        out = []
        for line in self.log().splitlines():
            if line.startswith("access "):
                entry = json.loads(line[len("access "):])
                if path_part in entry.get("path", ""):
                    out.append(entry)
        return out

    def stop(self, sig=signal.SIGTERM, timeout=20.0):
        """Sends `sig` and waits; the exit code (SIGKILL after `timeout`)."""
        if self.process.poll() is None:
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join(5)
        return self.process.returncode

    def kill(self):
        return self.stop(signal.SIGKILL)
