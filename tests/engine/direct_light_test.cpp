#include "clusterbake/direct_light.h"

#include <gtest/gtest.h>

#include <array>
#include <memory>

#include "clusterbake/embree_visibility.h"
#include "clusterbake/scene_generators.h"
#include "clusterbake/sky.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

constexpr int kDirections = 64;

std::array<Vec3f, 3> corners(const Scene& scene, uint32_t t) {
    return {scene.p0[t], scene.p1[t], scene.p2[t]};
}

std::unique_ptr<EmbreeVisibility> rays_of(const Scene& scene) {
    Expected<std::unique_ptr<EmbreeVisibility>> visibility = EmbreeVisibility::create(scene);
    EXPECT_TRUE(visibility) << visibility.status().to_string();
    return visibility ? std::move(*visibility) : nullptr;
}

TEST(DirectLightEscape, WithoutASkyAnOpenLeafStopsAtTheFirstGroupThatEscapes) {
    Scene scene;
    scene.materials.resize(1);
    scene.objects.resize(1);
    testing::add_grid(scene, {-1, 0, -1}, {0, 0, 2}, {2, 0, 0}, 1);  // alone, facing up
    const auto visibility = rays_of(scene);
    ASSERT_TRUE(visibility);
    const DirectLight light(scene, nullptr, visibility.get(), kDirections);
    const DirectLightSample s = light.evaluate(corners(scene, 0), scene.normal[0], 0, 7);
    EXPECT_EQ(s.rays, size_t(kDirections / 4));
    EXPECT_FLOAT_EQ(s.escaped, 1.0f);
}

TEST(DirectLightEscape, AnEnclosedLeafTracesEveryDirection) {
    const Scene scene = make_furnace_box(2, 0.5f, Vec3f(1.0f));
    const auto visibility = rays_of(scene);
    ASSERT_TRUE(visibility);
    const DirectLight light(scene, nullptr, visibility.get(), kDirections);
    const DirectLightSample s = light.evaluate(corners(scene, 0), scene.normal[0], 0, 7);
    EXPECT_EQ(s.rays, size_t(kDirections));
    EXPECT_EQ(s.escaped, 0.0f);
}

TEST(DirectLightEscape, EachGroupSpansTheHemisphere) {
    // A floor under a wide low roof: only directions within about 24 degrees of the horizon
    // escape, under the roof's edges. The first grid rows hold the directions nearest the
    // normal, so a group of consecutive directions would see none of them; every group does.
    Scene scene;
    scene.materials.resize(1);
    scene.objects.resize(2);
    testing::add_grid(scene, {-0.5f, 0, -0.5f}, {0, 0, 1}, {1, 0, 0}, 1, 0, 0);  // faces +y
    testing::add_grid(scene, {-5, 2, -5}, {10, 0, 0}, {0, 0, 10}, 1, 0, 1);       // faces -y
    const auto visibility = rays_of(scene);
    ASSERT_TRUE(visibility);
    const DirectLight light(scene, nullptr, visibility.get(), kDirections);
    const Sky sky = Sky::constant(Vec3f(1.0f));
    const DirectLight with_sky(scene, &sky, visibility.get(), kDirections);
    int open = 0;
    for (uint64_t seed = 0; seed < 16; ++seed) {
        const DirectLightSample s = light.evaluate(corners(scene, 0), scene.normal[0], 0, seed);
        const DirectLightSample all =
            with_sky.evaluate(corners(scene, 0), scene.normal[0], 0, seed);
        // The same directions with a sky, all traced: they agree on whether any escapes.
        EXPECT_EQ(all.rays, size_t(kDirections));
        EXPECT_EQ(s.escaped > 0.0f, all.escaped > 0.0f) << seed;
        open += s.escaped > 0.0f;
        // At most half the directions: the grazing ones are in every group.
        EXPECT_LE(s.rays, size_t(kDirections / 2)) << seed;
    }
    EXPECT_EQ(open, 16);
}

}  // namespace
}  // namespace clusterbake
