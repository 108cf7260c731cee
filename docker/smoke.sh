#!/usr/bin/env bash
# Smoke test of the clusterbake image: build it, start the server from it on a free loopback
# port, bake the Cornell box through HTTP, check the GLB, stop the server. Prints how long each
# step took. Not run by CI (it needs root, buildah/podman or a Docker engine, and ~10 minutes).
#
#   bash docker/smoke.sh 2>&1 | tee docker/smoke.log
#
# With a Docker engine (`docker info` answers) it uses `docker build` / `docker run`. Otherwise it
# uses buildah with --isolation chroot (no daemon; `podman run` cannot set rlimits in some
# sandboxes), on a Debian 12 base image made locally by `debootstrap --variant=minbase bookworm`
# and `podman import` / `buildah`, for machines that reach Debian's mirror but no image registry.
#
# Environment:
#   IMAGE          tag to build (default localhost/clusterbake:smoke)
#   BASE_IMAGE     base image for both stages (default: debian:bookworm-slim with Docker,
#                  localhost/clusterbake-base:bookworm, made by debootstrap, with buildah)
#   REBUILD_BASE=1 make the debootstrap base again even if it exists
#   NO_CACHE=1     build the image without the layer cache
#   BUILD_JOBS     ninja -j inside the build stage (default 2)
#   SCENE          scene to bake (default ../shared/scenes/cornell_box_mcguire/CornellBox-Original.gltf
#                  relative to the repo; when it is missing, `clusterbake sample cornell_box` from
#                  the built image makes a GLB instead)
#   SMOKE_CLIENT=0 skip the second bake through the Python client (client/, pip into a venv)
#   KEEP=1         keep the temporary directory and the working container
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
IMAGE=${IMAGE:-localhost/clusterbake:smoke}
BUILD_JOBS=${BUILD_JOBS:-2}
SCENE=${SCENE:-$repo/../shared/scenes/cornell_box_mcguire/CornellBox-Original.gltf}
OPTIONS='{"eps": 0.1, "emission": {"Light": [17, 12, 4]}}'
TOKEN="smoke-$RANDOM$RANDOM"

tmp=$(mktemp -d /tmp/clusterbake-smoke.XXXXXX)
server_pid="" ctr="" engine=""
declare -a timings=()

now() { date +%s.%N; }
log() { printf 'smoke: %s\n' "$*"; }
fail() { printf 'smoke: FAIL: %s\n' "$*" >&2; exit 1; }
# step NAME START: records and prints the seconds since START.
step_done() {
    local secs
    secs=$(awk -v a="$2" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }')
    timings+=("$(printf '%-28s %8s s' "$1" "$secs")")
    log "$1: ${secs} s"
}

cleanup() {
    local rc=$?
    if [[ -n $server_pid ]] && kill -0 "$server_pid" 2>/dev/null; then
        kill -TERM "$server_pid" 2>/dev/null || true
        sleep 2
        kill -KILL "$server_pid" 2>/dev/null || true
    fi
    if [[ ${KEEP:-0} != 1 ]]; then
        if [[ $engine == buildah && -n $ctr ]]; then buildah rm "$ctr" >/dev/null 2>&1 || true; fi
        if [[ $engine == docker && -n $ctr ]]; then docker rm -f "$ctr" >/dev/null 2>&1 || true; fi
        rm -rf "$tmp"
    else
        log "kept $tmp${ctr:+ and container $ctr}"
    fi
    exit $rc
}
trap cleanup EXIT

free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

if command -v docker >/dev/null 2>&1 && docker info >/dev/null 2>&1; then
    engine=docker
    BASE_IMAGE=${BASE_IMAGE:-debian:bookworm-slim}
elif command -v buildah >/dev/null 2>&1; then
    engine=buildah
    BASE_IMAGE=${BASE_IMAGE:-localhost/clusterbake-base:bookworm}
else
    fail "neither a Docker engine nor buildah (apt-get install -y buildah podman debootstrap)"
fi
log "engine $engine, base $BASE_IMAGE, image $IMAGE, repo $repo"
t_all=$(now)

# ---- 1. base image ---------------------------------------------------------------------------
t=$(now)
if [[ $engine == buildah ]]; then
    if [[ ${REBUILD_BASE:-0} == 1 ]] || ! buildah inspect --type image "$BASE_IMAGE" >/dev/null 2>&1; then
        [[ $(id -u) == 0 ]] || fail "debootstrap needs root"
        command -v debootstrap >/dev/null || fail "debootstrap missing (apt-get install -y debootstrap)"
        log "making $BASE_IMAGE with debootstrap --variant=minbase bookworm"
        rootfs=$tmp/rootfs
        debootstrap --variant=minbase bookworm "$rootfs" http://deb.debian.org/debian \
            >"$tmp/debootstrap.log" 2>&1 || { tail -20 "$tmp/debootstrap.log"; fail debootstrap; }
        # The same apt sources as debian:bookworm-slim: updates and security too.
        rm -f "$rootfs/etc/apt/sources.list"
        cat >"$rootfs/etc/apt/sources.list.d/debian.sources" <<'SOURCES'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: http://deb.debian.org/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SOURCES
        # Like the official slim image: no package lists, no apt caches, no docs, no translations,
        # and apt deletes downloaded packages after installing them.
        find "$rootfs/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
        find "$rootfs/usr/share/locale" -mindepth 1 -maxdepth 1 -not -name locale.alias \
            -exec rm -rf {} +
        rm -rf "$rootfs"/var/lib/apt/lists/* "$rootfs"/var/cache/apt/*.bin \
            "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/usr/share/man/* \
            "$rootfs"/usr/share/info/*
        cat >"$rootfs/etc/dpkg/dpkg.cfg.d/docker-nodoc" <<'NODOC'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
NODOC
        cat >"$rootfs/etc/apt/apt.conf.d/docker-clean" <<'CLEAN'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
CLEAN
        echo 'Acquire::GzipIndexes "true";' >"$rootfs/etc/apt/apt.conf.d/docker-gzip-indexes"
        tar -C "$rootfs" --numeric-owner -cf "$tmp/rootfs.tar" .
        rm -rf "$rootfs"
        if command -v podman >/dev/null; then
            podman import -q --change 'CMD ["bash"]' "$tmp/rootfs.tar" "$BASE_IMAGE" >/dev/null
        else
            c=$(buildah from scratch)
            buildah add "$c" "$tmp/rootfs.tar" / >/dev/null
            buildah config --cmd bash "$c"
            buildah commit --rm "$c" "$BASE_IMAGE" >/dev/null
        fi
        rm -f "$tmp/rootfs.tar"
        step_done "base image (debootstrap)" "$t"
    else
        step_done "base image (exists)" "$t"
    fi
else
    docker pull -q "$BASE_IMAGE" >/dev/null 2>&1 || docker image inspect "$BASE_IMAGE" >/dev/null
    step_done "base image (pull)" "$t"
fi

# ---- 2. image build --------------------------------------------------------------------------
t=$(now)
log "building $IMAGE (output in the build log; on failure its tail is printed)"
cache_flags=()
if [[ $engine == buildah ]]; then
    if [[ ${NO_CACHE:-0} == 1 ]]; then cache_flags=(--no-cache); else cache_flags=(--layers); fi
    # --format docker keeps HEALTHCHECK (the OCI image format has no field for it).
    buildah bud --isolation chroot --format docker "${cache_flags[@]}" \
        -f "$repo/docker/Dockerfile" --ignorefile "$repo/docker/Dockerfile.dockerignore" \
        --build-arg BASE_IMAGE="$BASE_IMAGE" --build-arg BUILD_JOBS="$BUILD_JOBS" \
        -t "$IMAGE" "$repo" >"$tmp/build.log" 2>&1 || { tail -40 "$tmp/build.log"; fail "image build"; }
else
    [[ ${NO_CACHE:-0} == 1 ]] && cache_flags=(--no-cache)
    docker build "${cache_flags[@]}" -f "$repo/docker/Dockerfile" \
        --build-arg BASE_IMAGE="$BASE_IMAGE" --build-arg BUILD_JOBS="$BUILD_JOBS" \
        -t "$IMAGE" "$repo" >"$tmp/build.log" 2>&1 || { tail -40 "$tmp/build.log"; fail "image build"; }
fi
cached=$(grep -c -E 'Using cache|CACHED' "$tmp/build.log" || true)
step_done "image build ($cached cached steps)" "$t"

if [[ $engine == buildah ]]; then
    size=$(buildah images --format '{{.Size}}' "$IMAGE" | head -1)
    cfg=$(buildah inspect --type image --format \
        'user={{.Docker.Config.User}} ports={{.Docker.Config.ExposedPorts}} volumes={{.Docker.Config.Volumes}} entrypoint={{.Docker.Config.Entrypoint}} healthcheck={{.Docker.Config.Healthcheck.Test}}' "$IMAGE")
else
    size=$(docker image inspect --format '{{.Size}}' "$IMAGE" | awk '{ printf "%.0f MB", $1 / 1e6 }')
    cfg=$(docker image inspect --format \
        'user={{.Config.User}} ports={{.Config.ExposedPorts}} volumes={{.Config.Volumes}} entrypoint={{.Config.Entrypoint}} healthcheck={{.Config.Healthcheck.Test}}' "$IMAGE")
fi
log "image size $size"
log "image config $cfg"
[[ $cfg == *"user=clusterbake"* ]] || fail "image does not run as the clusterbake user"
[[ $cfg == *"8080/tcp"* && $cfg == *"/var/cache/clusterbake"* && $cfg == *healthz* ]] ||
    fail "image lacks EXPOSE 8080, the cache VOLUME or the HEALTHCHECK"

# ---- 3. start the server ---------------------------------------------------------------------
t=$(now)
port=$(free_port)
cache=$tmp/cache
mkdir -p "$cache"
chown 10001:10001 "$cache" 2>/dev/null || chmod 0777 "$cache"
if [[ $engine == buildah ]]; then
    ctr=$(buildah from --pull-never "$IMAGE")
    # Chroot isolation shares this machine's network: the server binds loopback only. buildah run
    # does not run the ENTRYPOINT, so it is named; the image's USER applies.
    buildah run --isolation chroot -v "$cache:/var/cache/clusterbake" \
        -e CLUSTERBAKE_TOKEN="$TOKEN" "$ctr" -- \
        /usr/local/bin/clusterbake-entrypoint --host 127.0.0.1 --port "$port" \
        >"$tmp/server.out" 2>"$tmp/server.err" &
    server_pid=$!
else
    ctr=clusterbake-smoke-$$
    docker run -d --name "$ctr" -p "127.0.0.1:$port:8080" -v "$cache:/var/cache/clusterbake" \
        -e CLUSTERBAKE_TOKEN="$TOKEN" "$IMAGE" >/dev/null
fi
for _ in $(seq 1 300); do
    if curl -fsS -o /dev/null "http://127.0.0.1:$port/healthz" 2>/dev/null; then break; fi
    if [[ -n $server_pid ]] && ! kill -0 "$server_pid" 2>/dev/null; then
        cat "$tmp/server.err"; fail "server exited at start"
    fi
    sleep 0.1
done
curl -fsS -o /dev/null "http://127.0.0.1:$port/healthz" || fail "no /healthz on port $port"
step_done "server start (to /healthz)" "$t"
if [[ $engine == buildah ]]; then
    log "server: $(grep -m1 listening "$tmp/server.err")"
    # The image's own HEALTHCHECK command, run inside the image (same network namespace here).
    t=$(now)
    buildah run --isolation chroot "$ctr" -- curl -fsS "http://127.0.0.1:$port/healthz" >"$tmp/hc" ||
        fail "healthcheck command inside the image"
    step_done "healthcheck (curl in image)" "$t"
    log "healthz: $(cat "$tmp/hc")"
    srv=$(ss -Hltnp "sport = :$port" | grep -o 'pid=[0-9]*' | head -1 | cut -d= -f2)
    [[ -n $srv && $(cat "/proc/$srv/comm" 2>/dev/null) == clusterbake-ser* ]] ||
        fail "port $port is not held by a clusterbake-server process (${srv:-none})"
    log "server process $srv runs as uid $(ps -o uid= -p "$srv" | xargs) (image user clusterbake)"
fi

# ---- 4. token --------------------------------------------------------------------------------
code=$(curl -sS -o /dev/null -w '%{http_code}' "http://127.0.0.1:$port/v1/options")
[[ $code == 401 ]] || fail "GET /v1/options without the token: $code, expected 401"
code=$(curl -sS -o /dev/null -w '%{http_code}' -H "Authorization: Bearer $TOKEN" \
    "http://127.0.0.1:$port/v1/options")
[[ $code == 200 ]] || fail "GET /v1/options with the token: $code, expected 200"
log "token: 401 without, 200 with"

# ---- 5. bake the Cornell box -----------------------------------------------------------------
if [[ ! -f $SCENE ]]; then
    log "$SCENE missing: making a GLB with 'clusterbake sample cornell_box' from the image"
    if [[ $engine == buildah ]]; then
        buildah run --isolation chroot -v "$tmp:/out" --user 0:0 "$ctr" -- \
            clusterbake sample cornell_box /out/cornell_box.glb >/dev/null
    else
        docker run --rm -v "$tmp:/out" --user 0:0 "$IMAGE" clusterbake sample cornell_box /out/cornell_box.glb
    fi
    SCENE=$tmp/cornell_box.glb
    OPTIONS='{"eps": 0.1}'
fi
# The shared Cornell box is a .gltf whose buffer is a data: URI, which the server takes as it is
# (a .gltf with a sidecar .bin would have to be packed into a GLB first, e.g. by the client).
log "baking $(basename "$SCENE") ($(stat -c %s "$SCENE") bytes) with $OPTIONS"
t=$(now)
code=$(curl -sS -o "$tmp/baked.glb" -w '%{http_code}' -H "Authorization: Bearer $TOKEN" \
    -F "scene=@$SCENE" -F "options=$OPTIONS" "http://127.0.0.1:$port/v1/bake")
step_done "bake (POST /v1/bake)" "$t"

# ---- 6. check the result ---------------------------------------------------------------------
t=$(now)
bytes=$(stat -c %s "$tmp/baked.glb")
magic=$(head -c 4 "$tmp/baked.glb" | od -An -c | tr -d ' \n')
[[ $code == 200 ]] || { head -c 2000 "$tmp/baked.glb"; echo; fail "HTTP $code from /v1/bake"; }
[[ $magic == glTF ]] || fail "result does not start with the GLB magic (got '$magic')"
((bytes > 10000)) || fail "result is only $bytes bytes"
python3 - "$tmp/baked.glb" <<'PY' || fail "GLB has no COLOR_0 / _IRRADIANCE"
import json, struct, sys
data = open(sys.argv[1], "rb").read()
magic, version, length = struct.unpack_from("<4sII", data, 0)
assert magic == b"glTF" and version == 2 and length == len(data), (magic, version, length)
chunk_len, chunk_type = struct.unpack_from("<II", data, 12)
assert chunk_type == 0x4E4F534A
doc = json.loads(data[20:20 + chunk_len])
attrs = [set(p["attributes"]) for m in doc["meshes"] for p in m["primitives"]]
assert all({"COLOR_0", "_IRRADIANCE"} <= a for a in attrs), attrs
print(f"smoke: GLB v2, {len(data)} bytes, {len(attrs)} primitives with COLOR_0 and _IRRADIANCE")
PY
log "HTTP $code, magic $magic, $bytes bytes"
log "cache dir after the bake: $(find "$cache" -type f | wc -l) files, $(du -sh "$cache" | cut -f1)"
step_done "check result" "$t"

# ---- 6b. the same bake through the Python client (optional) ---------------------------------
# client/ is the project's Python client (pip install ./client into a venv under the temporary
# directory; its dependencies come from PyPI). It queues the bake (POST /v1/bakes), polls and
# fetches. Not part of the image, so a failure here is reported but does not fail the smoke.
if [[ ${SMOKE_CLIENT:-1} == 1 && -f $repo/client/pyproject.toml && -f $SCENE ]]; then
    t=$(now)
    if python3 -m venv "$tmp/venv" >"$tmp/client.log" 2>&1 &&
        "$tmp/venv/bin/pip" install -q "$repo/client" >>"$tmp/client.log" 2>&1; then
        step_done "client install (venv, pip)" "$t"
        t=$(now)
        client_args=(--url "http://127.0.0.1:$port" --token "$TOKEN" --json --no-progress
            bake "$SCENE" -o "$tmp/client.glb" --eps 0.1 --emission Light=17,12,4)
        if "$tmp/venv/bin/clusterbake-client" "${client_args[@]}" >"$tmp/client.json" 2>>"$tmp/client.log" &&
            [[ $(head -c 4 "$tmp/client.glb" | od -An -c | tr -d ' \n') == glTF ]]; then
            step_done "client bake (queue, poll)" "$t"
            log "client: $(stat -c %s "$tmp/client.glb") bytes, $(python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); r = d.get("report", {}); print("ok" if d.get("ok") else "not ok", "links", r.get("links"), "id", d.get("id"))' "$tmp/client.json" 2>/dev/null)"
        else
            step_done "client bake FAILED (not fatal)" "$t"
            tail -5 "$tmp/client.json" "$tmp/client.log"
        fi
    else
        step_done "client install FAILED (not fatal)" "$t"
        tail -5 "$tmp/client.log"
    fi
fi

# ---- 7. stop the server ----------------------------------------------------------------------
t=$(now)
if [[ $engine == buildah ]]; then
    # SIGTERM to the server's own process (its pid from the listening socket): buildah run
    # answers a SIGTERM of its own by SIGKILLing the command, which skips the server's shutdown.
    [[ -n ${srv:-} ]] || fail "no pid for the server on port $port"
    kill -TERM "$srv"
    for _ in $(seq 1 150); do kill -0 "$server_pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$server_pid" 2>/dev/null; then
        log "server still running after 15 s: SIGTERM to buildah run"
        kill -TERM "$server_pid" 2>/dev/null || true
    fi
    wait "$server_pid" 2>/dev/null && rc=0 || rc=$?
    server_pid=""
    log "server exit status $rc; last lines: $(tail -2 "$tmp/server.err" | tr '\n' '|')"
    grep -q 'clusterbake-server: stopped' "$tmp/server.err" || fail "server did not stop cleanly"
else
    docker stop -t 10 "$ctr" >/dev/null
    docker logs "$ctr" 2>&1 | tail -2
fi
step_done "stop server (SIGTERM)" "$t"
step_done "total" "$t_all"

echo
echo "smoke: OK ($engine, image $IMAGE, $size)"
printf '  %s\n' "${timings[@]}"
