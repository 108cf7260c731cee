"""A slow bake's progress is seen moving, and a cancel or a timeout stops it."""

import time

import scenes
from helpers import assert_error, scene_files, submit, wait_finished

SLOW = {"eps": 0.004, "threads": 1}  # box_room(20): several seconds on one thread


def test_progress_moves_and_cancel_stops(start_server):
    server = start_server("--workers", "1")
    bake_id = submit(server, scenes.box_room(20), SLOW)
    seen = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        status = server.get("/v1/bakes/" + bake_id).json()
        assert status["state"] in ("queued", "running"), status
        progress = status["progress"]
        assert 0.0 <= progress["fraction"] <= 1.0
        assert progress["eta_s"] is None or progress["eta_s"] >= 0
        if status["state"] == "running":
            seen.append((progress["stage"], progress["fraction"]))
        fractions = sorted({f for _, f in seen})
        if len(fractions) >= 3 and fractions[-1] > 0:
            break
        time.sleep(0.1)
    fractions = [f for _, f in seen]
    assert len(set(fractions)) >= 3, f"progress did not move: {seen}"
    assert fractions == sorted(fractions), f"progress went back: {seen}"

    cancelled_at = time.monotonic()
    response = server.delete("/v1/bakes/" + bake_id)
    assert response.status_code == 202, response.text
    assert response.json()["cancel_requested"] is True
    final = wait_finished(server, bake_id, timeout=10)
    took = time.monotonic() - cancelled_at
    assert final["state"] == "cancelled", final
    assert final["error"]["code"] == "cancelled"
    # A second, plus the polling interval and a loaded machine's slack.
    assert took < 2.0, f"the cancel took {took:.2f} s"
    assert_error(server.get(f"/v1/bakes/{bake_id}/result"), 409, "no_result")
    assert server.healthy()


def test_cancel_a_queued_bake(start_server):
    server = start_server("--workers", "1")
    running = submit(server, scenes.box_room(20), SLOW)
    queued = submit(server, scenes.box_room(3))
    assert server.get("/v1/bakes/" + queued).json()["state"] == "queued"
    assert server.delete("/v1/bakes/" + queued).status_code == 202
    assert server.get("/v1/bakes/" + queued).json()["state"] == "cancelled"
    server.delete("/v1/bakes/" + running)
    assert wait_finished(server, running, timeout=10)["state"] == "cancelled"


def test_job_timeout(start_server):
    server = start_server("--job-timeout-s", "1")
    started = time.monotonic()
    response = server.post("/v1/bake", files=scene_files(scenes.box_room(20), SLOW))
    assert time.monotonic() - started < 5
    error = assert_error(response, 504, "timeout")
    status = server.get("/v1/bakes/" + response.headers["X-Bake-Id"]).json()
    assert status["state"] == "failed" and status["error"]["code"] == "timeout", status
    assert server.healthy()
