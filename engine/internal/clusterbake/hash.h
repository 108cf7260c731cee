// A fast 64-bit non-cryptographic hash for cache keys and file checksums (the XXH64 algorithm
// by Yann Collet, written from its public specification). Streaming, so large arrays can be
// fed piece by piece; the result does not depend on how the input was split.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace clusterbake {

class Hasher {
public:
    explicit Hasher(uint64_t seed = 0);

    void update(const void* data, size_t size);
    template <typename T>
    void update_value(const T& value) { update(&value, sizeof(T)); }
    template <typename T>
    void update_span(std::span<const T> values) { update(values.data(), values.size_bytes()); }

    uint64_t digest() const;

private:
    uint64_t lanes_[4];
    uint8_t buffer_[32];
    size_t buffered_ = 0;
    uint64_t total_ = 0;
    uint64_t seed_;
};

uint64_t hash_bytes(const void* data, size_t size, uint64_t seed = 0);

// 16 lower-case hex digits.
std::string hex64(uint64_t value);

}  // namespace clusterbake
