#include "clusterbake/output_coarsening.h"

#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "clusterbake/cluster_build.h"

namespace clusterbake {
namespace {

// One 2 x 2 m floor triangle split two levels (16 leaves), its leaves' H set by hand.
struct SplitFloor {
    Scene scene;
    ClusterTree tree;
    std::unique_ptr<RadiositySolution> solution;
    uint32_t root = 0;

    SplitFloor() {
        scene.materials.push_back(Material{});
        SceneObject object;
        object.triangle_count = 1;
        scene.objects.push_back(object);
        EXPECT_TRUE(scene.add_triangle({0, 0, 0}, {0, 0, 2}, {2, 0, 0}, 0, 0, {0, 1, 2}));
        Expected<ClusterTree> t = build_cluster_tree(scene);
        EXPECT_TRUE(t) << t.status().to_string();
        tree = std::move(*t);
        solution = std::make_unique<RadiositySolution>(
            RadiositySolution{ElementHierarchy(scene, tree), {}, {}, {}, nullptr});
        ElementHierarchy& elements = solution->elements;
        root = elements.element_of_triangle(0);
        const uint32_t first = elements.subdivide(root);
        for (uint32_t k = 0; k < 4; ++k) elements.subdivide(first + k);
        solution->radiosity.assign(elements.size(), Vec3f{});
        solution->irradiance.assign(elements.size(), Vec3f{});
    }
    std::vector<uint32_t> leaves() const {
        std::vector<uint32_t> out;
        const ElementHierarchy& elements = solution->elements;
        for (uint32_t e = 0; e < elements.size(); ++e)
            if (elements.is_surface(e) && elements.child_count(e) == 0) out.push_back(e);
        return out;
    }
    // Leaf H = a linear function of the centroid, different per channel.
    void set_linear() {
        for (uint32_t e : leaves()) {
            const Vec3f c = solution->elements.centroid(e);
            solution->irradiance[e] = {1.0f + c.x, 2.0f - 0.5f * c.z, 0.5f + 0.2f * c.x + c.z};
        }
    }
    size_t coarsen(ElementHierarchy& output) const {
        const std::vector<uint32_t> roots = {root};
        return coarsen_for_output(output, *solution, roots, {});
    }
};

TEST(OutputCoarsening, MergesEverythingWhereTheLightIsLinear) {
    SplitFloor floor;
    floor.set_linear();
    ElementHierarchy output = floor.solution->elements;
    EXPECT_EQ(floor.coarsen(output), 5u);  // the 4 children of the root, then the root
    EXPECT_EQ(output.child_count(floor.root), 0u);
    EXPECT_TRUE(output.merged(floor.root));
    // The solved hierarchy is untouched.
    EXPECT_EQ(floor.solution->elements.child_count(floor.root), 4u);
}

TEST(OutputCoarsening, KeepsTheLeavesWhereTheLightIsNotLinear) {
    SplitFloor floor;
    floor.set_linear();
    // One leaf 20% above the plane (the tolerance is 5%): its parent and the root stay split,
    // the three other children of the root merge.
    const ElementHierarchy& solved = floor.solution->elements;
    const uint32_t bumped_parent = solved.child(floor.root, 1);
    const uint32_t bumped = solved.child(bumped_parent, 2);
    floor.solution->irradiance[bumped] = floor.solution->irradiance[bumped] * 1.2f;
    ElementHierarchy output = solved;
    EXPECT_EQ(floor.coarsen(output), 3u);
    EXPECT_EQ(output.child_count(floor.root), 4u);
    EXPECT_EQ(output.child_count(bumped_parent), 4u);
    for (uint32_t k : {0u, 2u, 3u}) EXPECT_TRUE(output.merged(solved.child(floor.root, k)));

    // A bump of 3% is within the tolerance: everything merges.
    floor.set_linear();
    floor.solution->irradiance[bumped] = floor.solution->irradiance[bumped] * 1.03f;
    ElementHierarchy again = solved;
    EXPECT_EQ(floor.coarsen(again), 5u);
}

TEST(OutputCoarsening, DarkLeavesDifferByTheFloorNotByTheirOwnValue) {
    // Leaves at 0 and at a ten-thousandth of the others' H: below the floor (1% of the mean),
    // where differences count against the floor, not against their own H, so they merge; at a
    // tenth of the others' H they do not.
    SplitFloor floor;
    const std::vector<uint32_t> leaves = floor.leaves();
    for (uint32_t e : leaves) floor.solution->irradiance[e] = Vec3f(1.0f);
    const uint32_t dark_parent = floor.solution->elements.child(floor.root, 0);
    for (uint32_t k = 0; k < 4; ++k)
        floor.solution->irradiance[floor.solution->elements.child(dark_parent, k)] =
            Vec3f(k == 0 ? 0.0f : 1e-4f);
    ElementHierarchy output = floor.solution->elements;
    EXPECT_GE(floor.coarsen(output), 4u);
    EXPECT_TRUE(output.merged(dark_parent));
    floor.solution->irradiance[floor.solution->elements.child(dark_parent, 1)] = Vec3f(0.1f);
    ElementHierarchy again = floor.solution->elements;
    floor.coarsen(again);
    EXPECT_FALSE(again.merged(dark_parent));
}

TEST(ElementHierarchy, MergedElementsGetTheirOwnChildrenBack) {
    SplitFloor floor;
    floor.set_linear();
    const ElementHierarchy& solved = floor.solution->elements;
    ElementHierarchy output = solved;
    ASSERT_EQ(floor.coarsen(output), 5u);
    // subdivide gives back the same ids, one level (the children stay merged)...
    EXPECT_EQ(output.subdivide(floor.root), solved.child(floor.root, 0));
    EXPECT_FALSE(output.merged(floor.root));
    EXPECT_TRUE(output.merged(solved.child(floor.root, 2)));
    EXPECT_EQ(output.size(), solved.size());
    // ...restore every level below.
    EXPECT_EQ(output.restore(floor.root), 4u);
    for (uint32_t e = 0; e < solved.size(); ++e)
        EXPECT_EQ(output.child_count(e), solved.child_count(e)) << "element " << e;
}

}  // namespace
}  // namespace clusterbake
