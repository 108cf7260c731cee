#include "clusterbake/cluster_cache.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "clusterbake/hash.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

class ClusterCacheTest : public ::testing::Test {
protected:
    void SetUp() override {
        scene_ = testing::make_box_grid(3, 2, 1);
        Expected<ClusterTree> tree = build_cluster_tree(scene_);
        ASSERT_TRUE(tree);
        tree_ = std::move(*tree);
        key_ = hierarchy_key(scene_, {});
        bytes_ = serialize_cluster_tree(tree_, key_);
        dir_ = std::filesystem::temp_directory_path() /
               ("clusterbake_cache_test_" + std::to_string(::getpid()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        std::filesystem::remove_all(dir_);
    }
    void TearDown() override { std::filesystem::remove_all(dir_); }

    // Recomputes both checksums, so a test can reach the validator behind them. Each section of
    // this small tree is one checksum chunk (< 1 MiB): the payload checksum hashes their digests.
    void reseal(std::vector<uint8_t>& bytes) const {
        const size_t sizes[4] = {tree_.nodes.size() * sizeof(ClusterNode),
                                 tree_.triangle_order.size() * 4, tree_.area.size() * 4,
                                 tree_.cone.size() * sizeof(NormalCone)};
        uint64_t digests[4];
        size_t at = 160;
        for (int s = 0; s < 4; ++s) {
            digests[s] = hash_bytes(bytes.data() + at, sizes[s]);
            at += sizes[s];
        }
        const uint64_t payload = hash_bytes(digests, sizeof(digests));
        std::memcpy(bytes.data() + 144, &payload, 8);
        const uint64_t header = hash_bytes(bytes.data(), 152);
        std::memcpy(bytes.data() + 152, &header, 8);
    }
    size_t nodes_offset() const { return 160; }
    size_t order_offset() const { return 160 + tree_.nodes.size() * sizeof(ClusterNode); }

    Scene scene_;
    ClusterTree tree_;
    uint64_t key_ = 0;
    std::vector<uint8_t> bytes_;
    std::filesystem::path dir_;
};

TEST_F(ClusterCacheTest, RoundTripIsExact) {
    Expected<ClusterTree> loaded = deserialize_cluster_tree(bytes_, key_, &scene_);
    ASSERT_TRUE(loaded) << loaded.status().to_string();
    EXPECT_EQ(serialize_cluster_tree(*loaded, key_), bytes_);
}

TEST_F(ClusterCacheTest, EveryTruncationFailsCleanly) {
    for (size_t size = 0; size < bytes_.size(); ++size) {
        Expected<ClusterTree> loaded =
            deserialize_cluster_tree(std::span(bytes_.data(), size), key_, &scene_);
        ASSERT_FALSE(loaded) << "prefix of " << size << " bytes was accepted";
        EXPECT_EQ(loaded.status().code(), StatusCode::kCorrupt);
    }
}

TEST_F(ClusterCacheTest, EveryFlippedByteFailsCleanly) {
    for (size_t at = 0; at < bytes_.size(); ++at) {
        std::vector<uint8_t> damaged = bytes_;
        damaged[at] ^= 0x5a;
        Expected<ClusterTree> loaded = deserialize_cluster_tree(damaged, key_, &scene_);
        ASSERT_FALSE(loaded) << "flip at byte " << at << " was accepted";
    }
}

TEST_F(ClusterCacheTest, TrailingBytesAreRejected) {
    std::vector<uint8_t> longer = bytes_;
    longer.push_back(0);
    Expected<ClusterTree> loaded = deserialize_cluster_tree(longer, key_);
    ASSERT_FALSE(loaded);
    EXPECT_NE(loaded.status().message().find("trailing"), std::string::npos);
}

TEST_F(ClusterCacheTest, ForeignFileAndWrongKeyAreRejected) {
    std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    png.resize(4096, 0);
    Expected<ClusterTree> foreign = deserialize_cluster_tree(png, 0);
    ASSERT_FALSE(foreign);
    EXPECT_NE(foreign.status().message().find("not a clusterbake hierarchy file"), std::string::npos);

    Expected<ClusterTree> wrong_key = deserialize_cluster_tree(bytes_, key_ ^ 1);
    ASSERT_FALSE(wrong_key);
    EXPECT_NE(wrong_key.status().message().find("does not match"), std::string::npos);
}

TEST_F(ClusterCacheTest, OutOfRangeDataBehindValidChecksumsIsRejected) {
    {
        std::vector<uint8_t> bad = bytes_;
        const uint32_t out_of_range = uint32_t(scene_.triangle_count());
        std::memcpy(bad.data() + order_offset(), &out_of_range, 4);
        reseal(bad);
        Expected<ClusterTree> loaded = deserialize_cluster_tree(bad, key_);
        ASSERT_FALSE(loaded);
        EXPECT_NE(loaded.status().message().find("permutation"), std::string::npos);
    }
    {
        // The left child of the root claims all triangles: the implicit topology breaks.
        std::vector<uint8_t> bad = bytes_;
        const uint32_t all = uint32_t(scene_.triangle_count());
        std::memcpy(bad.data() + nodes_offset() + sizeof(ClusterNode) + 28, &all, 4);
        reseal(bad);
        Expected<ClusterTree> loaded = deserialize_cluster_tree(bad, key_);
        ASSERT_FALSE(loaded);
        EXPECT_EQ(loaded.status().code(), StatusCode::kCorrupt);
    }
    {
        // A leaf box moved off its triangle is caught against the scene.
        std::vector<uint8_t> bad = bytes_;
        const size_t last_leaf = nodes_offset() + (tree_.nodes.size() - 1) * sizeof(ClusterNode);
        float x;
        std::memcpy(&x, bad.data() + last_leaf, 4);
        x = std::nextafter(x, 1e9f);
        std::memcpy(bad.data() + last_leaf, &x, 4);
        reseal(bad);
        Expected<ClusterTree> loaded = deserialize_cluster_tree(bad, key_, &scene_);
        ASSERT_FALSE(loaded);
    }
}

TEST_F(ClusterCacheTest, KeyDependsOnGeometry) {
    Scene moved = scene_;
    moved.p0[0].x += 1e-3f;
    EXPECT_NE(hierarchy_key(moved, {}), key_);
    BuildSettings other;
    other.threads = 1;
    EXPECT_EQ(hierarchy_key(scene_, other), key_) << "threads do not change the tree";
}

}  // namespace
}  // namespace clusterbake
