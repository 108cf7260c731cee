# syntax=docker/dockerfile:1
# clusterbake-server image. Build context: the repository root, e.g. from the repo root
#   docker build -f docker/Dockerfile -t clusterbake .
# (docker/Dockerfile.dockerignore keeps build*/, out/, .git and friends out of the context.)
#
# BASE_IMAGE is Debian 12 (bookworm). Where no registry is reachable, docker/smoke.sh makes a
# local one with debootstrap and passes it here with --build-arg BASE_IMAGE=...
ARG BASE_IMAGE=debian:bookworm-slim

# ---- build stage -----------------------------------------------------------------------------
FROM ${BASE_IMAGE} AS build
ARG BUILD_JOBS=2
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
# The toolchain and -dev packages first, from the same script as a developer machine and CI, so
# that this layer is reused while only sources change.
COPY .ci/install-deps.sh .ci/install-deps.sh
RUN bash .ci/install-deps.sh && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release \
        -DCLUSTERBAKE_TESTS=OFF -DCLUSTERBAKE_BENCHMARKS=OFF \
 && ninja -C build -j"${BUILD_JOBS}" clusterbake clusterbake-server \
 && strip build/clusterbake build/clusterbake-server

# ---- runtime stage ---------------------------------------------------------------------------
FROM ${BASE_IMAGE} AS runtime
ENV DEBIAN_FRONTEND=noninteractive
# Only what `ldd build/clusterbake-server build/clusterbake` resolves to (Embree 3, TBB,
# OpenEXR/Imath, tinygltf, stb, cpp-httplib with OpenSSL, zlib and Brotli), and curl for the
# health check. No compiler, no -dev packages.
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends \
        libembree3-3 libtbb12 libopenexr-3-1-30 libimath-3-1-29 libtinygltf2d libstb0 \
        libcpp-httplib0.11 libssl3 libbrotli1 zlib1g \
        curl ca-certificates \
 && apt-get clean \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/cache/apt/archives/*.deb \
 && useradd --system --uid 10001 --user-group --home-dir /var/cache/clusterbake \
        --no-create-home --shell /usr/sbin/nologin clusterbake \
 && mkdir -p /var/cache/clusterbake \
 && chown clusterbake:clusterbake /var/cache/clusterbake

COPY --from=build /src/build/clusterbake /src/build/clusterbake-server /usr/local/bin/
COPY docker/entrypoint.sh /usr/local/bin/clusterbake-entrypoint
# Fail the build here, not at start-up, if a runtime library is missing.
RUN chmod 0755 /usr/local/bin/clusterbake-entrypoint \
 && if ldd /usr/local/bin/clusterbake-server /usr/local/bin/clusterbake | grep 'not found'; \
    then exit 1; fi

USER clusterbake:clusterbake
WORKDIR /var/cache/clusterbake
# Scenes (ID.scene) and their cluster hierarchies (.cbh) survive restarts here.
VOLUME ["/var/cache/clusterbake"]
EXPOSE 8080
# CLUSTERBAKE_TOKEN, when set and not empty, guards every route but /healthz.
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
    CMD curl -fsS -o /dev/null http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["/usr/local/bin/clusterbake-entrypoint"]
CMD []
