#include "clusterbake/cluster_build.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <numeric>

#include "clusterbake/hierarchy_stats.h"
#include "embree_reference_bvh.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

// Checks every structural invariant of a tree built over `scene`.
void expect_valid_tree(const Scene& scene, const ClusterTree& tree) {
    const size_t n = scene.triangle_count();
    ASSERT_EQ(tree.node_count(), 2 * n - 1);
    ASSERT_EQ(tree.triangle_order.size(), n);
    ASSERT_EQ(tree.area.size(), tree.node_count());
    ASSERT_EQ(tree.cone.size(), tree.node_count());
    EXPECT_EQ(tree.nodes[0].first_triangle, 0u);
    EXPECT_EQ(tree.nodes[0].triangle_count, n);

    std::vector<int> seen(n, 0);
    for (uint32_t t : tree.triangle_order) {
        ASSERT_LT(t, n);
        ++seen[t];
    }
    for (size_t t = 0; t < n; ++t) ASSERT_EQ(seen[t], 1) << "triangle " << t;

    size_t leaves = 0;
    for (uint32_t i = 0; i < tree.node_count(); ++i) {
        const ClusterNode& node = tree.nodes[i];
        if (tree.is_leaf(i)) {
            ++leaves;
            const uint32_t t = tree.leaf_triangle(i);
            EXPECT_EQ(node.bounds, scene.triangle_bounds(t)) << "leaf " << i;
            EXPECT_FLOAT_EQ(tree.area[i], scene.area[t]);
            continue;
        }
        const uint32_t l = tree.left_child(i), r = tree.right_child(i);
        ASSERT_LT(r, tree.node_count());
        const ClusterNode& a = tree.nodes[l];
        const ClusterNode& b = tree.nodes[r];
        // Child ranges partition the parent's range, left then right.
        EXPECT_EQ(a.first_triangle, node.first_triangle) << "node " << i;
        EXPECT_EQ(b.first_triangle, a.first_triangle + a.triangle_count) << "node " << i;
        EXPECT_EQ(a.triangle_count + b.triangle_count, node.triangle_count) << "node " << i;
        EXPECT_GE(a.triangle_count, 1u);
        EXPECT_GE(b.triangle_count, 1u);
        EXPECT_TRUE(node.bounds.contains(a.bounds)) << "node " << i;
        EXPECT_TRUE(node.bounds.contains(b.bounds)) << "node " << i;
        EXPECT_EQ(node.bounds, merge(a.bounds, b.bounds)) << "node " << i << " is not tight";
        // Area sums in float: relative 1e-5 of the parent.
        EXPECT_NEAR(tree.area[i], tree.area[l] + tree.area[r], 1e-5 * tree.area[i]);
    }
    EXPECT_EQ(leaves, n);

    // Every triangle's normal lies in the cone of every ancestor: check the root and its children.
    for (uint32_t i : {0u, tree.is_leaf(0) ? 0u : 1u}) {
        const NormalCone& cone = tree.cone[i];
        const ClusterNode& node = tree.nodes[i];
        for (uint32_t p = node.first_triangle; p < node.first_triangle + node.triangle_count; ++p)
            EXPECT_GE(dot(cone.axis, scene.normal[tree.triangle_order[p]]),
                      cone.cos_half_angle - 1e-5f);
    }
}

TEST(ClusterBuild, InvariantsOnFurnitureGrid) {
    const Scene scene = testing::make_box_grid(12, 9, 3);
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree) << tree.status().to_string();
    expect_valid_tree(scene, *tree);
}

TEST(ClusterBuild, SingleTriangleIsOneLeaf) {
    Scene scene;
    scene.materials.push_back({});
    scene.objects.push_back({});
    ASSERT_TRUE(scene.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0, 0));
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree);
    expect_valid_tree(scene, *tree);
    EXPECT_TRUE(tree->is_leaf(0));
    EXPECT_EQ(tree->max_depth(), 0u);
}

TEST(ClusterBuild, EmptySceneIsAnError) {
    Scene scene;
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_FALSE(tree);
    EXPECT_EQ(tree.status().code(), StatusCode::kInvalidInput);
}

TEST(ClusterBuild, CoincidentTrianglesGiveABalancedTree) {
    // 4096 copies of one triangle: every split costs the same, so only the balance tie-break
    // keeps the tree from becoming a 4096-deep list.
    Scene scene;
    scene.materials.push_back({});
    scene.objects.push_back({});
    for (int i = 0; i < 4096; ++i) ASSERT_TRUE(scene.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0, 0));
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree);
    expect_valid_tree(scene, *tree);
    EXPECT_EQ(tree->max_depth(), 12u);
}

TEST(ClusterBuild, SameTreeForAnyThreadCountAndCutoff) {
    const Scene scene = testing::make_box_grid(20, 20, 2);
    ASSERT_GT(scene.triangle_count(), 4000u);
    BuildSettings one_thread;
    one_thread.threads = 1;
    BuildSettings parallel;
    parallel.threads = 2;
    parallel.parallel_cutoff = 64;  // many parallel tasks, racing if anything were shared
    Expected<ClusterTree> a = build_cluster_tree(scene, one_thread);
    Expected<ClusterTree> b = build_cluster_tree(scene, parallel);
    ASSERT_TRUE(a && b);
    ASSERT_EQ(a->nodes.size(), b->nodes.size());
    EXPECT_EQ(0, std::memcmp(a->nodes.data(), b->nodes.data(), a->nodes.size() * sizeof(ClusterNode)));
    EXPECT_EQ(a->triangle_order, b->triangle_order);
    EXPECT_EQ(a->area, b->area);
}

TEST(ClusterBuild, SahCostWithinTwoPercentOfEmbreeMedium) {
    for (const Scene& scene : {testing::make_box_grid(16, 12, 3), testing::make_box_grid(40, 3, 1)}) {
        Expected<ClusterTree> tree = build_cluster_tree(scene);
        ASSERT_TRUE(tree);
        const std::vector<Bounds3f> boxes = scene.all_triangle_bounds();
        const testing::ReferenceBvh embree = testing::build_embree_reference_bvh(boxes, 0);
        ASSERT_EQ(embree.max_leaf_size, 1u);
        ASSERT_EQ(embree.nodes, tree->node_count());
        const double ours = sah_cost(*tree);
        // The bound: no worse than Embree's MEDIUM build by more than 2%.
        EXPECT_LE(ours, embree.sah_cost * 1.02) << "ours " << ours << " embree " << embree.sah_cost;
    }
}

TEST(ClusterBuild, CancellationStopsTheBuild) {
    const Scene scene = testing::make_box_grid(20, 20, 2);
    Progress progress;
    progress.cancel();
    Expected<ClusterTree> tree = build_cluster_tree(scene, {}, &progress);
    ASSERT_FALSE(tree);
    EXPECT_EQ(tree.status().code(), StatusCode::kCancelled);
}

TEST(ClusterBuild, ProgressReachesOne) {
    const Scene scene = testing::make_box_grid(10, 10, 2);
    double last = -1.0;
    bool monotone = true;
    Progress progress([&](std::string_view stage, double fraction) {
        EXPECT_EQ(stage, "build");
        if (fraction < last) monotone = false;
        last = fraction;
    });
    BuildSettings sequential;
    sequential.threads = 1;
    ASSERT_TRUE(build_cluster_tree(scene, sequential, &progress));
    EXPECT_TRUE(monotone);
    EXPECT_DOUBLE_EQ(last, 1.0);
}

TEST(ClusterBuild, ParallelProgressCallsNeverOverlap) {
    // The parallel build reports from its workers; Progress serialises the calls, so a callback
    // with state of its own (the CLI's progress bar) needs no lock. Without that, two workers
    // inside the callback at once raced on the bar's string (an ASan report in CI).
    const Scene scene = testing::make_box_grid(24, 24, 2);
    ASSERT_GT(scene.triangle_count(), 4096u * 4);  // several parallel subtrees
    std::atomic<int> inside{0};
    std::atomic<int> overlaps{0}, calls{0};
    Progress progress([&](std::string_view, double) {
        if (inside.fetch_add(1) != 0) ++overlaps;
        ++calls;
        std::this_thread::sleep_for(std::chrono::microseconds(200));  // widen the window
        inside.fetch_sub(1);
    });
    BuildSettings parallel;
    parallel.threads = 4;
    ASSERT_TRUE(build_cluster_tree(scene, parallel, &progress));
    EXPECT_GT(calls.load(), 4);
    EXPECT_EQ(overlaps.load(), 0);
}

TEST(HierarchyStats, ObjectCoherenceIsOneForSeparatedObjects) {
    // Well separated cubes: each must be a subtree of its own.
    const Scene scene = testing::make_box_grid(6, 6, 1);
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree);
    const ObjectCoherence c = object_coherence(scene, *tree);
    EXPECT_EQ(c.objects, scene.objects.size());
    EXPECT_DOUBLE_EQ(c.mean, 1.0);
}

TEST(HierarchyStats, ObjectCoherenceDropsForInterleavedObjects) {
    // Two objects whose triangles alternate in space cannot be subtrees of their own.
    Scene scene;
    scene.materials.push_back({});
    scene.objects.resize(2);
    for (int i = 0; i < 64; ++i) {
        const float x = float(i);
        ASSERT_TRUE(scene.add_triangle({x, 0, 0}, {x + 0.5f, 0, 0}, {x, 0.5f, 0}, 0, uint32_t(i % 2)));
    }
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree);
    const ObjectCoherence c = object_coherence(scene, *tree);
    EXPECT_LT(c.mean, 0.6);
    EXPECT_GE(c.mean, 0.5);
}

TEST(HierarchyStats, SahCostOfTwoLeaves) {
    Scene scene;
    scene.materials.push_back({});
    scene.objects.push_back({});
    ASSERT_TRUE(scene.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 1}, 0, 0));
    ASSERT_TRUE(scene.add_triangle({2, 0, 0}, {3, 0, 0}, {2, 1, 1}, 0, 0));
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree);
    // Leaves: unit cubes (area 6 each); root: 3x1x1 box (area 14). (14 + 12) / 14.
    EXPECT_NEAR(sah_cost(*tree), 26.0 / 14.0, 1e-12);
}

}  // namespace
}  // namespace clusterbake
