"""Bad input of every kind gets its status and the one error shape, and the server stays up."""

import json
import shutil
import struct
import subprocess

import pytest

import scenes
from helpers import FAST, assert_error, bake, scene_files


def glb_with(mutate):
    """A small lit box as a GLB after `mutate(doc, blob)` (a bytearray) has edited it."""
    meshes, materials = scenes.box_room_parts(2)
    doc, blob = scenes.gltf_document(meshes, materials)
    blob = bytearray(blob)
    mutate(doc, blob)
    return scenes.glb_bytes(doc, bytes(blob))


def gltf_with_uri(uri):
    meshes, materials = scenes.box_room_parts(2)
    doc, _ = scenes.gltf_document(meshes, materials)
    doc["buffers"][0]["uri"] = uri
    return json.dumps(doc).encode()


def nan_position(doc, blob):
    struct.pack_into("<f", blob, 0, float("nan"))


def index_out_of_range(doc, blob):
    view = doc["bufferViews"][doc["accessors"][1]["bufferView"]]
    struct.pack_into("<I", blob, view["byteOffset"] + 8, 9001)


def no_triangles(doc, blob):
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            prim["mode"] = 0  # POINTS: nothing to light


def no_light(doc, blob):
    for material in doc["materials"]:
        material.pop("emissiveFactor", None)


def garbage_json_chunk():
    text = b"{this is not json at all" + b" " * 3
    body = struct.pack("<II", len(text), scenes.CHUNK_JSON) + text
    return struct.pack("<III", scenes.GLB_MAGIC, 2, 12 + len(body)) + body


CASES = {
    "truncated_glb": (lambda: scenes.box_room(3)[:700], 400, "invalid_gltf"),
    "garbage_json_chunk": (garbage_json_chunk, 400, "invalid_gltf"),
    "file_uri": (lambda: gltf_with_uri("file:///etc/passwd"), 400, "invalid_gltf"),
    "parent_dir_uri": (lambda: gltf_with_uri("../../../etc/passwd"), 400, "invalid_gltf"),
    "nan_position": (lambda: glb_with(nan_position), 400, "invalid_gltf"),
    "index_out_of_range": (lambda: glb_with(index_out_of_range), 400, "invalid_gltf"),
    "no_triangles": (lambda: glb_with(no_triangles), 422, "nothing_to_bake"),
    "no_light": (lambda: glb_with(no_light), 422, "nothing_to_bake"),
    "not_gltf": (lambda: b"\x89PNG\r\n\x1a\n" + b"\0" * 64, 415, "not_gltf"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scene(server, case):
    make, status, code = CASES[case]
    name = "scene.gltf" if case.endswith("uri") else "scene.glb"
    for route in ("/v1/bake", "/v1/bakes", "/v1/scenes"):
        options = None if route == "/v1/scenes" else FAST
        response = server.post(route, files=scene_files(make(), options, name))
        if case == "no_light" and route == "/v1/scenes":
            # A stored scene may be dark: each re-light brings its own light.
            assert response.status_code == 201, response.text
            relight = f"/v1/scenes/{response.json()['scene_id']}/bakes"
            response = server.post(relight, json=FAST)
            lit = server.post(relight, json=dict(FAST, emission={"Lamp": [5, 5, 5]}))
            assert lit.status_code == 202, lit.text
        error = assert_error(response, status, code)
        if case == "no_triangles":
            assert error["details"]["reason"] == "no_triangles", error
        if case == "no_light":
            assert error["details"]["reason"] == "no_light", error
            assert "light" in error["message"], error
    assert server.healthy()


def test_located_messages(server):
    nan = assert_error(bake(server, glb_with(nan_position)), 400, "invalid_gltf")
    assert "accessors[0]" in nan["message"] or "meshes[0]" in nan["message"], nan
    uri = assert_error(bake(server, gltf_with_uri("file:///etc/passwd"), name="x.gltf"), 400)
    assert "data:" in uri["message"] or "untrusted" in uri["message"], uri


def test_wrong_content_type(server):
    response = server.post("/v1/bake", data=b"hello", headers={"Content-Type": "text/plain"})
    assert_error(response, 415, "unsupported_media_type")
    options = server.post("/v1/scenes/" + "0" * 32 + "/bakes", data=b"eps=1",
                          headers={"Content-Type": "application/x-www-form-urlencoded"})
    assert_error(options, 415, "unsupported_media_type")
    assert server.healthy()


def test_missing_scene_part_and_unknown_part(server):
    only_options = {"options": (None, json.dumps(FAST), "application/json")}
    assert_error(server.post("/v1/bake", files=only_options), 400, "missing_scene")
    extra = scene_files(scenes.box_room(2), FAST)
    extra["script"] = ("x.sh", b"rm -rf /", "text/plain")
    assert_error(server.post("/v1/bake", files=extra), 400, "unknown_part", mentions="script")


def test_upload_over_the_limit(server):
    # The module's server takes 2 MiB: a raw body over its cap + slack is refused unread by the
    # transport, one just over the cap by the route; both the same way.
    big = scenes.box_room(2) + b"\0" * (4 << 20)
    raw = server.post("/v1/bake", data=big, headers={"Content-Type": "model/gltf-binary"})
    assert_error(raw, 413, "payload_too_large")
    near = scenes.box_room(2) + b"\0" * ((2 << 20) + 1000)
    part = server.post("/v1/bake", files=scene_files(near, FAST))
    assert_error(part, 413, "payload_too_large")
    assert server.healthy()


def test_upload_over_the_limit_is_refused_before_it_is_sent(server, tmp_path):
    # curl asks first (Expect: 100-continue) and gets the 413 instead of a go-ahead.
    curl = shutil.which("curl")
    if not curl:
        pytest.skip("curl is not installed")
    big = tmp_path / "big.glb"
    big.write_bytes(scenes.box_room(2) + b"\0" * (8 << 20))
    result = subprocess.run(
        [curl, "-sS", "-o", str(tmp_path / "body.json"), "-w", "%{http_code} %{size_upload}",
         "-H", "Content-Type: model/gltf-binary", "-H", "Expect: 100-continue",
         "--data-binary", "@" + str(big), server.url("/v1/bake")],
        capture_output=True, text=True, timeout=60)
    status, uploaded = result.stdout.split()
    assert status == "413", result
    assert float(uploaded) < 1 << 20, f"curl sent {uploaded} bytes of a refused upload"
    error = json.loads((tmp_path / "body.json").read_text())["error"]
    assert error["code"] == "payload_too_large", error
    assert server.healthy()


@pytest.mark.parametrize("options,key", [
    ({"eps": 0.1, "no_such_key": 1}, "no_such_key"),
    ({"eps": "fine"}, "eps"),
    ({"threads": 1.5}, "threads"),
    ({"emission": [1, 2, 3]}, "emission"),
    ({"eps": 5.0}, "eps"),
])
def test_bad_options(server, options, key):
    error = assert_error(bake(server, scenes.box_room(2), options), 400, "invalid_options")
    assert key in error["message"], error
    created = server.post("/v1/scenes", files=scene_files(scenes.box_room(2)))
    scene_id = created.json()["scene_id"]
    error = assert_error(server.post(f"/v1/scenes/{scene_id}/bakes", json=options), 400,
                         "invalid_options")
    assert key in error["message"], error
    assert server.healthy()


def test_options_not_json(server):
    response = server.post("/v1/bake", files={
        "scene": ("s.glb", scenes.box_room(2), "model/gltf-binary"),
        "options": (None, "{eps: 0.1", "application/json")})
    assert_error(response, 400, "invalid_options")


def test_emission_override_of_no_material_is_400(server):
    error = assert_error(bake(server, scenes.box_room(2), {"emission": {"Nope": [1, 1, 1]}}),
                         400, "invalid_options")
    assert "Nope" in error["message"], error


def test_unknown_ids(server):
    unknown = "f" * 32
    assert_error(server.get("/v1/bakes/" + unknown), 404, "not_found")
    assert_error(server.get(f"/v1/bakes/{unknown}/result"), 404, "not_found")
    assert_error(server.get(f"/v1/bakes/{unknown}/preview.png"), 404, "not_found")
    assert_error(server.delete("/v1/bakes/" + unknown), 404, "not_found")
    assert_error(server.get("/v1/scenes/" + unknown), 404, "not_found")
    assert_error(server.post(f"/v1/scenes/{unknown}/bakes", json=FAST), 404, "not_found")
    # Not id-shaped, or trying to leave the cache directory: still just not found.
    # (%2E%2E: a client would resolve a literal "..".)
    for bad in ("%2E%2E", "..%2F..%2Fetc%2Fpasswd", "x" * 300, "%00", "F" * 32):
        assert_error(server.post(f"/v1/scenes/{bad}/bakes", json=FAST), 404)
        assert_error(server.get(f"/v1/scenes/{bad}"), 404)
    assert server.healthy()


def test_token(start_server):
    server = start_server("--token", "s3cret")
    assert server.healthy()  # /healthz needs no token
    for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": "s3cret"},
                    {"Authorization": "Bearer s3cret2"}, {"Authorization": "Basic czNjcmV0"}):
        response = server.post("/v1/bake", files=scene_files(scenes.box_room(2), FAST),
                               headers=headers)
        assert_error(response, 401, "unauthorized")
        assert response.headers["WWW-Authenticate"] == "Bearer"
        assert_error(server.get("/metrics", headers=headers), 401, "unauthorized")
    good = {"Authorization": "Bearer s3cret"}
    assert server.get("/metrics", headers=good).status_code == 200
    response = server.post("/v1/bake", files=scene_files(scenes.box_room(2), FAST), headers=good)
    assert response.status_code == 200, response.text


def test_triangle_cap(start_server):
    server = start_server("--max-triangles", "100")
    error = assert_error(bake(server, scenes.box_room(4)), 413, "too_large", mentions="100")
    assert error["details"]["engine_status"] == "too_large"
    assert bake(server, scenes.box_room(2)).status_code == 200  # 50 triangles
