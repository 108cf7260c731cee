// Internal: a whole file read into memory, with a size cap; the one way engine inputs are read.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "clusterbake/status.h"

namespace clusterbake::detail {

// kIoError naming the path when it cannot be opened or read; kTooLarge when it is over
// `max_bytes` (checked before reading).
Expected<std::vector<uint8_t>> read_whole_file(
    const std::string& path, size_t max_bytes = std::numeric_limits<size_t>::max());

}  // namespace clusterbake::detail
