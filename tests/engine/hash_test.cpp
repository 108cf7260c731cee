#include "clusterbake/hash.h"

#include <gtest/gtest.h>

#include <span>
#include <string>
#include <vector>

namespace clusterbake {
namespace {

// Published XXH64 test vectors (seed 0), so the checksum stays a known algorithm.
TEST(Hash, MatchesXxh64Vectors) {
    EXPECT_EQ(hash_bytes("", 0), 0xEF46DB3751D8E999ull);
    EXPECT_EQ(hash_bytes("a", 1), 0xD24EC4F1A98C6E5Bull);
    EXPECT_EQ(hash_bytes("abc", 3), 0x44BC2CF5AD770999ull);
    const std::string fox = "The quick brown fox jumps over the lazy dog";
    EXPECT_EQ(hash_bytes(fox.data(), fox.size()), 0x0B242D361FDA71BCull);
}

TEST(Hash, StreamingEqualsOneShot) {
    std::vector<uint8_t> data(1000);
    for (size_t i = 0; i < data.size(); ++i) data[i] = uint8_t(i * 37 + 11);
    const uint64_t whole = hash_bytes(data.data(), data.size(), 7);
    for (size_t piece : {1u, 3u, 31u, 32u, 33u, 100u}) {
        Hasher h(7);
        for (size_t at = 0; at < data.size(); at += piece)
            h.update(data.data() + at, std::min(piece, data.size() - at));
        EXPECT_EQ(h.digest(), whole) << "piece " << piece;
    }
}

// An empty vector's data() may be null; found by cluster_cache_fuzz (UBSan: null passed to
// memcpy), so the sanitizer build runs this.
TEST(Hash, EmptyInputMayBeNull) {
    const std::vector<uint64_t> empty;
    EXPECT_EQ(hash_bytes(empty.data(), 0), hash_bytes("", 0));
    Hasher h;
    h.update(nullptr, 0);
    h.update_span(std::span<const uint64_t>(empty));
    EXPECT_EQ(h.digest(), 0xEF46DB3751D8E999ull);
}

TEST(Hash, Hex) { EXPECT_EQ(hex64(0x0123456789abcdefull), "0123456789abcdef"); }

}  // namespace
}  // namespace clusterbake
