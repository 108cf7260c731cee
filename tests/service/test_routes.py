"""Every route's happy path, waiting and asynchronous, on a server shared by the module."""

import hashlib
import json
import re
import time

import scenes
from helpers import FAST, assert_error, bake, scene_files, submit, wait_finished


def test_healthz(server):
    response = server.get("/healthz")
    assert response.status_code == 200
    assert response.json() == {"status": "ok"}


def test_sync_bake_returns_a_baked_glb(server):
    response = bake(server, scenes.box_room(4))
    assert response.status_code == 200, response.text
    assert response.headers["Content-Type"] == "model/gltf-binary"
    bake_id = response.headers["X-Bake-Id"]
    assert re.fullmatch(r"[0-9a-f]{32}", bake_id)
    values = scenes.irradiance(response.content)
    assert values and all(v >= 0 for v in values)
    # The waiting form leaves its job behind too: its report is there to read.
    status = server.get("/v1/bakes/" + bake_id).json()
    assert status["state"] == "done"
    assert status["report"]["triangles"] == 4 * 4 * 12 + 2


def test_sync_bake_of_a_gltf_with_data_uris_and_a_raw_body(server):
    gltf = scenes.box_room(3, fmt="gltf")
    response = bake(server, gltf, name="box.gltf")
    assert response.status_code == 200, response.text
    # A raw body, options in the query.
    raw = server.post("/v1/bake", data=scenes.box_room(3),
                      headers={"Content-Type": "model/gltf-binary"},
                      params={"options": json.dumps(FAST)})
    assert raw.status_code == 200, raw.text
    assert scenes.irradiance(raw.content)


def test_async_bake_status_result_and_preview(server):
    bake_id = submit(server, scenes.box_room(4))
    status = wait_finished(server, bake_id)
    assert status["state"] == "done", status
    assert status["id"] == bake_id
    assert status["error"] is None
    assert status["progress"]["fraction"] == 1.0
    report = status["report"]
    assert report["hierarchy_cache"] in ("hit", "miss")
    assert report["relight"]["links"] is False
    assert report["queue_seconds"] >= 0 and report["run_seconds"] > 0
    assert any(stage["name"] == "solve" for stage in report["stages"])
    assert str(server.cache_dir) not in json.dumps(report), "the report names server paths"

    result = server.get(f"/v1/bakes/{bake_id}/result")
    assert result.status_code == 200
    assert result.headers["Content-Type"] == "model/gltf-binary"
    assert result.headers["X-Bake-Id"] == bake_id
    assert scenes.irradiance(result.content)

    preview = server.get(f"/v1/bakes/{bake_id}/preview.png")
    assert preview.status_code == 200
    assert preview.headers["Content-Type"] == "image/png"
    assert preview.content[:8] == b"\x89PNG\r\n\x1a\n"

    # DELETE of a finished bake forgets it and its result.
    gone = server.delete("/v1/bakes/" + bake_id)
    assert gone.status_code == 200 and gone.json()["deleted"] is True
    assert_error(server.get("/v1/bakes/" + bake_id), 404, "not_found")


def test_result_before_done_is_409(server):
    bake_id = submit(server, scenes.box_room(16), {"eps": 0.01})
    early = server.get(f"/v1/bakes/{bake_id}/result")
    if early.status_code != 200:  # the bake may already have finished on a fast machine
        error = assert_error(early, 409, "not_done")
        assert error["details"]["state"] in ("queued", "running")
    server.delete("/v1/bakes/" + bake_id)
    assert wait_finished(server, bake_id)["state"] in ("cancelled", "done")


def test_scene_upload_relight_and_delete(server):
    scene = scenes.box_room(5)
    created = server.post("/v1/scenes", files=scene_files(scene))
    assert created.status_code == 201, created.text
    body = created.json()
    scene_id = body["scene_id"]
    assert re.fullmatch(r"[0-9a-f]{32}", scene_id)
    # The id is the content hash the server says it is (server/sha256.cpp against hashlib).
    assert scene_id == hashlib.sha256(scene).hexdigest()[:32]
    assert body["triangles"] == 5 * 5 * 12 + 2
    assert body["hierarchy_cache"] in ("hit", "miss")

    # The raw form of the same bytes is the same scene.
    again = server.post("/v1/scenes", data=scene, headers={"Content-Type": "model/gltf-binary"})
    assert again.status_code == 201 and again.json()["scene_id"] == scene_id
    assert again.json()["hierarchy_cache"] == "hit"
    info = server.get("/v1/scenes/" + scene_id)
    assert info.status_code == 200 and info.json()["triangles"] == body["triangles"]

    waited = server.post(f"/v1/scenes/{scene_id}/bake", json=FAST)
    assert waited.status_code == 200, waited.text
    assert waited.headers["Content-Type"] == "model/gltf-binary"

    queued = server.post(f"/v1/scenes/{scene_id}/bakes", json=dict(FAST, emission_scale=[2, 2, 2]))
    assert queued.status_code == 202, queued.text
    status = wait_finished(server, queued.json()["id"])
    assert status["state"] == "done", status
    assert status["scene_id"] == scene_id
    assert status["report"]["hierarchy_cache"] == "hit"
    assert status["report"]["relight"]["hierarchy"] is True

    deleted = server.delete("/v1/scenes/" + scene_id)
    assert deleted.status_code == 200 and deleted.json()["deleted"] is True
    assert_error(server.post(f"/v1/scenes/{scene_id}/bakes", json=FAST), 404, "not_found")
    assert_error(server.delete("/v1/scenes/" + scene_id), 404, "not_found")


def test_options_list_names_the_keys(server):
    response = server.get("/v1/options")
    assert response.status_code == 200
    keys = {entry["key"] for entry in response.json()["options"]}
    assert {"eps", "threads", "emission", "sky"} <= keys


def test_metrics_are_prometheus_text(server):
    bake(server, scenes.box_room(3))
    response = server.get("/metrics")
    assert response.status_code == 200
    assert response.headers["Content-Type"].startswith("text/plain")
    text = response.text
    for name in ("clusterbake_bakes_total{state=\"done\"}", "clusterbake_queue_length",
                 "clusterbake_hierarchy_cache_total{result=\"hit\"}",
                 "clusterbake_hierarchy_cache_total{result=\"miss\"}",
                 "clusterbake_bake_seconds_bucket{le=\"+Inf\"}", "clusterbake_bake_seconds_sum",
                 "clusterbake_http_received_bytes_total", "clusterbake_http_sent_bytes_total"):
        assert name in text, name
    done = re.search(r'^clusterbake_bakes_total\{state="done"\} (\d+)$', text, re.M)
    assert done and int(done.group(1)) >= 1
    received = re.search(r"^clusterbake_http_received_bytes_total (\d+)$", text, re.M)
    assert received and int(received.group(1)) > 0


def test_every_request_gets_an_access_line(server):
    server.get("/healthz")
    bake_id = bake(server, scenes.box_room(3)).headers["X-Bake-Id"]
    # The line is written once the response has gone out: it may trail the client a little.
    deadline = time.monotonic() + 5
    while True:
        lines = [json.loads(line[len("access "):]) for line in server.log().splitlines()
                 if line.startswith("access ")]
        mine = [l for l in lines if l.get("bake_id") == bake_id and l["path"] == "/v1/bake"]
        if mine or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert any(l["path"] == "/healthz" and l["status"] == 200 for l in lines)
    assert mine, lines[-5:]
    assert mine[0]["method"] == "POST" and mine[0]["bytes_in"] > 0 and mine[0]["bytes_out"] > 0
    assert mine[0]["seconds"] > 0


def test_unknown_route_and_wrong_method(server):
    assert_error(server.get("/v2/nothing"), 404, "not_found")
    wrong = server.get("/v1/bake")
    assert_error(wrong, 405, "method_not_allowed")
    assert "POST" in wrong.headers["Allow"]
