// Back sides facing into closed solids (enclosed_sides.h), and the twins make_two_sided_scene
// then leaves out.
#include "clusterbake/enclosed_sides.h"

#include <gtest/gtest.h>

#include <numeric>

#include "clusterbake/two_sided.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

Scene with_double_sided_material() {
    Scene scene;
    Material m;
    m.double_sided = true;
    scene.materials.push_back(m);
    return scene;
}

size_t count(const std::vector<uint8_t>& flags) {
    return std::accumulate(flags.begin(), flags.end(), size_t(0));
}

std::vector<uint8_t> enclosed(const Scene& scene) {
    Expected<EmbreeDevice> device = EmbreeDevice::create();
    EXPECT_TRUE(device) << device.status().to_string();
    Expected<std::vector<uint8_t>> out = enclosed_back_sides(scene, *device);
    EXPECT_TRUE(out) << out.status().to_string();
    return out ? *out : std::vector<uint8_t>{};
}

TEST(EnclosedSides, EveryBackSideOfAClosedBoxIsEnclosed) {
    Scene scene = with_double_sided_material();
    testing::add_box(scene, {{0, 0, 0}, {1, 2, 3}}, 2, 0);
    const std::vector<uint8_t> flags = enclosed(scene);
    ASSERT_EQ(flags.size(), scene.triangle_count());
    EXPECT_EQ(count(flags), scene.triangle_count());

    const TwoSidedScene two_sided = make_two_sided_scene(scene, &flags);
    EXPECT_EQ(two_sided.twins(), 0u);
    EXPECT_EQ(two_sided.enclosed_left_out, scene.triangle_count());
    EXPECT_EQ(make_two_sided_scene(scene).twins(), scene.triangle_count());
}

TEST(EnclosedSides, AnOpenBoxAndAFloorLookOut) {
    // The box's top removed: every inside face sees the sky through it from its centroid; the
    // floor's back looks down into nothing.
    Scene scene = with_double_sided_material();
    testing::add_box(scene, {{0, 0, 0}, {1, 1, 1}}, 1, 0);
    Scene open = with_double_sided_material();
    open.objects.push_back({});
    for (uint32_t t = 0; t < scene.triangle_count(); ++t)
        if (scene.normal[t].y < 0.5f)  // not the +y face
            open.add_triangle(scene.p0[t], scene.p1[t], scene.p2[t], 0, 0);
    open.add_triangle({-5, -1, -5}, {-5, -1, 5}, {5, -1, 5}, 0, 0);
    EXPECT_EQ(count(enclosed(open)), 0u);
}

TEST(EnclosedSides, OneSidedTrianglesAreNeverMarked) {
    Scene scene;
    scene.materials.push_back(Material{});  // single-sided
    testing::add_box(scene, {{0, 0, 0}, {1, 1, 1}}, 1, 0);
    EXPECT_EQ(count(enclosed(scene)), 0u);
}

TEST(EnclosedSides, ABoxOnAFloorIsClosedThroughItsBottom) {
    // A closed box standing on a double-sided floor: every back side of the box is enclosed,
    // its bottom's too, although the rays that leave through the bottom meet the floor's top
    // there (coincident with the bottom, facing them). The floor's back faces down, open.
    Scene scene = with_double_sided_material();
    testing::add_box(scene, {{0, 0, 0}, {1, 1, 1}}, 1, 0);
    const size_t box = scene.triangle_count();
    scene.objects.push_back({});
    scene.add_triangle({-5, 0, -5}, {-5, 0, 5}, {5, 0, 5}, 0, 1);
    scene.add_triangle({-5, 0, -5}, {5, 0, 5}, {5, 0, -5}, 0, 1);
    const std::vector<uint8_t> flags = enclosed(scene);
    EXPECT_EQ(count(flags), box);
    for (size_t t = box; t < scene.triangle_count(); ++t) EXPECT_EQ(flags[t], 0) << t;
}

}  // namespace
}  // namespace clusterbake
