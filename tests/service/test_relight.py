"""Re-lighting a stored scene reuses its hierarchy and gives what a cold bake gives."""

import scenes
from helpers import FAST, relative_close, scene_files, submit, wait_finished


def test_relight_reuses_the_hierarchy_and_the_links_and_matches_a_cold_bake(start_server):
    server = start_server("--workers", "1")
    scene = scenes.box_room(6, lamp=(9.0, 8.0, 7.0))
    warm = dict(FAST, emission={"Lamp": [20.0, 15.0, 10.0]})

    # Cold: a fresh cache, the hierarchy built by this bake.
    cold_id = submit(server, scene, warm)
    cold_status = wait_finished(server, cold_id)
    assert cold_status["state"] == "done", cold_status
    assert cold_status["report"]["hierarchy_cache"] == "miss"
    assert cold_status["report"]["relight"]["hierarchy"] is False
    assert cold_status["report"]["relight"]["links"] is False
    cold = scenes.irradiance(server.get(f"/v1/bakes/{cold_id}/result").content)

    created = server.post("/v1/scenes", files=scene_files(scene))
    assert created.status_code == 201, created.text
    scene_id = created.json()["scene_id"]
    assert created.json()["hierarchy_cache"] == "hit"  # the cold bake stored it

    # The stored scene's first bake links and solves (no links kept yet); each later one
    # starts from the links of the one before, under another light or the first light again.
    def relight(options):
        bake_id = server.post(f"/v1/scenes/{scene_id}/bakes", json=options).json()["id"]
        status = wait_finished(server, bake_id)
        assert status["state"] == "done", status
        assert status["report"]["hierarchy_cache"] == "hit"
        assert status["report"]["relight"]["hierarchy"] is True
        assert status["report"]["relight"]["hierarchy_from"] == "memory"
        return bake_id, status

    first_id, first = relight(warm)
    assert first["report"]["relight"]["links"] is False, first["report"]["relight"]
    other_id, other = relight(FAST)
    again_id, again = relight(warm)
    for status in (other, again):
        relit_report = status["report"]["relight"]
        assert relit_report["links"] is True, relit_report
        assert relit_report["reused_links"] > 0, relit_report
    assert again["report"]["links"] == first["report"]["links"], "the same light refined more"

    # Without links the stored scene's bake is the cold bake itself: 1e-3 relative.
    first_values = scenes.irradiance(server.get(f"/v1/bakes/{first_id}/result").content)
    same, worst = relative_close(cold, first_values, rel=1e-3)
    assert same, f"the stored scene's first bake differs from the cold bake by {worst:.3g}"
    # From the links, the first light again: within 1e-2 relative, floor at the mean. Both
    # solves stop when a sweep changes B by less than 1e-4 of the largest B (the lamp's), and
    # the re-lit one starts from another light's B (engine: BakeApi.RelightStartsFrom...).
    relit = scenes.irradiance(server.get(f"/v1/bakes/{again_id}/result").content)
    mean = sum(cold) / len(cold)
    same, worst = relative_close(cold, relit, rel=1e-2, floor=mean)
    assert same, f"re-lit _IRRADIANCE differs from the cold bake's by {worst:.3g} relative"
    dimmer = scenes.irradiance(server.get(f"/v1/bakes/{other_id}/result").content)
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
