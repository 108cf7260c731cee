// Keeps the cache directory (scenes and hierarchies, DirectoryStore files) under its cap
// (--cache-max-mb): the least recently used files go first, "used" being the file's
// modification time, which DirectoryStore::get sets on every read and touch() sets on every
// use from memory. Also removes the temporary files of writers that were killed mid-write.
#pragma once

#include <cstddef>
#include <mutex>
#include <string>

namespace clusterbake::server {

class CacheJanitor {
public:
    // max_bytes 0: no cap (evict() does nothing).
    CacheJanitor(std::string directory, size_t max_bytes)
        : directory_(std::move(directory)), max_bytes_(max_bytes) {}

    // Removes "NAME.tmp.PID.N" files (engine/src/atomic_write.h) whose writer process is gone:
    // what a kill -9 during a write leaves. Returns how many were removed.
    size_t remove_stale_temporaries();
    // Marks a file (a path inside the directory) as just used.
    void touch(const std::string& path);
    // Deletes least-recently-used files until the directory's files fit the cap; returns how
    // many were deleted. A file deleted while still held in memory is simply written again or
    // re-read from the client: the cache is a cache.
    size_t evict();

private:
    std::string directory_;
    size_t max_bytes_;
    std::mutex mutex_;  // one eviction at a time
};

}  // namespace clusterbake::server
