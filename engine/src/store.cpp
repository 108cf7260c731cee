#include <cstdio>
#include <filesystem>
#include <system_error>

#include "atomic_write.h"
#include "read_file.h"
#include "clusterbake/clusterbake.h"

namespace clusterbake {
namespace {

// A plain file name: no separator, not "." or "..", not empty, so a name can never leave the
// store's directory.
Status check_name(const std::string& name) {
    if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos ||
        name.find('\0') != std::string::npos)
        return Status(StatusCode::kInvalidInput, "store: '" + name + "' is not a plain file name");
    return Status::ok();
}

}  // namespace

std::string DirectoryStore::where(const std::string& name) const {
    return (std::filesystem::path(directory_) / name).string();
}

Expected<std::optional<std::vector<uint8_t>>> DirectoryStore::get(const std::string& name) const {
    if (Status s = check_name(name); !s) return s;
    const std::string path = where(name);
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) return std::optional<std::vector<uint8_t>>();
    Expected<std::vector<uint8_t>> bytes = detail::read_whole_file(path);
    if (!bytes) return bytes.status();
    // Least-recently-used eviction (the server's --cache-max-mb) goes by modification time.
    std::filesystem::last_write_time(path, std::filesystem::file_time_type::clock::now(), ec);
    return std::optional<std::vector<uint8_t>>(std::move(*bytes));
}

Status DirectoryStore::put(const std::string& name, std::span<const uint8_t> bytes) {
    if (Status s = check_name(name); !s) return s;
    std::error_code ec;
    std::filesystem::create_directories(directory_, ec);
    if (ec)
        return Status(StatusCode::kIoError,
                      "cannot create directory " + directory_ + ": " + ec.message());
    return detail::write_file_atomic(where(name), bytes);
}

Status DirectoryStore::remove(const std::string& name) {
    if (Status s = check_name(name); !s) return s;
    std::error_code ec;
    std::filesystem::remove(where(name), ec);
    if (ec) return Status(StatusCode::kIoError, "cannot remove " + where(name) + ": " + ec.message());
    return Status::ok();
}

}  // namespace clusterbake
