// clusterbake-server: the HTTP service over the engine's bake API (DESIGN.md 7). This file reads
// the flags, wires the parts together (store, scenes, queue, routes, HTTP adapter) and turns
// SIGTERM/SIGINT into an orderly stop: no new work, running bakes cancelled, workers joined,
// then the listener closed. The cache's writes are atomic, so nothing is left half-written.
#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <charconv>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "bake_job.h"
#include "cache_janitor.h"
#include "clusterbake/clusterbake.h"
#include "clusterbake/log.h"
#include "config.h"
#include "http_adapter.h"
#include "jobs.h"
#include "metrics.h"
#include "routes.h"
#include "scene_store.h"

namespace clusterbake::server {
namespace {

constexpr const char* kUsage =
    R"(usage: clusterbake-server [--host 127.0.0.1] [--port 8080] [--cache-dir DIR]
                          [--workers N] [--max-queue N] [--max-upload-mb N]
                          [--max-triangles N] [--job-timeout-s S] [--token T]
                          [--cache-max-mb N] [--http-threads N]
  --host           address to listen on (default 127.0.0.1: this machine only)
  --port           port (default 8080); 0 picks a free one, shown in the listening line
  --cache-dir      scenes and hierarchies, kept across restarts (default ./clusterbake-cache)
  --workers        bakes running at once (default 1); each uses the options' "threads"
  --max-queue      bakes waiting for a worker (default 16); more get 429 with Retry-After
  --max-upload-mb  request body cap in MiB (default 64); larger uploads get 413
  --max-triangles  drawn triangles per scene (default 2000000); more get 413
  --job-timeout-s  a bake running longer is cancelled and fails with "timeout" (default 600;
                   0 = never)
  --token          require 'Authorization: Bearer T' on every route but /healthz
                   (default: none; or the environment's CLUSTERBAKE_TOKEN)
  --cache-max-mb   cap on the cache directory, least recently used files evicted first
                   (default 0 = no cap)
  --http-threads   connections served at once (default: workers + max-queue + 8, so every
                   waiting POST /v1/bake holds one and status polls still get through)
Prints "clusterbake-server: listening on http://HOST:PORT" to stderr when ready, then one
access line per request. SIGTERM or SIGINT stop it: running bakes are cancelled.
)";

template <typename T>
bool parse_number(std::string_view text, T* out) {
    if constexpr (std::is_floating_point_v<T>) {
        try {
            size_t used = 0;
            const double value = std::stod(std::string(text), &used);
            if (used != text.size()) return false;
            *out = T(value);
            return true;
        } catch (const std::exception&) {
            return false;
        }
    } else {
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), *out);
        return ec == std::errc() && end == text.data() + text.size();
    }
}

// Fills `config` from argv; an error message, or std::nullopt. "--help" gives "help".
std::optional<std::string> parse_flags(int argc, char** argv, ServerConfig* config) {
    if (const char* token = std::getenv("CLUSTERBAKE_TOKEN")) config->token = token;
    for (int i = 1; i < argc; ++i) {
        std::string flag = argv[i], value;
        if (flag == "--help" || flag == "-h") return std::string("help");
        const size_t eq = flag.find('=');
        if (eq != std::string::npos) {
            value = flag.substr(eq + 1);
            flag.resize(eq);
        } else if (i + 1 < argc) {
            value = argv[++i];
        } else {
            return flag + " needs a value";
        }
        const auto number = [&](auto* out, double lo, double hi) -> std::optional<std::string> {
            if (!parse_number(value, out) || double(*out) < lo || double(*out) > hi)
                return flag + " '" + value + "': expected a number in [" +
                       std::to_string(int64_t(lo)) + ", " + std::to_string(int64_t(hi)) + "]";
            return std::nullopt;
        };
        std::optional<std::string> error;
        if (flag == "--host") {
            config->host = value;
        } else if (flag == "--port") {
            error = number(&config->port, 0, 65535);
        } else if (flag == "--cache-dir") {
            config->cache_dir = value;
        } else if (flag == "--workers") {
            error = number(&config->workers, 1, 256);
        } else if (flag == "--max-queue") {
            error = number(&config->max_queue, 0, 100000);
        } else if (flag == "--max-upload-mb") {
            error = number(&config->max_upload_mb, 1, 65536);
        } else if (flag == "--max-triangles") {
            error = number(&config->max_triangles, 1, 2e9);
        } else if (flag == "--job-timeout-s") {
            error = number(&config->job_timeout_s, 0, 1e9);
        } else if (flag == "--token") {
            config->token = value;
        } else if (flag == "--cache-max-mb") {
            error = number(&config->cache_max_mb, 0, 1e9);
        } else if (flag == "--http-threads") {
            error = number(&config->http_threads, 0, 4096);
        } else {
            return "unknown flag " + flag;
        }
        if (error) return error;
    }
    if (config->cache_dir.empty()) return std::string("--cache-dir must not be empty");
    return std::nullopt;
}

std::string utc_now() {
    const std::time_t now = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&now, &tm);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return text;
}

int run(int argc, char** argv) {
    ServerConfig config;
    if (std::optional<std::string> error = parse_flags(argc, argv, &config)) {
        if (*error == "help") {
            std::fputs(kUsage, stdout);
            return 0;
        }
        std::fprintf(stderr, "clusterbake-server: %s\n%s", error->c_str(), kUsage);
        return 2;
    }

    // Signals are taken by one thread (below) with sigwait; every other thread, started from
    // here on, inherits the mask and never sees them. A client gone mid-write is an error
    // return, not a SIGPIPE.
    sigset_t stop_signals;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGTERM);
    sigaddset(&stop_signals, SIGINT);
    pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
    ::signal(SIGPIPE, SIG_IGN);

    std::error_code ec;
    std::filesystem::create_directories(config.cache_dir, ec);
    if (ec || !std::filesystem::is_directory(config.cache_dir, ec)) {
        std::fprintf(stderr, "clusterbake-server: cannot create --cache-dir %s: %s\n",
                     config.cache_dir.c_str(), ec.message().c_str());
        return 1;
    }
    CacheJanitor janitor(config.cache_dir, config.cache_max_mb << 20);
    janitor.remove_stale_temporaries();
    janitor.evict();

    DirectoryStore store(config.cache_dir);
    ImportSettings import_settings;
    import_settings.untrusted = true;
    import_settings.max_bytes = config.max_upload_bytes();
    import_settings.max_triangles = config.max_triangles;
    SceneStore scenes(store, janitor, import_settings);
    Metrics metrics;
    BakeContext bake_context{store, scenes, janitor, metrics, config.job_timeout_s};

    QueueSettings queue_settings;
    queue_settings.workers = config.workers;
    queue_settings.max_queue = config.max_queue;
    queue_settings.job_timeout_s = config.job_timeout_s;
    InProcessQueue jobs(queue_settings, [&](Job& job) { run_bake_job(job, bake_context); },
                        &metrics);

    std::atomic<bool> stopping{false};
    Routes routes(ServiceContext{config, store, scenes, jobs, metrics, janitor, stopping});

    HttpServerSettings http;
    http.host = config.host;
    http.port = config.port;
    http.threads = config.http_threads > 0 ? config.http_threads
                                           : unsigned(config.workers + config.max_queue + 8);
    // The multipart framing and the options part come on top of the scene's own cap, which
    // the routes check exactly.
    http.payload_max_bytes = config.max_upload_bytes() + (size_t(1) << 20);
    HttpServer server(
        http, [&](const HttpRequest& request) { return routes.handle(request); },
        [&](const AccessRecord& record) {
            metrics.count_request(record.status, record.bytes_in, record.bytes_out);
            nlohmann::json line = {{"time", utc_now()},
                                   {"method", record.method},
                                   {"path", record.path},
                                   {"status", record.status},
                                   {"bytes_in", record.bytes_in},
                                   {"bytes_out", record.bytes_out},
                                   {"seconds", std::round(record.seconds * 1e6) / 1e6},
                                   {"remote", record.remote_addr}};
            if (!record.bake_id.empty()) line["bake_id"] = record.bake_id;
            log_info("access " + line.dump());
        });
    const int port = server.bind();
    if (port < 0) {
        std::fprintf(stderr, "clusterbake-server: cannot listen on %s:%d\n", config.host.c_str(),
                     config.port);
        return 1;
    }

    std::atomic<bool> signalled{false};
    std::thread signal_watcher([&] {
        int signal_number = 0;
        sigwait(&stop_signals, &signal_number);
        if (!signalled.exchange(true))
            log_info(std::string("clusterbake-server: ") +
                     (signal_number == SIGINT ? "SIGINT" : "SIGTERM") + ", stopping");
        stopping = true;
        // Cancels running bakes and answers their waiting requests (503) before the listener
        // goes, so no client is left without an answer.
        jobs.shutdown();
        server.stop();
    });

    std::fprintf(stderr, "clusterbake-server: listening on http://%s:%d\n", config.host.c_str(),
                 port);
    const bool served = server.serve();
    if (!signalled.exchange(true)) pthread_kill(signal_watcher.native_handle(), SIGTERM);
    signal_watcher.join();
    jobs.shutdown();
    log_info("clusterbake-server: stopped");
    return served || stopping ? 0 : 1;
}

}  // namespace
}  // namespace clusterbake::server

int main(int argc, char** argv) { return clusterbake::server::run(argc, argv); }
