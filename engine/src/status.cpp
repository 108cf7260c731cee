#include "clusterbake/status.h"

namespace clusterbake {

const char* status_code_name(StatusCode code) {
    switch (code) {
        case StatusCode::kOk: return "ok";
        case StatusCode::kInvalidInput: return "invalid_input";
        case StatusCode::kUnsupported: return "unsupported";
        case StatusCode::kTooLarge: return "too_large";
        case StatusCode::kIoError: return "io_error";
        case StatusCode::kCorrupt: return "corrupt";
        case StatusCode::kCancelled: return "cancelled";
        case StatusCode::kInternal: return "internal";
        case StatusCode::kNothingToBake: return "nothing_to_bake";
    }
    return "unknown";
}

std::string Status::to_string() const {
    if (is_ok()) return "ok";
    return std::string(status_code_name(code_)) + ": " + message_;
}

}  // namespace clusterbake
