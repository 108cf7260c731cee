// Typed status for every public engine entry point: bad input and I/O are values, not crashes.
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace clusterbake {

enum class StatusCode {
    kOk = 0,
    kInvalidInput,  // malformed or out-of-range user data (glTF, flags, cache file contents)
    kUnsupported,   // valid input using a feature we do not handle (e.g. a required extension)
    kTooLarge,      // input over a configured cap (bytes, triangles)
    kIoError,       // file system failure
    kCorrupt,       // damaged on-disk data (cache file: checksum, truncation, foreign file)
    kCancelled,     // the caller asked to stop
    kNothingToBake, // well-formed input with nothing to bake: no triangles left, or no light
    kInternal,      // a bug: an invariant did not hold
};

const char* status_code_name(StatusCode code);

class [[nodiscard]] Status {
public:
    Status() = default;
    Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

    static Status ok() { return {}; }

    bool is_ok() const { return code_ == StatusCode::kOk; }
    explicit operator bool() const { return is_ok(); }
    StatusCode code() const { return code_; }
    const std::string& message() const { return message_; }

    // "invalid_input: meshes[3].primitives[0].indices: index 9001 >= vertex count 512"
    std::string to_string() const;

private:
    StatusCode code_ = StatusCode::kOk;
    std::string message_;
};

// A value or the Status that explains why there is none.
template <typename T>
class [[nodiscard]] Expected {
public:
    Expected(T value) : state_(std::move(value)) {}
    Expected(Status status) : state_(std::move(status)) {}

    bool has_value() const { return std::holds_alternative<T>(state_); }
    explicit operator bool() const { return has_value(); }

    T& value() & { return std::get<T>(state_); }
    const T& value() const& { return std::get<T>(state_); }
    T&& value() && { return std::get<T>(std::move(state_)); }
    T& operator*() & { return value(); }
    const T& operator*() const& { return value(); }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }

    // The failure; Status::ok() when a value is held.
    Status status() const { return has_value() ? Status::ok() : std::get<Status>(state_); }

private:
    std::variant<T, Status> state_;
};

}  // namespace clusterbake
