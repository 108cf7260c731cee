"""batch: many files, N at a time; a failure is reported on its row and the others go on."""

import json

import pytest

from support import write_glb

CORNELL = "cornell_box_mcguire/CornellBox-Original.gltf"
ZFIGHT = "vulkan_samples_primitives_zfight/primitives.gltf"


def test_batch_of_generated_scenes_with_a_broken_one(cli, server, tmp_path):
    scenes_dir = tmp_path / "in"
    (scenes_dir / "sub").mkdir(parents=True)
    write_glb(scenes_dir / "a.glb", 2)
    write_glb(scenes_dir / "sub" / "b.glb", 3)
    (scenes_dir / "broken.gltf").write_text('{"asset": {"version": "2.0"}, "meshes": [{')
    (scenes_dir / "notes.txt").write_text("not a scene")  # not picked up
    out = tmp_path / "out"
    result = cli("--url", server.url, "batch", scenes_dir, "-o", out, "--jobs", "2",
                 "--eps", "0.3", "--json", "--progress")
    assert result.code == 2, result  # the broken file is a bad scene
    body = result.json
    assert body["ok"] is False and body["succeeded"] == 2 and body["failed"] == 1
    rows = {r["file"].rsplit("/", 1)[-1]: r for r in body["results"]}
    assert set(rows) == {"a.glb", "b.glb", "broken.gltf"}
    assert rows["a.glb"]["status"] == "ok" and rows["a.glb"]["triangles"] == 50
    assert rows["b.glb"]["status"] == "ok" and rows["b.glb"]["links"] > 0
    assert rows["broken.gltf"]["error"]["code"] == "invalid_gltf"
    assert rows["broken.gltf"]["status"] == "failed: invalid_gltf"
    for name in ("a", "b"):
        assert (out / f"{name}.glb").read_bytes()[:4] == b"glTF"
        assert (out / f"{name}.report.json").exists()
    assert not (out / "broken.glb").exists()
    assert "batch" in result.stderr and "3.0/3" in result.stderr  # the overall bar

    # All good: exit 0, and the human table.
    ok = cli("--url", server.url, "batch", str(scenes_dir / "**" / "*.glb"), "-o", out,
             "-j", "2", "--eps", "0.3")
    assert ok.code == 0, ok
    header = ok.stdout.splitlines()[0].split()
    assert header == ["file", "triangles", "seconds", "links", "error", "estimate", "status"]
    assert "2 of 2 succeeded" in ok.stdout


def test_batch_with_nothing_to_do_is_a_usage_error(cli, server, tmp_path):
    result = cli("--url", server.url, "batch", tmp_path, "-o", tmp_path / "out", "--json")
    assert result.code == 2 and result.json["error"]["code"] == "usage", result


def test_batch_of_the_shared_scenes(cli, server, shared_scenes, tmp_path):
    inputs = [shared_scenes / CORNELL, shared_scenes / ZFIGHT]
    for path in inputs:
        if not path.exists():
            pytest.skip(f"{path} is absent")
    broken = tmp_path / "truncated.gltf"
    broken.write_bytes((shared_scenes / ZFIGHT).read_bytes()[:5000])
    out = tmp_path / "out"
    result = cli("--url", server.url, "batch", *inputs, broken, "-o", out, "--jobs", "2",
                 "--eps", "0.3", "--sky", "1,1,1",
                 "--file-options", 'CornellBox*={"emission": {"Light": [17, 12, 4]}, "sky": null}',
                 timeout=170)
    assert result.code == 2, result
    lines = result.stdout.splitlines()
    table = {line.split()[0].rsplit("/", 1)[-1]: line for line in lines[2:5]}
    assert set(table) == {"CornellBox-Original.gltf", "primitives.gltf", "truncated.gltf"}
    assert table["CornellBox-Original.gltf"].endswith("ok")
    assert table["primitives.gltf"].endswith("ok")
    assert "failed: invalid_gltf" in table["truncated.gltf"]
    assert "2 of 3 succeeded" in result.stdout
    report = json.loads((out / "CornellBox-Original.report.json").read_text())
    assert report["triangles"] == 32 and report["sky"] == "none"  # its own light only
    assert json.loads((out / "primitives.report.json").read_text())["sky"] != "none"
    assert (out / "primitives.glb").read_bytes()[:4] == b"glTF"
