// libFuzzer harness: the hierarchy file loader must reject any byte string cleanly, and what it
// accepts must validate.
//
// A mutated file almost never matches its two checksums, so the loader would stop there and the
// section table, the counts and validate_cluster_tree would never see a mutation. Each input is
// therefore loaded twice: as it is (which tests the checksum checks themselves), and with both
// checksums recomputed for the mutated bytes, so the mutation gets past them. They are computed
// here from the format described in cluster_cache.h: the loader needs no fuzz-only entry point.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "clusterbake/cluster_cache.h"
#include "clusterbake/hash.h"

namespace {

using namespace clusterbake;

// File layout, from cluster_cache.h.
constexpr size_t kHeaderSize = 160;
constexpr size_t kSectionTableOffset = 48;
constexpr size_t kSectionEntrySize = 24;  // u32 id, u32 reserved, u64 offset, u64 size
constexpr size_t kSectionCount = 4;
constexpr size_t kPayloadChecksumOffset = 144;
constexpr size_t kHeaderChecksumOffset = 152;
constexpr uint64_t kChecksumChunk = uint64_t(1) << 20;

uint64_t u64_at(const std::vector<uint8_t>& bytes, size_t at) {
    uint64_t value;
    std::memcpy(&value, bytes.data() + at, sizeof value);
    return value;
}

void put_u64(std::vector<uint8_t>& bytes, size_t at, uint64_t value) {
    std::memcpy(bytes.data() + at, &value, sizeof value);
}

// Writes the payload checksum (XXH64 over the XXH64s of each section's 1 MiB chunks) for the
// sections the table names, when they all lie inside the file; then the header checksum.
void patch_checksums(std::vector<uint8_t>& bytes) {
    if (bytes.size() < kHeaderSize) return;
    std::vector<uint64_t> digests;
    bool sections_inside = true;
    for (size_t s = 0; s < kSectionCount && sections_inside; ++s) {
        const size_t entry = kSectionTableOffset + s * kSectionEntrySize;
        const uint64_t offset = u64_at(bytes, entry + 8), size = u64_at(bytes, entry + 16);
        sections_inside = offset <= bytes.size() && size <= bytes.size() - offset;
        for (uint64_t at = 0; sections_inside && at < size; at += kChecksumChunk)
            digests.push_back(hash_bytes(bytes.data() + offset + at,
                                         size_t(std::min(kChecksumChunk, size - at))));
    }
    if (sections_inside)
        put_u64(bytes, kPayloadChecksumOffset,
                hash_bytes(digests.data(), digests.size() * sizeof(uint64_t)));
    put_u64(bytes, kHeaderChecksumOffset, hash_bytes(bytes.data(), kHeaderChecksumOffset));
}

void load(std::span<const uint8_t> bytes) {
    Expected<ClusterTree> tree = deserialize_cluster_tree(bytes, 0);
    // Anything accepted must pass validation again.
    if (tree && !validate_cluster_tree(*tree)) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    load(std::span(data, size));
    std::vector<uint8_t> patched(data, data + size);
    patch_checksums(patched);
    if (!std::equal(patched.begin(), patched.end(), data)) load(patched);
    return 0;
}
