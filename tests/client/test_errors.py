"""Typed errors for each class of bad input the server answers, and the retries."""

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

import scenes
from clusterbake_client import (BadOptions, BadScene, BakeFailed, Busy,
                                ClusterbakeError, NotFound, ServerError, Unauthorized,
                                Unreachable)
from support import FAST, SLOW, write_glb, write_sidecar_gltf


def check(error, kind, status, code):
    assert type(error) is kind, repr(error)
    assert error.status == status and error.code == code, repr(error)
    assert isinstance(error.message, str) and error.message
    assert isinstance(error.details, dict)
    if status is not None:  # the server's own body is kept
        assert error.body["error"]["code"] == code


def test_invalid_gltf_is_bad_scene(client):
    broken = b'{"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": ' \
             b'{"POSITION": 7}}]}]}'
    with pytest.raises(BadScene) as caught:
        client.bake(broken, **FAST)
    check(caught.value, BadScene, 400, "invalid_gltf")
    assert "accessor 7" in caught.value.message
    with pytest.raises(BadScene) as caught:
        client.submit(b'{"asset": ', **FAST)
    check(caught.value, BadScene, 400, "invalid_gltf")


def test_not_gltf_is_415(client):
    with pytest.raises(BadScene) as caught:
        client.submit(b"hello, not a scene", **FAST)
    check(caught.value, BadScene, 415, "not_gltf")


def test_too_large_is_413(make_client, client, start_server):
    # The module's server takes 2 MiB.
    big = scenes.box_room(2) + b"\0" * ((2 << 20) + 1000)
    with pytest.raises(BadScene) as caught:
        client.upload(big)
    check(caught.value, BadScene, 413, "payload_too_large")
    capped = make_client(start_server("--max-triangles", "100").url)
    with pytest.raises(BadScene) as caught:
        capped.submit(scenes.box_room(4), **FAST)
    check(caught.value, BadScene, 413, "too_large")


def test_nothing_to_bake_is_422(client):
    meshes, materials = scenes.box_room_parts(3)
    del materials[1]["emissiveFactor"]
    dark = scenes.glb_bytes(*scenes.gltf_document(meshes, materials))
    with pytest.raises(BadScene) as caught:
        client.bake(dark, **FAST)
    check(caught.value, BadScene, 422, "nothing_to_bake")
    assert caught.value.details["reason"] == "no_light"


def test_invalid_options_from_the_server(client):
    with pytest.raises(BadOptions) as caught:
        client.submit(scenes.box_room(3), eps=5.0)  # the right type, out of range
    check(caught.value, BadOptions, 400, "invalid_options")
    assert caught.value.details["key"] == "eps"
    with pytest.raises(BadOptions) as caught:
        client.submit(scenes.box_room(3), emission={"Nope": [1, 1, 1]}, **FAST)
    check(caught.value, BadOptions, 400, "invalid_options")
    with pytest.raises(BadOptions) as caught:
        client.submit(scenes.box_room(3), no_such_key=1)
    check(caught.value, BadOptions, 400, "invalid_options")
    assert caught.value.details["key"] == "no_such_key"


@pytest.mark.parametrize("options, key", [
    ({"eps": "0.1"}, "eps"), ({"eps": True}, "eps"), ({"sharp": 1}, "sharp"),
    ({"sky": [1, 1]}, "sky"), ({"sky": "white"}, "sky"), ({"threads": 1.5}, "threads"),
    ({"emission": {"Lamp": 3}}, "emission"), ({"emission": [1, 2, 3]}, "emission"),
    ({"oracle": 3}, "oracle"), ({"probes": [[0, 0, 0]]}, "probes"),
])
def test_wrong_types_are_caught_before_sending(make_client, server, options, key):
    client = make_client(server.url)
    before = len(server.access_lines("/v1/bakes"))
    with pytest.raises(BadOptions) as caught:
        client.submit(scenes.box_room(2), options)
    check(caught.value, BadOptions, None, "invalid_options")
    assert caught.value.details == {"key": key, "local": True}
    assert len(server.access_lines("/v1/bakes")) == before, "it was sent anyway"


def test_right_types_pass(client):
    options = {"eps": 0.3, "sharp": True, "sky": (0.5, 0.5, 0.5), "threads": 1,
               "emission": {"Lamp": [5, 5, 5]}, "oracle": "error", "probes": [[0.5] * 6]}
    assert client.check_options(options)["sky"] == [0.5, 0.5, 0.5]
    assert client.bake(scenes.box_room(2), options=options).report["eps"] == 0.3


def test_local_scene_errors(client, tmp_path):
    with pytest.raises(BadScene) as caught:
        client.submit(tmp_path / "missing.glb")
    check(caught.value, BadScene, None, "local_unreadable")
    pytest.importorskip("pygltflib", reason="packing a .gltf with sidecar files needs pygltflib")
    path, _ = write_sidecar_gltf(tmp_path)
    (tmp_path / "room data.bin").unlink()
    with pytest.raises(BadScene) as caught:
        client.submit(path, **FAST)
    check(caught.value, BadScene, None, "local_missing_file")
    assert "room%20data.bin" in caught.value.message
    # Bytes of a .gltf with file references have no folder to find them in.
    with pytest.raises(BadScene) as caught:
        client.submit(path.read_bytes())
    check(caught.value, BadScene, None, "local_external_references")


def test_unauthorized(make_client, start_server):
    server = start_server("--token", "s3cret")
    assert make_client(server.url).health() == {"status": "ok"}  # /healthz needs no token
    for token in (None, "wrong"):
        with pytest.raises(Unauthorized) as caught:
            make_client(server.url, token=token).submit(scenes.box_room(2), **FAST)
        check(caught.value, Unauthorized, 401, "unauthorized")
    result = make_client(server.url, token="s3cret").bake(scenes.box_room(2), **FAST)
    assert result.glb[:4] == b"glTF"


def test_not_found(client):
    for call in (lambda: client.status("0" * 32), lambda: client.cancel("nope"),
                 lambda: client.result("0" * 32), lambda: client.relight("0" * 32, **FAST),
                 lambda: client.scene("f" * 32)):
        with pytest.raises(NotFound) as caught:
            call()
        check(caught.value, NotFound, 404, "not_found")


def test_job_timeout_is_a_failed_bake(make_client, start_server, tmp_path):
    server = start_server("--job-timeout-s", "1", "--workers", "1")
    client = make_client(server.url, poll_interval=0.1)
    with pytest.raises(BakeFailed) as caught:
        client.bake(write_glb(tmp_path / "big.glb", 20), SLOW)
    assert caught.value.code == "timeout" and caught.value.status is None
    assert len(caught.value.details["bake_id"]) == 32


def test_unreachable_after_retries(make_client):
    client = make_client("http://127.0.0.1:9", retries=2, backoff=0.05, timeout=2)
    started = time.monotonic()
    with pytest.raises(Unreachable) as caught:
        client.health()
    assert caught.value.code == "connection_failed" and caught.value.details["attempts"] == 3
    assert client.retry_count == 2 and time.monotonic() - started < 5


def test_full_queue_is_retried_until_there_is_room(make_client, start_server, tmp_path):
    server = start_server("--max-queue", "1", "--workers", "1")
    client = make_client(server.url, poll_interval=0.05)
    running = client.submit(write_glb(tmp_path / "big.glb", 20), SLOW)
    queued = client.submit(scenes.box_room(3), FAST)

    # No retries: Busy at once, with the server's body and Retry-After.
    impatient = make_client(server.url, retries=0)
    with pytest.raises(Busy) as caught:
        impatient.submit(scenes.box_room(2), FAST)
    check(caught.value, Busy, 429, "queue_full")
    assert int(caught.value.details["retry_after"]) >= 1
    assert caught.value.details["retry_after_s"] >= 1

    # With retries: the submit waits out the full queue (the slow bake is cancelled after a
    # second), then goes through.
    patient = make_client(server.url, retries=10, backoff=0.1, max_retry_after=1.0,
                     poll_interval=0.05)
    timer = threading.Timer(1.0, client.cancel, args=(running,))
    timer.start()
    try:
        result = patient.bake(scenes.box_room(2), FAST)
    finally:
        timer.cancel()
    assert result.report["triangles"] == 50
    assert patient.retry_count >= 1
    refused = [a for a in server.access_lines("/v1/bakes") if a["status"] == 429]
    assert len(refused) >= 1 + patient.retry_count  # the impatient one, and each retry
    assert client.wait(queued).state == "done"


# ---- a scripted server for the answers the real one gives only under duress -----------------

class Script(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, answers):
        self.answers = list(answers)  # (status, headers, body) per request, the last repeats
        self.times = []
        super().__init__(("127.0.0.1", 0), Handler)
        threading.Thread(target=self.serve_forever, daemon=True).start()

    @property
    def url(self):
        return f"http://127.0.0.1:{self.server_address[1]}"


class Handler(BaseHTTPRequestHandler):
    def do_GET(self):
        self.server.times.append(time.monotonic())
        status, headers, body = (self.server.answers.pop(0) if len(self.server.answers) > 1
                                 else self.server.answers[0])
        data = json.dumps(body).encode()
        self.send_response(status)
        for key, value in {"Content-Type": "application/json", **headers}.items():
            self.send_header(key, value)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, *args):
        pass


def error_body(code, message="scripted"):
    return {"error": {"code": code, "message": message, "details": {"n": 1}}}


@pytest.fixture
def script():
    servers = []

    def make(answers):
        servers.append(Script(answers))
        return servers[-1]

    yield make
    for s in servers:
        s.shutdown()
        s.server_close()


def test_503_retry_after_is_honoured(make_client, script):
    fake = script([(503, {"Retry-After": "1"}, error_body("shutting_down")),
                   (200, {}, {"status": "ok"})])
    client = make_client(fake.url, backoff=0.01)
    assert client.health() == {"status": "ok"}
    assert len(fake.times) == 2 and fake.times[1] - fake.times[0] >= 0.95


def test_busy_after_the_retries(make_client, script):
    fake = script([(503, {"Retry-After": "0"}, error_body("out_of_memory"))])
    client = make_client(fake.url, retries=3, backoff=0.01)
    with pytest.raises(Busy) as caught:
        client.health()
    check(caught.value, Busy, 503, "out_of_memory")
    assert caught.value.details["attempts"] == 4 and len(fake.times) == 4


def test_backoff_grows_with_jitter(make_client, script):
    fake = script([(429, {}, error_body("queue_full"))])
    client = make_client(fake.url, retries=4, backoff=0.1, max_backoff=10)
    with pytest.raises(Busy):
        client.health()
    gaps = [b - a for a, b in zip(fake.times, fake.times[1:])]
    assert len(gaps) == 4
    assert all(g <= 0.1 * 2 ** i + 0.2 for i, g in enumerate(gaps)), gaps  # full jitter


@pytest.mark.parametrize("status, code, kind", [
    (500, "internal", ServerError), (504, "timeout", ServerError),
    (409, "not_done", ClusterbakeError), (405, "method_not_allowed", ClusterbakeError),
])
def test_other_statuses(make_client, script, status, code, kind):
    fake = script([(status, {}, error_body(code))])
    client = make_client(fake.url, retries=3, backoff=0.01)
    with pytest.raises(kind) as caught:
        client.health()
    assert caught.value.status == status and caught.value.code == code
    assert caught.value.details == {"n": 1}
    assert len(fake.times) == 1, "only 429 and 503 are retried"


def test_result_before_done_is_a_conflict(make_client, start_server, tmp_path):
    from clusterbake_client import Conflict
    server = start_server("--workers", "1")
    client = make_client(server.url)
    job = client.submit(write_glb(tmp_path / "big.glb", 20), SLOW)
    with pytest.raises(Conflict) as caught:
        client.result(job)
    assert caught.value.status == 409 and caught.value.code == "not_done"
    client.cancel(job)
