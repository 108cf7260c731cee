#include "atomic_write.h"
#include "clusterbake/clusterbake.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace clusterbake::detail {

namespace {

Status io_error(const std::string& path, const char* step, int error) {
    return {StatusCode::kIoError, path + ": " + step + " failed: " + std::strerror(error)};
}

}  // namespace

Status write_file_atomic(const std::string& path, std::span<const uint8_t> bytes) {
    if (path.empty()) return {StatusCode::kIoError, "write: empty output path"};
    // A name unique to this process and call, so concurrent writers of the same file (two
    // server jobs caching one scene) never share a temporary; O_EXCL makes a clash an error.
    static std::atomic<uint64_t> counter{0};
    const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + "." +
                            std::to_string(counter.fetch_add(1));
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) return io_error(tmp, "open", errno);
    size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (n < 0) {
            if (errno == EINTR) continue;
            const int error = errno;
            ::close(fd);
            ::unlink(tmp.c_str());
            return io_error(tmp, "write", error);
        }
        done += size_t(n);
    }
    // fsync before rename: otherwise a crash can leave the new name pointing at empty data.
    if (::fsync(fd) != 0) {
        const int error = errno;
        ::close(fd);
        ::unlink(tmp.c_str());
        return io_error(tmp, "fsync", error);
    }
    if (::close(fd) != 0) {
        const int error = errno;
        ::unlink(tmp.c_str());
        return io_error(tmp, "close", error);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        const int error = errno;
        ::unlink(tmp.c_str());
        return io_error(path, "rename", error);
    }
    // Make the rename itself durable. Best effort: some file systems refuse fsync on a directory.
    const size_t slash = path.find_last_of('/');
    const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
    const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dir_fd >= 0) {
        ::fsync(dir_fd);
        ::close(dir_fd);
    }
    return Status::ok();
}

}  // namespace clusterbake::detail

namespace clusterbake {

Status write_file_atomically(const std::string& path, std::span<const uint8_t> bytes) {
    return detail::write_file_atomic(path, bytes);
}

}  // namespace clusterbake
