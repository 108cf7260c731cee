#include "clusterbake/hash.h"

#include <bit>
#include <cstring>

namespace clusterbake {
namespace {

constexpr uint64_t kPrime1 = 0x9E3779B185EBCA87ull;
constexpr uint64_t kPrime2 = 0xC2B2AE3D27D4EB4Full;
constexpr uint64_t kPrime3 = 0x165667B19E3779F9ull;
constexpr uint64_t kPrime4 = 0x85EBCA77C2B2AE63ull;
constexpr uint64_t kPrime5 = 0x27D4EB2F165667C5ull;

inline uint64_t read64(const uint8_t* p) {
    uint64_t v;
    std::memcpy(&v, p, 8);
    if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap64(v);
    return v;
}
inline uint32_t read32(const uint8_t* p) {
    uint32_t v;
    std::memcpy(&v, p, 4);
    if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap32(v);
    return v;
}
inline uint64_t round(uint64_t acc, uint64_t input) {
    acc += input * kPrime2;
    acc = std::rotl(acc, 31);
    return acc * kPrime1;
}
inline uint64_t merge_round(uint64_t acc, uint64_t lane) {
    acc ^= round(0, lane);
    return acc * kPrime1 + kPrime4;
}

}  // namespace

Hasher::Hasher(uint64_t seed) : seed_(seed) {
    lanes_[0] = seed + kPrime1 + kPrime2;
    lanes_[1] = seed + kPrime2;
    lanes_[2] = seed;
    lanes_[3] = seed - kPrime1;
}

void Hasher::update(const void* data, size_t size) {
    // An empty std::vector gives (nullptr, 0), and memcpy from a null pointer is undefined even
    // for 0 bytes.
    if (size == 0) return;
    const uint8_t* p = static_cast<const uint8_t*>(data);
    total_ += size;
    if (buffered_ + size < 32) {
        std::memcpy(buffer_ + buffered_, p, size);
        buffered_ += size;
        return;
    }
    if (buffered_ > 0) {
        const size_t fill = 32 - buffered_;
        std::memcpy(buffer_ + buffered_, p, fill);
        for (int i = 0; i < 4; ++i) lanes_[i] = round(lanes_[i], read64(buffer_ + 8 * i));
        p += fill;
        size -= fill;
        buffered_ = 0;
    }
    while (size >= 32) {
        for (int i = 0; i < 4; ++i) lanes_[i] = round(lanes_[i], read64(p + 8 * i));
        p += 32;
        size -= 32;
    }
    std::memcpy(buffer_, p, size);
    buffered_ = size;
}

uint64_t Hasher::digest() const {
    uint64_t h;
    if (total_ >= 32) {
        h = std::rotl(lanes_[0], 1) + std::rotl(lanes_[1], 7) + std::rotl(lanes_[2], 12) +
            std::rotl(lanes_[3], 18);
        for (int i = 0; i < 4; ++i) h = merge_round(h, lanes_[i]);
    } else {
        h = seed_ + kPrime5;
    }
    h += total_;
    const uint8_t* p = buffer_;
    size_t left = buffered_;
    while (left >= 8) {
        h ^= round(0, read64(p));
        h = std::rotl(h, 27) * kPrime1 + kPrime4;
        p += 8;
        left -= 8;
    }
    if (left >= 4) {
        h ^= uint64_t(read32(p)) * kPrime1;
        h = std::rotl(h, 23) * kPrime2 + kPrime3;
        p += 4;
        left -= 4;
    }
    while (left > 0) {
        h ^= (*p) * kPrime5;
        h = std::rotl(h, 11) * kPrime1;
        ++p;
        --left;
    }
    h ^= h >> 33;
    h *= kPrime2;
    h ^= h >> 29;
    h *= kPrime3;
    h ^= h >> 32;
    return h;
}

uint64_t hash_bytes(const void* data, size_t size, uint64_t seed) {
    Hasher hasher(seed);
    hasher.update(data, size);
    return hasher.digest();
}

std::string hex64(uint64_t value) {
    static const char* digits = "0123456789abcdef";
    std::string out(16, '0');
    for (int i = 15; i >= 0; --i, value >>= 4) out[i] = digits[value & 0xf];
    return out;
}

}  // namespace clusterbake
