#!/usr/bin/env bash
# Makes build/venv: Debian's python3 with its packages (pytest, requests, tqdm) plus the client,
# installed from client/ with pip (pygltflib, which packs a .gltf's sidecar files, is on PyPI
# only). Idempotent; prints the venv's python.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=build/venv
if [[ ! -x $venv/bin/python ]]; then
    /usr/bin/python3 -m venv --system-site-packages "$venv" >&2
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check ./client >&2
echo "$venv/bin/python"
