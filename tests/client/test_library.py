"""The library against the real server: every method, progress, relight, packing."""

import threading
import time

import pytest

import scenes
from clusterbake_client import BakeCancelled, BakeResult, Job, JobStatus, NotFound, load_scene
from support import FAST, SLOW, write_glb, write_sidecar_gltf


def test_health_and_options(client):
    assert client.health() == {"status": "ok"}
    keys = {o["key"]: o for o in client.options()}
    assert {"eps", "sky", "emission", "threads"} <= set(keys)
    assert keys["sky"]["type"] == "rgb"


def test_the_clients_known_types_are_the_servers(client):
    # The table the client checks with when it has not fetched the server's must not drift.
    from clusterbake_client.options import KNOWN_TYPES, types_from_server
    assert KNOWN_TYPES == types_from_server(client.options())


def test_bake_writes_glb_report_preview_and_reports_progress(client, tmp_path):
    scene = write_glb(tmp_path / "room.glb", 6)
    seen = []
    out = tmp_path / "out" / "room.baked.glb"
    result = client.bake(scene, out=out, progress=lambda *a: seen.append(a), eps=0.1)
    assert isinstance(result, BakeResult)
    assert out.read_bytes() == result.glb and result.glb[:4] == b"glTF"
    assert result.path == out
    assert result.report["triangles"] == 434 and result.report["eps"] == 0.1
    assert result.report["links"] > 0 and "error_estimate" in result.report
    assert result.preview[:8] == b"\x89PNG\r\n\x1a\n"
    assert scenes.irradiance(result.glb), "no _IRRADIANCE in the baked GLB"
    # The callback got (stage, fraction, eta) and ended on done at 1.0.
    assert seen, "the progress callback was never called"
    for stage, fraction, eta in seen:
        assert isinstance(stage, str) and 0.0 <= fraction <= 1.0
        assert eta is None or eta >= 0
    assert seen[-1][:2] == ("done", 1.0)
    # It used the async route: submitted, polled, fetched.
    assert result.status.state == "done"


def test_submit_status_wait_result_preview(client, tmp_path):
    job = client.submit(write_glb(tmp_path / "room.glb"), {"eps": 0.3}, threads=1)
    assert isinstance(job, Job) and len(job.id) == 32 and job.state in ("queued", "running")
    status = client.status(job)
    assert isinstance(status, JobStatus) and status.id == job.id
    assert status.state in ("queued", "running", "done")
    final = client.wait(job.id, timeout=60)
    assert final.state == "done" and final.finished and final.fraction == 1.0
    assert final.report["threads"] == 1 and final.report["eps"] == 0.3
    glb = client.result(job, tmp_path / "r.glb")
    assert glb[:4] == b"glTF" and (tmp_path / "r.glb").read_bytes() == glb
    assert client.preview(job)[:4] == b"\x89PNG"
    # A finished bake is forgotten by cancel.
    assert client.cancel(job) == {"id": job.id, "deleted": True}
    with pytest.raises(NotFound):
        client.status(job)


def test_bytes_and_gltf_with_data_uris_are_sent_as_they_are(client):
    glb = scenes.box_room(3)
    assert load_scene(glb).data == glb
    gltf = scenes.box_room(3, fmt="gltf")
    scene = load_scene(gltf)
    assert scene.data == gltf and scene.content_type == "model/gltf+json" and not scene.packed
    result = client.bake(gltf, **FAST)
    assert result.report["triangles"] == 110


def test_cancel_a_running_bake(make_client, start_server, tmp_path):
    server = start_server("--workers", "1")
    client = make_client(server.url, poll_interval=0.05)
    job = client.submit(write_glb(tmp_path / "big.glb", 20), SLOW)
    stages = []
    canceller = threading.Timer(1.0, lambda: stages.append(("cancel", client.cancel(job))))
    canceller.start()
    try:
        with pytest.raises(BakeCancelled) as caught:
            client.wait(job, progress=lambda s, f, e: stages.append((s, f)), timeout=30)
    finally:
        canceller.cancel()
    error = caught.value
    assert error.code == "cancelled" and error.details["bake_id"] == job.id
    assert error.details["state"] == "cancelled"
    answer = [s for s in stages if s[0] == "cancel"][0][1]
    assert answer["cancel_requested"] is True
    # wait(raise_on_failure=False) gives the status instead.
    assert client.wait(job, raise_on_failure=False).state == "cancelled"


def test_upload_and_relight(client, tmp_path):
    path = write_glb(tmp_path / "room.glb", 5, lamp_material_name="Lamp")
    scene_id = client.upload(path)
    assert len(scene_id) == 32 and client.last_upload["triangles"] == 302
    assert client.scene(scene_id)["scene_id"] == scene_id
    assert client.upload(path) == scene_id  # content-addressed

    job = client.relight(scene_id, eps=0.3)
    assert isinstance(job, Job) and job.scene_id == scene_id
    first = client.wait(job)
    assert first.raw["scene_id"] == scene_id

    seen = []
    out = tmp_path / "relit.glb"
    result = client.relight(scene_id, {"emission": {"Lamp": [30, 10, 5]}, "eps": 0.3},
                            wait=True, out=out, progress=lambda *a: seen.append(a))
    assert isinstance(result, BakeResult) and out.read_bytes()[:4] == b"glTF"
    assert result.report["relight"]["hierarchy"] is True
    assert seen and seen[-1][0] == "done"
    assert client.delete_scene(scene_id)["deleted"] is True


def test_gltf_with_sidecar_bin_is_packed_and_baked(client, tmp_path):
    pytest.importorskip("pygltflib", reason="packing a .gltf with sidecar files needs pygltflib")
    path, reference = write_sidecar_gltf(tmp_path)
    scene = load_scene(path)
    assert scene.packed and scene.name == "room.glb" and scene.data[:4] == b"glTF"
    packed_doc, packed_bin = scenes.read_glb(scene.data)
    ref_doc, ref_bin = scenes.read_glb(reference)
    assert packed_doc["buffers"] == [{"byteLength": len(packed_bin)}]
    assert "uri" not in packed_doc["buffers"][0]
    assert packed_doc["meshes"] == ref_doc["meshes"]
    assert [m["name"] for m in packed_doc["materials"]] == ["Walls", "Lamp"]
    # The same positions and indices, wherever the views now start.
    for index in range(len(ref_doc["accessors"])):
        assert packed_doc["accessors"][index]["count"] == ref_doc["accessors"][index]["count"]
    for a, b in zip(packed_doc["bufferViews"], ref_doc["bufferViews"]):
        assert packed_bin[a["byteOffset"]:a["byteOffset"] + a["byteLength"]] == \
            ref_bin[b["byteOffset"]:b["byteOffset"] + b["byteLength"]]

    packed = client.bake(path, out=tmp_path / "packed.baked.glb", **FAST)
    plain = client.bake(reference, **FAST)
    assert packed.report["scene"] == "room.glb"
    assert packed.report["triangles"] == plain.report["triangles"] == 194
    assert len(scenes.irradiance(packed.glb)) == len(scenes.irradiance(plain.glb))


def test_gltf_with_sidecar_image_is_packed_into_a_buffer_view(client, tmp_path):
    pytest.importorskip("pygltflib", reason="packing a .gltf with sidecar files needs pygltflib")
    path, _ = write_sidecar_gltf(tmp_path, image=True)
    scene = load_scene(path)
    doc, blob = scenes.read_glb(scene.data)
    image = doc["images"][0]
    assert "uri" not in image and image["mimeType"] == "image/png"
    view = doc["bufferViews"][image["bufferView"]]
    png = (tmp_path / "textures" / "wall.png").read_bytes()
    assert blob[view["byteOffset"]:view["byteOffset"] + view["byteLength"]] == png
    assert client.upload(scene)  # the server imports it


def test_shared_tea_set_is_packed_with_its_bin_and_textures(make_client, start_server,
                                                            shared_scenes):
    pytest.importorskip("pygltflib", reason="packing a .gltf with sidecar files needs pygltflib")
    client = make_client(start_server().url)  # 2.2 MB: over the module server's 2 MiB cap
    scene = load_scene(shared_scenes / "tea_set_polyhaven" / "tea_set_01_1k.gltf")
    doc, blob = scenes.read_glb(scene.data)
    assert scene.packed and len(doc["images"]) == 3
    assert all("bufferView" in image and "uri" not in image for image in doc["images"])
    assert {image["mimeType"] for image in doc["images"]} == {"image/jpeg"}
    client.upload(scene)
    assert client.last_upload["triangles"] == 40296


def test_wait_timeout(make_client, start_server, tmp_path):
    from clusterbake_client import Unreachable
    server = start_server("--workers", "1")
    client = make_client(server.url, poll_interval=0.05)
    job = client.submit(write_glb(tmp_path / "big.glb", 20), SLOW)
    started = time.monotonic()
    with pytest.raises(Unreachable) as caught:
        client.wait(job, timeout=0.5)
    assert caught.value.code == "wait_timeout" and time.monotonic() - started < 5
    client.cancel(job)
