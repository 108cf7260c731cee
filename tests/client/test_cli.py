"""The command line, as a script would run it: every command, --json, the exit codes."""

import json

import pytest

import scenes
from support import SLOW, write_glb, write_sidecar_gltf


def test_health(cli, server):
    result = cli("--url", server.url, "health")
    assert result.code == 0 and "ok" in result.stdout, result
    result = cli("health", "--json", env={"CLUSTERBAKE_URL": server.url})
    assert result.code == 0, result
    assert result.json == {"ok": True, "command": "health", "url": server.url, "status": "ok"}


def test_bake_with_progress_report_and_preview(cli, server, tmp_path):
    scene = write_glb(tmp_path / "room.glb", 6)
    out, report, preview = tmp_path / "o.glb", tmp_path / "r.json", tmp_path / "p.png"
    result = cli("--url", server.url, "bake", scene, "-o", out, "--eps", "0.1",
                 "--report", report, "--preview", preview, "--progress")
    assert result.code == 0, result
    assert out.read_bytes()[:4] == b"glTF" and preview.read_bytes()[:4] == b"\x89PNG"
    assert json.loads(report.read_text())["triangles"] == 434
    assert "434 triangles" in result.stdout
    # The bar shows the engine's stage, the fraction and the ETA.
    assert "100%" in result.stderr and "room.glb: done" in result.stderr, result
    assert "eta" in result.stderr


def test_bake_json_and_options(cli, server, tmp_path):
    scene = write_glb(tmp_path / "room.glb", 3, lamp_material_name="Bulb")
    result = cli("--url", server.url, "bake", scene, "-o", tmp_path / "o.glb", "--json",
                 "--eps", "0.3", "--sky", "0.2,0.2,0.2", "--emission", "Bulb=20,10,5",
                 "--option", "threads=1", "--option", 'oracle="error"', "--no-progress")
    assert result.code == 0, result
    body = result.json
    assert body["ok"] is True and body["command"] == "bake" and len(body["id"]) == 32
    assert body["output"] == str(tmp_path / "o.glb")
    report = body["report"]
    assert report["eps"] == 0.3 and report["threads"] == 1 and report["sky"] != "none"
    assert result.stderr == ""  # no bar under --no-progress


def test_bake_of_a_gltf_with_sidecar_bin(cli, server, tmp_path):
    pytest.importorskip("pygltflib", reason="packing a .gltf with sidecar files needs pygltflib")
    path, _ = write_sidecar_gltf(tmp_path)
    result = cli("--url", server.url, "bake", path, "-o", tmp_path / "o.glb", "--eps", "0.3",
                 "--json")
    assert result.code == 0, result
    assert result.json["report"]["scene"] == "room.glb"


def test_submit_status_wait_cancel(cli, start_server, tmp_path):
    server = start_server("--workers", "1")
    base = ("--url", server.url, "--json")
    slow = cli(*base, "submit", write_glb(tmp_path / "big.glb", 20), "--option",
               "threads=1", "--eps", str(SLOW["eps"]))
    assert slow.code == 0, slow
    slow_id = slow.json["id"]
    quick = cli(*base, "submit", write_glb(tmp_path / "small.glb", 3), "--eps", "0.3")
    quick_id = quick.json["id"]
    status = cli(*base, "status", quick_id)
    assert status.code == 0 and status.json["state"] == "queued", status
    assert status.json["progress"]["stage"] == "queued"

    cancelled = cli(*base, "cancel", slow_id)
    assert cancelled.code == 0 and cancelled.json["cancel_requested"] is True, cancelled
    waited = cli(*base, "wait", slow_id)
    assert waited.code == 5, waited  # a cancelled bake is a failed bake to a script
    assert waited.json["ok"] is False and waited.json["error"]["type"] == "BakeCancelled"

    out, report = tmp_path / "q.glb", tmp_path / "q.json"
    done = cli(*base, "wait", quick_id, "-o", out, "--report", report, "--progress")
    assert done.code == 0 and done.json["state"] == "done", done
    assert out.read_bytes()[:4] == b"glTF" and json.loads(report.read_text())["eps"] == 0.3
    assert "done" in done.stderr
    human = cli("--url", server.url, "status", quick_id)
    assert human.code == 0 and f"{quick_id} done" in human.stdout, human
    forgotten = cli(*base, "cancel", quick_id)
    assert forgotten.json == {"ok": True, "command": "cancel", "id": quick_id, "deleted": True}


def test_upload_and_relight(cli, server, tmp_path):
    scene = write_glb(tmp_path / "room.glb", 4)
    uploaded = cli("--url", server.url, "upload", scene, "--json")
    assert uploaded.code == 0, uploaded
    scene_id = uploaded.json["scene_id"]
    assert uploaded.json["triangles"] == 194
    plain = cli("--url", server.url, "upload", scene)
    assert plain.stdout.strip() == scene_id
    out, preview = tmp_path / "relit.glb", tmp_path / "relit.png"
    relit = cli("--url", server.url, "relight", scene_id, "-o", out, "--preview", preview,
                "--emission", "Lamp=30,20,10", "--eps", "0.3", "--json")
    assert relit.code == 0, relit
    assert relit.json["scene_id"] == scene_id and relit.json["report"]["relight"]["hierarchy"]
    assert out.read_bytes()[:4] == b"glTF" and preview.read_bytes()[:4] == b"\x89PNG"


def test_token_from_the_environment(cli, start_server, tmp_path):
    server = start_server("--token", "s3cret")
    scene = write_glb(tmp_path / "room.glb", 2)
    refused = cli("--url", server.url, "--json", "upload", scene)
    assert refused.code == 2 and refused.json["error"]["status"] == 401, refused
    env = {"CLUSTERBAKE_URL": server.url, "CLUSTERBAKE_TOKEN": "s3cret"}
    assert cli("upload", scene, env=env).code == 0
    assert cli("--token", "s3cret", "--url", server.url, "upload", scene).code == 0


@pytest.mark.parametrize("make_args, status, code", [
    (lambda d: ["bake", d / "missing.glb", "-o", d / "o.glb"], None, "local_unreadable"),
    (lambda d: ["bake", d / "junk.glb", "-o", d / "o.glb"], 415, "not_gltf"),
    (lambda d: ["bake", d / "broken.gltf", "-o", d / "o.glb"], 400, "invalid_gltf"),
    (lambda d: ["bake", d / "dark.glb", "-o", d / "o.glb"], 422, "nothing_to_bake"),
    (lambda d: ["bake", d / "room.glb", "-o", d / "o.glb", "--eps", "7"], 400,
     "invalid_options"),
    (lambda d: ["bake", d / "room.glb", "-o", d / "o.glb", "--option", "sharp=1"], None,
     "invalid_options"),
    (lambda d: ["bake", d / "room.glb", "-o", d / "o.glb", "--sky", "1,1"], None,
     "invalid_options"),
    (lambda d: ["status", "0" * 32], 404, "not_found"),
    (lambda d: ["relight", "0" * 32, "-o", d / "o.glb"], 404, "not_found"),
])
def test_exit_code_2_for_bad_scenes_and_options(cli, server, tmp_path, make_args, status, code):
    write_glb(tmp_path / "room.glb", 2)
    (tmp_path / "junk.glb").write_bytes(b"not a scene at all")
    (tmp_path / "broken.gltf").write_text('{"asset": {"version": "2.0"}, "meshes": [1, 2')
    meshes, materials = scenes.box_room_parts(2)
    del materials[1]["emissiveFactor"]
    (tmp_path / "dark.glb").write_bytes(scenes.glb_bytes(*scenes.gltf_document(meshes,
                                                                               materials)))
    result = cli("--url", server.url, "--json", *make_args(tmp_path))
    assert result.code == 2, result
    error = result.json["error"]
    assert result.json["ok"] is False and result.json["exit_code"] == 2
    assert error["status"] == status and error["code"] == code, error
    assert not (tmp_path / "o.glb").exists()
    human = cli("--url", server.url, *make_args(tmp_path))
    assert human.code == 2 and human.stdout == "" and "clusterbake-client:" in human.stderr


def test_usage_errors(cli):
    assert cli("bake").code == 2
    result = cli("bake", "--json")
    assert result.code == 2 and result.json["error"]["type"] == "UsageError", result
    assert cli("frobnicate").code == 2
    assert "relight" in cli("--help").stdout


def test_exit_code_3_when_busy(cli, start_server, tmp_path):
    server = start_server("--max-queue", "1", "--workers", "1")
    base = ("--url", server.url, "--json")
    slow = cli(*base, "submit", write_glb(tmp_path / "big.glb", 20), "--eps", "0.004",
               "--option", "threads=1").json["id"]
    cli(*base, "submit", write_glb(tmp_path / "small.glb", 2), "--eps", "0.3")
    result = cli(*base, "--retries", "0", "submit", tmp_path / "small.glb", "--eps", "0.3")
    assert result.code == 3, result
    assert result.json["error"]["status"] == 429 and result.json["error"]["code"] == "queue_full"
    cli(*base, "cancel", slow)


def test_exit_code_4_when_unreachable(cli, tmp_path):
    result = cli("--url", "http://127.0.0.1:9", "--retries", "1", "--json", "health")
    assert result.code == 4, result
    assert result.json["error"]["type"] == "Unreachable"
    scene = write_glb(tmp_path / "room.glb", 2)
    assert cli("--url", "http://127.0.0.1:9", "--retries", "0", "bake", scene,
               "-o", tmp_path / "o.glb").code == 4


def test_exit_code_5_for_a_failed_bake(cli, start_server, tmp_path):
    server = start_server("--job-timeout-s", "1", "--workers", "1")
    result = cli("--url", server.url, "--json", "bake", write_glb(tmp_path / "big.glb", 20),
                 "-o", tmp_path / "o.glb", "--eps", "0.004", "--option", "threads=1")
    assert result.code == 5, result
    assert result.json["error"]["type"] == "BakeFailed"
    assert result.json["error"]["code"] == "timeout"
    assert not (tmp_path / "o.glb").exists()
