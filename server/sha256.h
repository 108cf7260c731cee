// SHA-256 (FIPS 180-4), for content addresses: a scene's id is the hash of its bytes, so two
// uploads of the same file share one id, and nobody can make a second file with the id of
// another's (a 64-bit hash could be forged).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>

namespace clusterbake::server {

std::array<uint8_t, 32> sha256(std::span<const uint8_t> bytes);
// Lowercase hex of the first `hex_digits` digits (at most 64) of the hash.
std::string sha256_hex(std::span<const uint8_t> bytes, size_t hex_digits = 64);

}  // namespace clusterbake::server
