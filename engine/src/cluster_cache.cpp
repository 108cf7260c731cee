#include "clusterbake/cluster_cache.h"

#include <sys/stat.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <memory>
#include <cstdio>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "atomic_write.h"
#include "clusterbake/hash.h"

namespace clusterbake {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the hierarchy file is written as raw little-endian arrays");

constexpr char kMagic[8] = {'C', 'L', 'B', 'K', 'H', 'I', 'E', 'R'};
constexpr uint32_t kByteOrderMark = 0x01020304u;
constexpr uint32_t kSectionCount = 4;
constexpr size_t kHeaderSize = 160;
constexpr size_t kPayloadChecksumOffset = 144;
constexpr size_t kHeaderChecksumOffset = 152;
constexpr size_t kSectionTableOffset = 48;
// Bumped whenever the builder would produce a different tree for the same input.
constexpr uint32_t kBuilderRevision = 1;

enum SectionId : uint32_t { kNodes = 1, kOrder = 2, kArea = 3, kCones = 4 };

struct SectionEntry {
    uint32_t id;
    uint32_t reserved;
    uint64_t offset;
    uint64_t size;
};
static_assert(sizeof(SectionEntry) == 24);
static_assert(sizeof(NormalCone) == 16);

Status corrupt(const std::string& what) { return {StatusCode::kCorrupt, "hierarchy file: " + what}; }

template <typename T>
void put(std::vector<uint8_t>& out, size_t at, const T& value) {
    std::memcpy(out.data() + at, &value, sizeof(T));
}
template <typename T>
T get(std::span<const uint8_t> in, size_t at) {
    T value;
    std::memcpy(&value, in.data() + at, sizeof(T));
    return value;
}

// The payload checksum: XXH64 over the XXH64 digests of every 1 MiB chunk of each section, in
// order. Chunks hash in parallel, so checking a large file is not bound to one core, and the
// result depends only on the bytes.
uint64_t payload_checksum(const std::array<const void*, kSectionCount>& sections,
                          const std::array<uint64_t, kSectionCount>& sizes) {
    constexpr uint64_t kChunk = uint64_t(1) << 20;
    struct Chunk { const uint8_t* data; uint64_t size; };
    std::vector<Chunk> chunks;
    for (uint32_t s = 0; s < kSectionCount; ++s)
        for (uint64_t at = 0; at < sizes[s]; at += kChunk)
            chunks.push_back({static_cast<const uint8_t*>(sections[s]) + at, std::min(kChunk, sizes[s] - at)});
    std::vector<uint64_t> digests(chunks.size());
    tbb::parallel_for(size_t(0), chunks.size(), [&](size_t c) {
        digests[c] = hash_bytes(chunks[c].data, chunks[c].size);
    });
    return hash_bytes(digests.data(), digests.size() * sizeof(uint64_t));
}

}  // namespace

uint64_t hierarchy_key(const Scene& scene, const BuildSettings& settings) {
    (void)settings;  // threads and parallel_cutoff do not change the tree (cluster_build.h)
    Hasher h(0x636c75737465ull);
    h.update_value(kClusterFileVersion);
    h.update_value(kBuilderRevision);
    const uint64_t n = scene.triangle_count();
    h.update_value(n);
    h.update_span(std::span<const Vec3f>(scene.p0));
    h.update_span(std::span<const Vec3f>(scene.p1));
    h.update_span(std::span<const Vec3f>(scene.p2));
    const uint64_t key = h.digest();
    return key == 0 ? 1 : key;  // 0 means "any key" to the loader
}

std::vector<uint8_t> serialize_cluster_tree(const ClusterTree& tree, uint64_t key) {
    const uint64_t sizes[kSectionCount] = {
        tree.nodes.size() * sizeof(ClusterNode), tree.triangle_order.size() * sizeof(uint32_t),
        tree.area.size() * sizeof(float), tree.cone.size() * sizeof(NormalCone)};
    const void* data[kSectionCount] = {tree.nodes.data(), tree.triangle_order.data(),
                                       tree.area.data(), tree.cone.data()};
    uint64_t total = kHeaderSize;
    for (uint64_t s : sizes) total += s;
    std::vector<uint8_t> out(total, 0);

    std::memcpy(out.data(), kMagic, 8);
    put(out, 8, kClusterFileVersion);
    put(out, 12, kByteOrderMark);
    put(out, 16, key);
    put(out, 24, uint64_t(tree.triangle_order.size()));
    put(out, 32, uint64_t(tree.nodes.size()));
    put(out, 40, kSectionCount);
    uint64_t offset = kHeaderSize;
    for (uint32_t s = 0; s < kSectionCount; ++s) {
        put(out, kSectionTableOffset + s * sizeof(SectionEntry),
            SectionEntry{s + 1, 0, offset, sizes[s]});
        if (sizes[s] > 0) std::memcpy(out.data() + offset, data[s], sizes[s]);
        offset += sizes[s];
    }
    put(out, kPayloadChecksumOffset,
        payload_checksum({data[0], data[1], data[2], data[3]}, {sizes[0], sizes[1], sizes[2], sizes[3]}));
    put(out, kHeaderChecksumOffset, hash_bytes(out.data(), kHeaderChecksumOffset));
    return out;
}

namespace {

// The first problem with node i on its own, or "" when there is none. Together with the root's
// range, these local checks prove the whole tree: by induction over triangle counts, the subtree
// of a node over k triangles then occupies exactly the ids [i, i + 2k - 1), so every node is
// reached once and child ranges partition their parent's.
std::string node_problem(const ClusterTree& tree, uint64_t i, const Scene* scene) {
    const uint64_t node_count = tree.nodes.size(), n = tree.triangle_order.size();
    const ClusterNode& node = tree.nodes[i];
    const NormalCone& c = tree.cone[i];
    // Comparisons written so that NaN fails them.
    if (!(is_finite(node.bounds.lower) && is_finite(node.bounds.upper) && !node.bounds.empty()))
        return "empty or non-finite bounds";
    if (!(tree.area[i] >= 0.0f && tree.area[i] < 3.4e38f)) return "a bad area";
    const float axis_length_sq = dot(c.axis, c.axis);
    if (!(axis_length_sq > 0.998f && axis_length_sq < 1.002f && c.cos_half_angle >= -1.0f &&
          c.cos_half_angle <= 1.0f))
        return "a bad normal cone";
    const uint64_t first = node.first_triangle, count = node.triangle_count;
    if (count == 0 || first >= n || count > n - first) return "a triangle range out of bounds";
    if (count == 1) {
        if (scene && !(node.bounds == scene->triangle_bounds(tree.triangle_order[first])))
            return "a box that does not bound its triangle";
        return {};
    }
    const uint64_t left = i + 1;
    if (left >= node_count) return "no left child";
    const ClusterNode& l = tree.nodes[left];
    if (l.triangle_count == 0 || l.triangle_count >= count) return "a bad split";
    const uint64_t right = i + 2 * uint64_t(l.triangle_count);
    if (right >= node_count) return "no right child";
    const ClusterNode& r = tree.nodes[right];
    if (l.first_triangle != first || r.first_triangle != first + l.triangle_count ||
        r.triangle_count != count - l.triangle_count)
        return "children that do not partition its triangle range";
    if (!node.bounds.contains(l.bounds) || !node.bounds.contains(r.bounds))
        return "bounds that do not contain its children";
    return {};
}

}  // namespace

Status validate_cluster_tree(const ClusterTree& tree, const Scene* scene) {
    const uint64_t n = tree.triangle_order.size();
    if (n == 0) return corrupt("no triangles");
    if (tree.nodes.size() != 2 * n - 1)
        return corrupt("node count " + std::to_string(tree.nodes.size()) + " != 2 * triangles - 1");
    if (tree.area.size() != tree.nodes.size() || tree.cone.size() != tree.nodes.size())
        return corrupt("per-node arrays differ in length from the node array");
    if (scene && scene->triangle_count() != n)
        return corrupt("tree has " + std::to_string(n) + " triangles, scene has " +
                       std::to_string(scene->triangle_count()));
    if (tree.nodes[0].first_triangle != 0 || tree.nodes[0].triangle_count != n)
        return corrupt("the root does not cover every triangle");

    std::vector<uint8_t> seen(n, 0);
    for (uint64_t p = 0; p < n; ++p) {
        const uint32_t t = tree.triangle_order[p];
        if (t >= n || seen[t]) return corrupt("triangle order is not a permutation at " + std::to_string(p));
        seen[t] = 1;
    }
    // The lowest failing node, found in parallel; the same message for any thread count.
    const uint64_t node_count = tree.nodes.size();
    const uint64_t first_bad = tbb::parallel_reduce(
        tbb::blocked_range<uint64_t>(0, node_count, 4096), node_count,
        [&](const tbb::blocked_range<uint64_t>& range, uint64_t lowest) {
            for (uint64_t i = range.begin(); i < range.end() && i < lowest; ++i)
                if (!node_problem(tree, i, scene).empty()) return i;
            return lowest;
        },
        [](uint64_t a, uint64_t b) { return std::min(a, b); });
    if (first_bad < node_count)
        return corrupt("nodes[" + std::to_string(first_bad) + "] has " +
                       node_problem(tree, first_bad, scene));
    return Status::ok();
}

namespace {

// What a checked header says about the rest of the file.
struct Layout {
    uint64_t triangles = 0, nodes = 0;
    uint64_t section_size[kSectionCount] = {};
    uint64_t payload_checksum = 0;
};

// Checks the header (the first kHeaderSize bytes, or fewer when the file is shorter) against
// itself, the expected key and the file's total size.
Expected<Layout> parse_header(std::span<const uint8_t> bytes, uint64_t file_size,
                              uint64_t expected_key) {
    if (bytes.size() < kHeaderSize)
        return corrupt("truncated header (" + std::to_string(bytes.size()) + " bytes)");
    if (std::memcmp(bytes.data(), kMagic, 8) != 0) return corrupt("not a clusterbake hierarchy file");
    if (get<uint32_t>(bytes, 12) != kByteOrderMark) return corrupt("foreign byte order");
    const uint32_t version = get<uint32_t>(bytes, 8);
    if (version != kClusterFileVersion)
        return corrupt("format version " + std::to_string(version) + ", expected " +
                       std::to_string(kClusterFileVersion));
    if (get<uint64_t>(bytes, kHeaderChecksumOffset) != hash_bytes(bytes.data(), kHeaderChecksumOffset))
        return corrupt("header checksum mismatch");
    const uint64_t key = get<uint64_t>(bytes, 16);
    if (expected_key != 0 && key != expected_key)
        return corrupt("key " + hex64(key) + " does not match the scene's " + hex64(expected_key));
    Layout layout;
    layout.triangles = get<uint64_t>(bytes, 24);
    layout.nodes = get<uint64_t>(bytes, 32);
    const uint64_t n = layout.triangles, nodes = layout.nodes;
    if (n == 0 || n > (uint64_t(1) << 31) || nodes != 2 * n - 1) return corrupt("bad counts");
    if (get<uint32_t>(bytes, 40) != kSectionCount || get<uint32_t>(bytes, 44) != 0)
        return corrupt("bad section count");
    const uint64_t expected_sizes[kSectionCount] = {nodes * sizeof(ClusterNode),
                                                    n * sizeof(uint32_t), nodes * sizeof(float),
                                                    nodes * sizeof(NormalCone)};
    uint64_t offset = kHeaderSize;
    for (uint32_t s = 0; s < kSectionCount; ++s) {
        const SectionEntry e = get<SectionEntry>(bytes, kSectionTableOffset + s * sizeof(SectionEntry));
        if (e.id != s + 1 || e.reserved != 0 || e.offset != offset || e.size != expected_sizes[s])
            return corrupt("bad section table entry " + std::to_string(s));
        layout.section_size[s] = e.size;
        offset += e.size;
    }
    if (file_size < offset)
        return corrupt("truncated: " + std::to_string(file_size) + " of " + std::to_string(offset) + " bytes");
    if (file_size > offset) return corrupt(std::to_string(file_size - offset) + " trailing bytes");
    layout.payload_checksum = get<uint64_t>(bytes, kPayloadChecksumOffset);
    return layout;
}

// Sizes the tree's arrays for the layout and returns where each section's bytes go.
std::array<void*, kSectionCount> allocate(ClusterTree& tree, const Layout& layout) {
    tree.nodes.resize(layout.nodes);
    tree.triangle_order.resize(layout.triangles);
    tree.area.resize(layout.nodes);
    tree.cone.resize(layout.nodes);
    return {tree.nodes.data(), tree.triangle_order.data(), tree.area.data(), tree.cone.data()};
}

// Checksums the sections where they landed (no second copy of the file), then validates.
Status finish(const ClusterTree& tree, const Layout& layout,
              const std::array<void*, kSectionCount>& sections, const Scene* scene) {
    const std::array<uint64_t, kSectionCount> sizes = {layout.section_size[0], layout.section_size[1],
                                                       layout.section_size[2], layout.section_size[3]};
    if (payload_checksum({sections[0], sections[1], sections[2], sections[3]}, sizes) !=
        layout.payload_checksum)
        return corrupt("payload checksum mismatch");
    return validate_cluster_tree(tree, scene);
}

}  // namespace

Expected<ClusterTree> deserialize_cluster_tree(std::span<const uint8_t> bytes,
                                               uint64_t expected_key, const Scene* scene) {
    Expected<Layout> layout = parse_header(bytes, bytes.size(), expected_key);
    if (!layout) return layout.status();
    ClusterTree tree;
    const std::array<void*, kSectionCount> sections = allocate(tree, *layout);
    uint64_t offset = kHeaderSize;
    for (uint32_t s = 0; s < kSectionCount; ++s) {
        std::memcpy(sections[s], bytes.data() + offset, layout->section_size[s]);
        offset += layout->section_size[s];
    }
    if (Status st = finish(tree, *layout, sections, scene); !st) return st;
    return tree;
}

Status save_cluster_tree(const std::string& path, const ClusterTree& tree, uint64_t key) {
    const std::vector<uint8_t> bytes = serialize_cluster_tree(tree, key);
    return detail::write_file_atomic(path, bytes);
}

Expected<ClusterTree> load_cluster_tree(const std::string& path, uint64_t expected_key,
                                        const Scene* scene) {
    std::unique_ptr<FILE, int (*)(FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
    if (!file) return Status(StatusCode::kIoError, "cannot open " + path);
    struct stat info {};
    if (fstat(fileno(file.get()), &info) != 0 || info.st_size < 0)
        return Status(StatusCode::kIoError, "cannot stat " + path);
    const auto with_path = [&](const Status& s) { return Status(s.code(), path + ": " + s.message()); };

    uint8_t header[kHeaderSize];
    const size_t header_bytes = std::fread(header, 1, kHeaderSize, file.get());
    Expected<Layout> layout =
        parse_header(std::span(header, header_bytes), uint64_t(info.st_size), expected_key);
    if (!layout) return with_path(layout.status());
    // Each section is read straight into its array: one copy of the data, not two.
    ClusterTree tree;
    const std::array<void*, kSectionCount> sections = allocate(tree, *layout);
    for (uint32_t s = 0; s < kSectionCount; ++s) {
        const size_t size = size_t(layout->section_size[s]);
        if (std::fread(sections[s], 1, size, file.get()) != size)
            return Status(StatusCode::kIoError, "cannot read " + path);
    }
    if (Status st = finish(tree, *layout, sections, scene); !st) return with_path(st);
    return tree;
}

}  // namespace clusterbake
