# docker compose -f docker/compose.yaml up -d --build     (from the repository root or docker/)
# CLUSTERBAKE_TOKEN from the shell or a .env file beside this file; empty = no token.
name: clusterbake

services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args:
        BUILD_JOBS: "2"
    image: clusterbake:latest
    restart: unless-stopped
    environment:
      CLUSTERBAKE_TOKEN: ${CLUSTERBAKE_TOKEN:-}
    # Extra server flags go here, after the entrypoint's defaults (a later flag wins):
    # command: ["--workers", "2", "--cache-max-mb", "2048"]
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - clusterbake-cache:/var/cache/clusterbake
    healthcheck:
      test: ["CMD", "curl", "-fsS", "-o", "/dev/null", "http://127.0.0.1:8080/healthz"]
      interval: 30s
      timeout: 5s
      start_period: 10s
      retries: 3
    # SIGTERM cancels running bakes and joins the workers; give it time.
    stop_grace_period: 30s

volumes:
  clusterbake-cache:
