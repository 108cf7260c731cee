#include "read_file.h"

#include <filesystem>
#include <fstream>
#include <system_error>

namespace clusterbake::detail {

Expected<std::vector<uint8_t>> read_whole_file(const std::string& path, size_t max_bytes) {
    std::error_code ec;
    const uintmax_t size = std::filesystem::file_size(path, ec);
    // A file that is not there is the caller's bad input; any other failure is the system's.
    if (ec)
        return Status(ec == std::errc::no_such_file_or_directory ? StatusCode::kInvalidInput
                                                                 : StatusCode::kIoError,
                      "cannot read " + path + ": " + ec.message());
    if (size > max_bytes)
        return Status(StatusCode::kTooLarge, path + ": " + std::to_string(size) +
                                                 " bytes, over the cap of " +
                                                 std::to_string(max_bytes) + " bytes");
    std::vector<uint8_t> bytes(static_cast<size_t>(size));
    std::ifstream in(path, std::ios::binary);
    if (!in || !in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(size)))
        return Status(StatusCode::kIoError, "cannot read " + path);
    return bytes;
}

}  // namespace clusterbake::detail
