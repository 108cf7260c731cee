#include "cache_janitor.h"

#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <system_error>
#include <vector>

#include "clusterbake/log.h"

namespace clusterbake::server {
namespace fs = std::filesystem;
namespace {

// The writer's process id of a temporary "NAME.tmp.PID.N", or 0 when `name` is not one.
long temporary_writer(const std::string& name) {
    const size_t tmp = name.rfind(".tmp.");
    if (tmp == std::string::npos) return 0;
    const std::string rest = name.substr(tmp + 5);
    const size_t dot = rest.find('.');
    if (dot == std::string::npos || dot == 0) return 0;
    long pid = 0;
    for (size_t i = 0; i < dot; ++i) {
        if (rest[i] < '0' || rest[i] > '9') return 0;
        pid = pid * 10 + (rest[i] - '0');
        if (pid > (1L << 30)) return 0;
    }
    return pid;
}

bool process_alive(long pid) { return ::kill(pid_t(pid), 0) == 0 || errno == EPERM; }

}  // namespace

size_t CacheJanitor::remove_stale_temporaries() {
    const std::lock_guard<std::mutex> lock(mutex_);
    std::error_code ec;
    size_t removed = 0;
    for (const fs::directory_entry& entry : fs::directory_iterator(directory_, ec)) {
        const long pid = temporary_writer(entry.path().filename().string());
        if (pid <= 0 || process_alive(pid)) continue;
        if (fs::remove(entry.path(), ec)) {
            ++removed;
            log_info("cache: removed " + entry.path().string() + " (its writer is gone)");
        }
    }
    return removed;
}

void CacheJanitor::touch(const std::string& path) {
    std::error_code ec;
    fs::last_write_time(path, fs::file_time_type::clock::now(), ec);
}

size_t CacheJanitor::evict() {
    if (max_bytes_ == 0) return 0;
    const std::lock_guard<std::mutex> lock(mutex_);
    struct File {
        fs::path path;
        fs::file_time_type used;
        uintmax_t bytes;
    };
    std::vector<File> files;
    uintmax_t total = 0;
    std::error_code ec;
    for (const fs::directory_entry& entry : fs::directory_iterator(directory_, ec)) {
        std::error_code entry_ec;
        if (!entry.is_regular_file(entry_ec)) continue;
        // A writer's temporary is being written now (stale ones are removed at start-up).
        if (temporary_writer(entry.path().filename().string()) > 0) continue;
        const uintmax_t bytes = entry.file_size(entry_ec);
        const fs::file_time_type used = entry.last_write_time(entry_ec);
        if (entry_ec) continue;
        files.push_back({entry.path(), used, bytes});
        total += bytes;
    }
    if (total <= max_bytes_) return 0;
    std::sort(files.begin(), files.end(),
              [](const File& a, const File& b) { return a.used < b.used; });
    size_t removed = 0;
    for (const File& file : files) {
        if (total <= max_bytes_) break;
        if (fs::remove(file.path, ec)) {
            total -= file.bytes;
            ++removed;
            log_info("cache: evicted " + file.path.string() + " (" +
                     std::to_string(file.bytes) + " bytes, least recently used)");
        }
    }
    return removed;
}

}  // namespace clusterbake::server
