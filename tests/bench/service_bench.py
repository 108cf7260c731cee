#!/usr/bin/env python3
"""Service benchmark (the service issue, section 4), against the real binaries in one run:

  a) HTTP overhead: the wall time of `POST /v1/bake` against `clusterbake bake` on the same GLB
     with the same options, rounds alternating, the fastest of each kept. Goal: at most 5% more.
  b) Re-light: a stored scene's bake under one light, then under another from its links
     (POST /v1/scenes/{id}/bake), wall times. Goal: the re-light at most 10% of the first bake.

    tests/bench/service_bench.py [--scenes DIR] [--eps 0.3] [--rounds 2] [--only NAME,...]

Scenes: the ../shared tea set and gas station under a constant sky of 1 (packed into one GLB by
the client's packer, clusterbake_client.packing, since the server takes GLB uploads only).
"""

import argparse
import threading
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "client"))

import requests  # noqa: E402
from clusterbake_client.packing import pack_gltf  # noqa: E402

SCENES = {
    "tea_set": "tea_set_polyhaven/tea_set_01_1k.gltf",
    "gas_station": "gas_station/GasStation.gltf",
}


def start_server(binary, cache):
    process = subprocess.Popen(
        [str(binary), "--port", "0", "--cache-dir", str(cache), "--workers", "1",
         "--job-timeout-s", "3600"],
        stderr=subprocess.PIPE, text=True)
    for line in process.stderr:
        if "listening on" in line:
            url = line.strip().split("listening on ")[1]
            # Keep draining the access log so the server never blocks on a full pipe.
            threading.Thread(target=lambda: [None for _ in process.stderr], daemon=True).start()
            return process, url
    raise RuntimeError("the server did not start")


def cli_bake(cli, glb, out, cache, options):
    args = [str(cli), "bake", str(glb), "-o", str(out), "--cache-dir", str(cache), "--quiet",
            "--eps", str(options["eps"]), "--sky", ",".join(str(c) for c in options["sky"])]
    start = time.perf_counter()
    subprocess.run(args, check=True)
    return time.perf_counter() - start


def http_bake(url, glb_bytes, options):
    start = time.perf_counter()
    response = requests.post(f"{url}/v1/bake", files={
        "scene": ("scene.glb", glb_bytes, "model/gltf-binary"),
        "options": (None, json.dumps(options), "application/json")}, timeout=3600)
    response.raise_for_status()
    return time.perf_counter() - start, response.headers.get("X-Bake-Id")


def scene_bake(url, scene_id, options):
    start = time.perf_counter()
    response = requests.post(f"{url}/v1/scenes/{scene_id}/bake", json=options, timeout=3600)
    response.raise_for_status()
    seconds = time.perf_counter() - start
    return seconds, response.headers.get("X-Bake-Id")


def report_of(url, bake_id):
    return requests.get(f"{url}/v1/bakes/{bake_id}", timeout=60).json().get("report") or {}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--scenes", default=str(ROOT.parent / "shared" / "scenes"))
    parser.add_argument("--eps", type=float, default=0.3)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--only", default=",".join(SCENES))
    parser.add_argument("--build", default=str(ROOT / "build"))
    args = parser.parse_args()
    cli = Path(args.build) / "clusterbake"
    server_binary = Path(args.build) / "clusterbake-server"
    options = {"eps": args.eps, "sky": [1.0, 1.0, 1.0]}
    other = {"eps": args.eps, "sky": [0.5, 0.6, 1.0]}

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        process, url = start_server(server_binary, tmp / "server-cache")
        try:
            print(f"{'scene':12} {'cli s':>8} {'http s':>8} {'http/cli':>9}   "
                  f"{'first s':>8} {'relight s':>9} {'relight/first':>13}  links reused")
            for name in args.only.split(","):
                path = Path(args.scenes) / SCENES[name]
                if not path.is_file():
                    print(f"{name:12} skipped: {path} missing")
                    continue
                glb = tmp / f"{name}.glb"
                glb.write_bytes(pack_gltf(path))
                glb_bytes = glb.read_bytes()
                # Warm both caches, so that both sides load the hierarchy.
                cli_bake(cli, glb, tmp / "cli.glb", tmp / "cli-cache", options)
                http_bake(url, glb_bytes, options)
                cli_times, http_times = [], []
                for _ in range(args.rounds):
                    cli_times.append(cli_bake(cli, glb, tmp / "cli.glb", tmp / "cli-cache",
                                              options))
                    http_times.append(http_bake(url, glb_bytes, options)[0])
                # Re-light: upload, a first bake (its links are kept), then another light.
                created = requests.post(f"{url}/v1/scenes", files={
                    "scene": ("scene.glb", glb_bytes, "model/gltf-binary")}, timeout=3600)
                created.raise_for_status()
                scene_id = created.json()["scene_id"]
                first_s, _ = scene_bake(url, scene_id, options)
                relight_s, relight_id = scene_bake(url, scene_id, other)
                relit = report_of(url, relight_id).get("relight", {})
                cli_s, http_s = min(cli_times), min(http_times)
                print(f"{name:12} {cli_s:8.2f} {http_s:8.2f} {http_s / cli_s:9.3f}   "
                      f"{first_s:8.2f} {relight_s:9.2f} {relight_s / first_s:13.3f}  "
                      f"{relit.get('links')} ({relit.get('reused_links')})", flush=True)
        finally:
            process.terminate()
            process.wait(timeout=60)


if __name__ == "__main__":
    main()
