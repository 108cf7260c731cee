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
    # (NAME percent-decoded, as tinygltf opens it). Images over 64 KiB become a 1x1 PNG, so that
    # a scene like the tea set fits the harness's 1 MiB cap.
    python3 - "$scenes" "$gltf_out" <<'PY'
import base64, json, pathlib, sys, urllib.parse
scenes, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
tiny_png = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR4nGP4"
                            "//8/AAX+Av4N70a4AAAAAElFTkSuQmCC")
for gltf in sorted(scenes.rglob("*.gltf")):
    data = gltf.read_bytes()
    doc = json.loads(data)
    uris = {key: [e["uri"] for e in doc.get(key, []) if isinstance(e.get("uri"), str)
                  and not e["uri"].startswith("data:")] for key in ("buffers", "images")}
    for key, names in uris.items():
        for name in dict.fromkeys(urllib.parse.unquote_plus(n) for n in names):
            body = (gltf.parent / name).read_bytes()
            if key == "images" and len(body) > 64 << 10:
                body = tiny_png
            data += b"\n#sidecar " + name.encode() + b"\n" + body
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
