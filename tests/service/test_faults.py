"""Faults: kill -9 mid-bake and a restart on the same cache, a damaged cache file, SIGTERM with
work in flight, and the cache's size cap."""

import signal
import threading
import time

import scenes
from helpers import FAST, scene_files, submit, wait_finished

SLOW = {"eps": 0.004, "threads": 1}


def temporaries(cache_dir):
    return [p.name for p in cache_dir.iterdir() if ".tmp." in p.name]


def upload(server, scene):
    response = server.post("/v1/scenes", files=scene_files(scene))
    assert response.status_code == 201, response.text
    return response.json()


def test_kill_9_during_a_bake_then_restart_serves(start_server, tmp_path):
    cache = tmp_path / "cache"
    first = start_server(cache_dir=cache)
    stored = upload(first, scenes.box_room(20))
    bake_id = submit(first, scenes.box_room(20), SLOW)
    deadline = time.monotonic() + 30
    while first.get("/v1/bakes/" + bake_id).json()["state"] != "running":
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.3)
    first.kill()

    second = start_server(cache_dir=cache)
    assert second.healthy()
    assert temporaries(cache) == []
    # The scene id survives: re-imported from the cache, its hierarchy loaded, not built.
    response = second.post(f"/v1/scenes/{stored['scene_id']}/bakes", json=FAST)
    assert response.status_code == 202, response.text
    status = wait_finished(second, response.json()["id"])
    assert status["state"] == "done", status
    assert status["report"]["hierarchy_cache"] == "hit"
    assert status["report"]["relight"]["hierarchy_from"] == "store"
    # Jobs live in memory: the killed server's bake is gone, said the one way.
    assert second.get("/v1/bakes/" + bake_id).status_code == 404


def test_damaged_cache_file_is_rebuilt(start_server, tmp_path):
    cache = tmp_path / "cache"
    first = start_server(cache_dir=cache)
    scene_id = upload(first, scenes.box_room(6))["scene_id"]
    assert first.stop() == 0
    hierarchies = sorted(cache.glob("*.cbh"))
    assert len(hierarchies) == 1, list(cache.iterdir())
    damaged = bytearray(hierarchies[0].read_bytes())
    for i in range(len(damaged) // 2, len(damaged) // 2 + 64):
        damaged[i] ^= 0x5A
    hierarchies[0].write_bytes(bytes(damaged))

    second = start_server(cache_dir=cache)
    response = second.post(f"/v1/scenes/{scene_id}/bake", json=FAST)
    assert response.status_code == 200, response.text
    status = second.get("/v1/bakes/" + response.headers["X-Bake-Id"]).json()
    assert status["report"]["hierarchy_cache"] == "miss", status["report"]
    assert "damaged" in second.log() or "rebuil" in second.log(), second.log()[-3000:]
    assert second.stop() == 0

    # Rebuilt and stored again: the next start loads it.
    hierarchies[0].write_bytes(hierarchies[0].read_bytes()[:100])  # and now truncated
    third = start_server(cache_dir=cache)
    assert third.post(f"/v1/scenes/{scene_id}/bake", json=FAST).status_code == 200
    assert third.stop() == 0
    fourth = start_server(cache_dir=cache)
    response = fourth.post(f"/v1/scenes/{scene_id}/bake", json=FAST)
    fourth_status = fourth.get("/v1/bakes/" + response.headers["X-Bake-Id"]).json()
    assert fourth_status["report"]["hierarchy_cache"] == "hit", fourth_status["report"]


def test_sigterm_cancels_running_work_and_stops(start_server):
    server = start_server("--workers", "1")
    answers = {}

    def waiting_client():
        answers["sync"] = server.post("/v1/bake", files=scene_files(scenes.box_room(20), SLOW))

    client = threading.Thread(target=waiting_client)
    client.start()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        gauges = server.get("/metrics").text
        if 'clusterbake_bakes{state="running"} 1' in gauges:
            break
        time.sleep(0.05)
    submit(server, scenes.box_room(3))  # queued behind it when the signal comes
    stopped_at = time.monotonic()
    assert server.stop(signal.SIGTERM) == 0, server.log()[-3000:]
    assert time.monotonic() - stopped_at < 5
    client.join(10)
    response = answers.get("sync")
    assert response is not None and response.status_code == 503, response
    assert response.json()["error"]["code"] == "shutting_down"
    assert temporaries(server.cache_dir) == []


def test_cache_cap_evicts_least_recently_used(start_server):
    server = start_server("--cache-max-mb", "1")
    # Three scenes of one geometry (one hierarchy file, used by each) and 3 lamps: the oldest
    # scene file goes first, the one just used stays.
    first = upload(server, scenes.box_room(24))["scene_id"]
    upload(server, scenes.box_room(24, lamp=(1, 2, 3)))
    third = upload(server, scenes.box_room(24, lamp=(3, 2, 1)))["scene_id"]
    names = {p.name for p in server.cache_dir.iterdir()}
    total = sum(p.stat().st_size for p in server.cache_dir.iterdir())
    assert total <= 1 << 20, (total, names)
    assert third + ".scene" in names, names
    assert first + ".scene" not in names, names
    assert any(name.endswith(".cbh") for name in names), names
