"""Requests the service tests make again and again, and the checks of the one error shape."""

import json
import time

FAST = {"eps": 0.1}  # about a second per bake of the generated scenes on 2 cores


def scene_files(scene, options=None, name="scene.glb"):
    """The multipart parts of a scene upload (and its options)."""
    kind = "model/gltf-binary" if scene[:4] == b"glTF" else "model/gltf+json"
    files = {"scene": (name, scene, kind)}
    if options is not None:
        files["options"] = (None, json.dumps(options), "application/json")
    return files


def bake(server, scene, options=FAST, name="scene.glb", **kw):
    """POST /v1/bake (waits); the response."""
    return server.post("/v1/bake", files=scene_files(scene, options, name), **kw)


def submit(server, scene, options=FAST, **kw):
    """POST /v1/bakes; the bake's id (asserts 202)."""
    response = server.post("/v1/bakes", files=scene_files(scene, options), **kw)
    assert response.status_code == 202, response.text
    body = response.json()
    assert body["status_url"] == "/v1/bakes/" + body["id"]
    return body["id"]


def wait_finished(server, bake_id, timeout=60.0, **kw):
    """Polls GET /v1/bakes/{id} until done, failed or cancelled; the last status."""
    deadline = time.monotonic() + timeout
    while True:
        status = server.get("/v1/bakes/" + bake_id, **kw)
        assert status.status_code == 200, status.text
        body = status.json()
        if body["state"] in ("done", "failed", "cancelled"):
            return body
        assert time.monotonic() < deadline, f"bake {bake_id} still {body['state']}: {body}"
        time.sleep(0.1)


def assert_error(response, status, code=None, mentions=None):
    """The response is the one error shape with this status (and code, and text in message)."""
    assert response.status_code == status, (response.status_code, response.text[:2000])
    assert response.headers["Content-Type"].startswith("application/json"), response.headers
    body = response.json()
    assert set(body) == {"error"}, body
    error = body["error"]
    assert set(error) == {"code", "message", "details"}, error
    assert isinstance(error["message"], str) and error["message"], error
    assert isinstance(error["details"], dict), error
    if code is not None:
        assert error["code"] == code, error
    if mentions is not None:
        assert mentions.lower() in error["message"].lower(), error
    return error


def relative_close(a, b, rel=1e-3, floor=1e-6):
    """Largest |a - b| / max(|a|, |b|, floor) over two equal-length lists is at most `rel`."""
    assert len(a) == len(b), (len(a), len(b))
    worst = max((abs(x - y) / max(abs(x), abs(y), floor) for x, y in zip(a, b)), default=0.0)
    return worst <= rel, worst
