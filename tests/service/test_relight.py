"""Re-lighting a stored scene reuses its hierarchy and gives what a cold bake gives."""

import scenes
from helpers import FAST, relative_close, scene_files, submit, wait_finished


def test_relight_hits_the_hierarchy_and_matches_a_cold_bake(start_server):
    server = start_server("--workers", "1")
    scene = scenes.box_room(6, lamp=(9.0, 8.0, 7.0))
    warm = dict(FAST, emission={"Lamp": [20.0, 15.0, 10.0]})

    # Cold: a fresh cache, the hierarchy built by this bake.
    cold_id = submit(server, scene, warm)
    cold_status = wait_finished(server, cold_id)
    assert cold_status["state"] == "done", cold_status
    assert cold_status["report"]["hierarchy_cache"] == "miss"
    assert cold_status["report"]["relight"]["hierarchy"] is False
    cold = scenes.irradiance(server.get(f"/v1/bakes/{cold_id}/result").content)

    created = server.post("/v1/scenes", files=scene_files(scene))
    assert created.status_code == 201, created.text
    scene_id = created.json()["scene_id"]
    assert created.json()["hierarchy_cache"] == "hit"  # the cold bake stored it

    # Another light first, then the cold bake's light again: both reuse the hierarchy.
    other = server.post(f"/v1/scenes/{scene_id}/bakes", json=FAST).json()["id"]
    again = server.post(f"/v1/scenes/{scene_id}/bakes", json=warm).json()["id"]
    other_status, again_status = wait_finished(server, other), wait_finished(server, again)
    for status in (other_status, again_status):
        assert status["state"] == "done", status
        assert status["report"]["hierarchy_cache"] == "hit"
        assert status["report"]["relight"] == {
            "hierarchy": True, "hierarchy_from": "memory", "links": False,
            "why": status["report"]["relight"]["why"]}

    relit = scenes.irradiance(server.get(f"/v1/bakes/{again}/result").content)
    # Tolerance 1e-3 relative (floor 1e-6 W/m^2): the same solve over the same hierarchy.
    same, worst = relative_close(cold, relit, rel=1e-3)
    assert same, f"re-lit _IRRADIANCE differs from the cold bake's by {worst:.3g} relative"
    dimmer = scenes.irradiance(server.get(f"/v1/bakes/{other}/result").content)
    assert sum(dimmer) < sum(relit), "the scene's own lamp (9,8,7) is dimmer than (20,15,10)"


def test_cornell_box(server, shared_scenes):
    path = shared_scenes / "cornell_box_mcguire" / "CornellBox-Original.gltf"
    options = {"eps": 0.1, "emission": {"Light": [17, 12, 4]}}
    response = server.post("/v1/bakes", files=scene_files(path.read_bytes(), options,
                                                          "CornellBox-Original.gltf"))
    assert response.status_code == 202, response.text
    status = wait_finished(server, response.json()["id"])
    assert status["state"] == "done", status
    assert status["report"]["triangles"] > 0
    values = scenes.irradiance(server.get(f"/v1/bakes/{status['id']}/result").content)
    assert values and max(values) > 0
