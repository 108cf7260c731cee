#!/usr/bin/env bash
# Seed corpora for the fuzzers: the hand-made seeds in engine/fuzz/seeds, a generated scene, every
# scene in ../shared/scenes (a .gltf followed by its external files, framed as
# engine/fuzz/gltf_import_fuzz.cpp reads them), and hierarchy files of all of those that stay
# within libFuzzer's default input cap (1 MiB; longer seeds reach the fuzzer truncated).
# Usage: fuzz-seeds.sh CLUSTERBAKE_BINARY OUT_DIR [SCENES_DIR]
set -euo pipefail
cli=$1
out=$2
repo=$(cd "$(dirname "$0")/.." && pwd)
scenes=${3:-$repo/../shared/scenes}
gltf_out=$out/gltf_import_fuzz
cache_out=$out/cluster_cache_fuzz
mkdir -p "$gltf_out" "$cache_out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

cp "$repo"/engine/fuzz/seeds/gltf_import_fuzz/* "$gltf_out/"
"$cli" sample cornell_box "$gltf_out/cornell_box.glb" 2>/dev/null

if [[ -d $scenes ]]; then
    # Each .gltf with the files its buffer and image URIs name, as "\n#sidecar NAME\n" + bytes
    # (NAME percent-decoded, as tinygltf opens it).
    python3 - "$scenes" "$gltf_out" <<'PY'
import json, pathlib, sys, urllib.parse
scenes, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
for gltf in sorted(scenes.rglob("*.gltf")):
    data = gltf.read_bytes()
    doc = json.loads(data)
    names = [e["uri"] for key in ("buffers", "images") for e in doc.get(key, [])
             if isinstance(e.get("uri"), str) and not e["uri"].startswith("data:")]
    for name in dict.fromkeys(urllib.parse.unquote_plus(n) for n in names):
        data += b"\n#sidecar " + name.encode() + b"\n" + (gltf.parent / name).read_bytes()
    (out / f"scene_{gltf.parent.name}_{gltf.stem}.framed").write_bytes(data)
PY
    scene_files=("$scenes"/*/*.gltf "$scenes"/*/*.glb)
else
    echo "fuzz-seeds: $scenes not found; seeding without the shared scenes" >&2
    scene_files=()
fi

for scene in "$repo"/engine/fuzz/seeds/gltf_import_fuzz/*.gltf \
    "$repo"/engine/fuzz/seeds/gltf_import_fuzz/*.glb "$gltf_out/cornell_box.glb" "${scene_files[@]}"; do
    [[ -f $scene ]] || continue
    "$cli" hierarchy "$scene" --cache-dir "$tmp" --quiet --json >/dev/null
done
find "$tmp" -name '*.cbh' -size -1025k -exec cp {} "$cache_out/" \;
