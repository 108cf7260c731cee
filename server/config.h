// The server's settings: one field per command-line flag (main.cpp parses them), each with its
// default. Plain values, read by every part of the service after start-up and never changed.
#pragma once

#include <cstddef>
#include <string>

namespace clusterbake::server {

struct ServerConfig {
    std::string host = "127.0.0.1";  // --host: localhost unless told otherwise (DESIGN.md 7)
    int port = 8080;                 // --port; 0 = a free port, printed when listening
    std::string cache_dir = "clusterbake-cache";  // --cache-dir: scenes and hierarchies
    unsigned workers = 1;            // --workers: bakes running at once
    size_t max_queue = 16;           // --max-queue: bakes waiting for a worker
    size_t max_upload_mb = 64;       // --max-upload-mb: request body cap, MiB
    size_t max_triangles = 2'000'000;  // --max-triangles: drawn triangles cap per scene
    double job_timeout_s = 600.0;    // --job-timeout-s: longer bakes are cancelled; 0 = never
    std::string token;               // --token: bearer token for every route but /healthz
    size_t cache_max_mb = 0;         // --cache-max-mb: cache directory cap (LRU); 0 = no cap
    unsigned http_threads = 0;       // --http-threads: connections served at once; 0 = automatic

    size_t max_upload_bytes() const { return max_upload_mb << 20; }
};

}  // namespace clusterbake::server
