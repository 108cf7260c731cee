// The hierarchy on disk (paper 2.3: "compute the scene hierarchy once, save the result").
//
// File format, version 1, all integers little-endian (file offsets in bytes):
//   0   magic "CLBKHIER" (8 bytes)
//   8   u32 format version (kClusterFileVersion)
//   12  u32 byte-order mark 0x01020304 as written by a little-endian writer
//   16  u64 key: hierarchy_key() of the geometry and build settings
//   24  u64 triangle count n
//   32  u64 node count (2n - 1)
//   40  u32 section count (4), u32 reserved (0)
//   48  4 x { u32 section id, u32 reserved, u64 offset, u64 size }   (section table)
//   144 u64 checksum of the payload: XXH64 of the XXH64s of each section's 1 MiB chunks
//   152 u64 checksum of bytes [0, 152), XXH64
//   160 payload: the sections in table order, contiguous, ending exactly at the file's end:
//       1 nodes (ClusterNode, 32 bytes each), 2 triangle order (u32), 3 node area (f32),
//       4 normal cones (4 x f32: axis, cos half angle).
// The loader rejects anything else: short or trailing bytes, a foreign magic, another version or
// byte order, a wrong key, sizes that disagree with the counts, a bad checksum, and then
// validates the whole tree (ranges, topology, bounds, permutation, finite values).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "clusterbake/cluster_build.h"
#include "clusterbake/cluster_tree.h"
#include "clusterbake/progress.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"

namespace clusterbake {

inline constexpr uint32_t kClusterFileVersion = 1;

// A hash of the canonical world-space geometry (triangle corners in scene order, as float bits),
// the build settings that change the tree, and the format version.
uint64_t hierarchy_key(const Scene& scene, const BuildSettings& settings);

std::vector<uint8_t> serialize_cluster_tree(const ClusterTree& tree, uint64_t key);

// Parses and validates a file image. expected_key = 0 accepts any key. With a scene, the leaves
// are also checked against its triangles (count and leaf boxes).
Expected<ClusterTree> deserialize_cluster_tree(std::span<const uint8_t> bytes, uint64_t expected_key,
                                               const Scene* scene = nullptr);

// Checks a tree's invariants; kCorrupt with the first violation found. Linear time.
Status validate_cluster_tree(const ClusterTree& tree, const Scene* scene = nullptr);

// Atomic: temporary file, fsync, rename.
Status save_cluster_tree(const std::string& path, const ClusterTree& tree, uint64_t key);
Expected<ClusterTree> load_cluster_tree(const std::string& path, uint64_t expected_key,
                                        const Scene* scene = nullptr);

}  // namespace clusterbake
