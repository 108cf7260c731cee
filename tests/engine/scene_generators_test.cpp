#include "clusterbake/scene_generators.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <set>
#include <string>

namespace clusterbake {
namespace {

// Structural invariants every generated scene must hold.
void expect_well_formed(const Scene& scene) {
    const size_t n = scene.triangle_count();
    ASSERT_GT(n, 0u);
    ASSERT_EQ(scene.p1.size(), n);
    ASSERT_EQ(scene.p2.size(), n);
    ASSERT_EQ(scene.normal.size(), n);
    ASSERT_EQ(scene.area.size(), n);
    ASSERT_EQ(scene.material.size(), n);
    ASSERT_EQ(scene.object.size(), n);
    ASSERT_EQ(scene.source_vertices.size(), n);
    // Objects tile the triangle range contiguously, in order, and each triangle names its object.
    uint32_t next = 0;
    for (size_t o = 0; o < scene.objects.size(); ++o) {
        const SceneObject& object = scene.objects[o];
        ASSERT_EQ(object.first_triangle, next) << object.name;
        ASSERT_GT(object.triangle_count, 0u) << object.name;
        EXPECT_FALSE(object.name.empty()) << "object " << o;
        EXPECT_EQ(object.node, int(o));
        for (uint32_t t = object.first_triangle; t < object.first_triangle + object.triangle_count;
             ++t)
            ASSERT_EQ(scene.object[t], o) << "triangle " << t;
        next += object.triangle_count;
    }
    EXPECT_EQ(next, n);
    for (size_t t = 0; t < n; ++t) {
        ASSERT_LT(scene.material[t], scene.materials.size());
        ASSERT_TRUE(is_finite(scene.p0[t]) && is_finite(scene.p1[t]) && is_finite(scene.p2[t]));
        ASSERT_GT(scene.area[t], 0.0f);
    }
    for (const Material& m : scene.materials) EXPECT_FALSE(m.double_sided) << m.name;
    EXPECT_TRUE(scene.has_emission());
}

Vec3f centroid(const Scene& s, size_t t) { return (s.p0[t] + s.p1[t] + s.p2[t]) / 3.0f; }

const SceneObject* find_object(const Scene& scene, const std::string& name) {
    for (const SceneObject& o : scene.objects)
        if (o.name == name) return &o;
    return nullptr;
}

// Bit-for-bit equality of the geometry, so determinism claims are tested exactly.
bool same_geometry(const Scene& a, const Scene& b) {
    if (a.triangle_count() != b.triangle_count()) return false;
    const size_t bytes = a.triangle_count() * sizeof(Vec3f);
    return std::memcmp(a.p0.data(), b.p0.data(), bytes) == 0 &&
           std::memcmp(a.p1.data(), b.p1.data(), bytes) == 0 &&
           std::memcmp(a.p2.data(), b.p2.data(), bytes) == 0 && a.material == b.material &&
           a.object == b.object;
}

TEST(CornellBox, MatchesThePublishedMeasurements) {
    const Scene scene = make_cornell_box();
    expect_well_formed(scene);
    EXPECT_EQ(scene.triangle_count(), 38u);
    EXPECT_EQ(scene.objects.size(), 8u);
    // Published extents in mm -> m; tolerance: float rounding of the mm * 0.001 conversion.
    const Bounds3f b = scene.bounds();
    EXPECT_NEAR(b.lower.x, 0.0f, 1e-6f);
    EXPECT_NEAR(b.upper.x, 0.556f, 1e-6f);
    EXPECT_NEAR(b.upper.y, 0.5488f, 1e-6f);
    EXPECT_NEAR(b.upper.z, 0.5592f, 1e-6f);

    const SceneObject* light = find_object(scene, "light");
    ASSERT_NE(light, nullptr);
    double light_area = 0;
    for (uint32_t t = light->first_triangle; t < light->first_triangle + light->triangle_count;
         ++t) {
        light_area += scene.area[t];
        EXPECT_NEAR(scene.normal[t].y, -1.0f, 1e-6f);  // emits downwards into the box
        const Material& m = scene.materials[scene.material[t]];
        EXPECT_EQ(m.name, "Light");
        EXPECT_EQ(m.emission, Vec3f(17, 12, 4));
    }
    EXPECT_NEAR(light_area, 0.130 * 0.105, 1e-6);  // 130 x 105 mm
    // The ceiling has the light's hole: ceiling + light = the full ceiling quad.
    const SceneObject* ceiling = find_object(scene, "ceiling");
    ASSERT_NE(ceiling, nullptr);
    double ceiling_area = 0;
    for (uint32_t t = ceiling->first_triangle;
         t < ceiling->first_triangle + ceiling->triangle_count; ++t)
        ceiling_area += scene.area[t];
    EXPECT_NEAR(ceiling_area + light_area, 0.556 * 0.5592, 1e-5);

    // Room surfaces face into the box, block surfaces face out of their block.
    const Vec3f room_centre(0.278f, 0.2744f, 0.2796f);
    for (const char* name : {"floor", "ceiling", "back_wall", "left_wall", "right_wall"}) {
        const SceneObject* o = find_object(scene, name);
        ASSERT_NE(o, nullptr) << name;
        for (uint32_t t = o->first_triangle; t < o->first_triangle + o->triangle_count; ++t)
            EXPECT_GT(dot(scene.normal[t], room_centre - centroid(scene, t)), 0) << name;
    }
    for (const char* name : {"short_block", "tall_block"}) {
        const SceneObject* o = find_object(scene, name);
        ASSERT_NE(o, nullptr) << name;
        Vec3f centre{};
        for (uint32_t t = o->first_triangle; t < o->first_triangle + o->triangle_count; ++t)
            centre += centroid(scene, t) / float(o->triangle_count);
        for (uint32_t t = o->first_triangle; t < o->first_triangle + o->triangle_count; ++t)
            EXPECT_GT(dot(scene.normal[t], centroid(scene, t) - centre), 0) << name;
    }
    // The tall block is 330 mm, the short one 165 mm.
    EXPECT_NEAR(scene.triangle_bounds(find_object(scene, "tall_block")->first_triangle).upper.y,
                0.330f, 1e-6f);

    // Red at +x (the published "left" wall), green at x = 0.
    const SceneObject* left = find_object(scene, "left_wall");
    const Material& red = scene.materials[scene.material[left->first_triangle]];
    EXPECT_GT(red.reflectance.x, 3 * red.reflectance.y);
    EXPECT_GT(centroid(scene, left->first_triangle).x, 0.5f);

    ASSERT_TRUE(scene.camera.has_value());
    EXPECT_NEAR(scene.camera->eye.z, -0.8f, 1e-6f);
    EXPECT_EQ(scene.camera->forward, Vec3f(0, 0, 1));
    EXPECT_NEAR(scene.camera->yfov, 0.6860f, 1e-3f);  // 2 atan(12.5 / 35)
}

TEST(FurnishedRoom, HasNamedFurnitureInsideTheRoom) {
    const Scene scene = make_furnished_room();
    expect_well_formed(scene);
    EXPECT_GT(scene.triangle_count(), 2000u);
    EXPECT_LT(scene.triangle_count(), 10000u);
    const Bounds3f room({0, 0, 0}, {6, 3, 5});
    EXPECT_TRUE(room.contains(scene.bounds()));
    for (const char* name : {"table_0", "table_1", "chair_0", "chair_1", "chair_2", "chair_3",
                             "chair_4", "chair_5", "shelf_0", "books_0", "lamp_0", "floor",
                             "ceiling", "ceiling_light"}) {
        const SceneObject* o = find_object(scene, name);
        ASSERT_NE(o, nullptr) << name;
    }
    // Each chair is a compact object about 0.45 m wide and 0.93 m tall.
    const SceneObject* chair = find_object(scene, "chair_2");
    Bounds3f cb;
    for (uint32_t t = chair->first_triangle; t < chair->first_triangle + chair->triangle_count; ++t)
        cb.grow(scene.triangle_bounds(t));
    EXPECT_NEAR(cb.extent().y, 0.93f, 1e-3f);
    EXPECT_LT(std::max(cb.extent().x, cb.extent().z), 0.65f);
    // Walls face inwards.
    const Vec3f centre(3, 1.5f, 2.5f);
    for (const char* name : {"floor", "ceiling", "wall_front", "wall_back", "wall_left",
                             "wall_right"}) {
        const SceneObject* o = find_object(scene, name);
        ASSERT_NE(o, nullptr) << name;
        for (uint32_t t = o->first_triangle; t < o->first_triangle + o->triangle_count; ++t)
            ASSERT_GT(dot(scene.normal[t], centre - centroid(scene, t)), 0) << name;
    }
    ASSERT_TRUE(scene.camera.has_value());
    EXPECT_TRUE(room.contains(Bounds3f(scene.camera->eye, scene.camera->eye)));
}

TEST(FurnishedRoom, TessellationControlsDensityAndIsDeterministic) {
    const Scene coarse = make_furnished_room(1), fine = make_furnished_room(8);
    EXPECT_LT(coarse.triangle_count() * 4, fine.triangle_count());
    EXPECT_TRUE(same_geometry(make_furnished_room(), make_furnished_room()));
    expect_well_formed(make_furnished_room(0));  // clamped to 1, still valid
}

class ArchitecturalScene : public ::testing::TestWithParam<size_t> {};

TEST_P(ArchitecturalScene, HitsTheTriangleTargetWithinTenPercent) {
    const size_t target = GetParam();
    const Scene scene = make_architectural_scene(target, 7);
    expect_well_formed(scene);
    const double ratio = double(scene.triangle_count()) / double(target);
    EXPECT_GT(ratio, 0.9) << scene.triangle_count();
    EXPECT_LT(ratio, 1.1) << scene.triangle_count();
    // Furniture and structure are separate objects, many of them.
    std::set<std::string> kinds;
    for (const SceneObject& o : scene.objects) kinds.insert(o.name.substr(0, o.name.find('_')));
    for (const char* kind : {"wall", "floor", "ceiling", "light", "chair", "table", "lamp"})
        EXPECT_TRUE(kinds.count(kind)) << kind;
    EXPECT_GT(scene.objects.size(), target / 200);
}

INSTANTIATE_TEST_SUITE_P(Targets, ArchitecturalScene,
                         ::testing::Values(size_t(5'000), size_t(10'000), size_t(37'000),
                                           size_t(100'000)));

TEST(ArchitecturalSceneSeeds, SameSeedSameSceneOtherSeedOtherScene) {
    const Scene a = make_architectural_scene(20'000, 1);
    EXPECT_TRUE(same_geometry(a, make_architectural_scene(20'000, 1)));
    EXPECT_FALSE(same_geometry(a, make_architectural_scene(20'000, 2)));
}

TEST(ArchitecturalSceneSeeds, FurnitureStandsOnTheFloorOfItsStorey) {
    const Scene scene = make_architectural_scene(60'000, 3);
    for (const SceneObject& o : scene.objects) {
        if (o.name.rfind("chair", 0) != 0 && o.name.rfind("table", 0) != 0) continue;
        Bounds3f b;
        for (uint32_t t = o.first_triangle; t < o.first_triangle + o.triangle_count; ++t)
            b.grow(scene.triangle_bounds(t));
        // Storeys are 3 m apart; furniture starts on a floor (tolerance: float rounding).
        const float storey_y = 3.0f * std::round(b.lower.y / 3.0f);
        EXPECT_NEAR(b.lower.y, storey_y, 1e-4f) << o.name;
        EXPECT_LT(b.upper.y, storey_y + 2.8f) << o.name;
    }
}

TEST(Furnaces, ClosedAndFacingIn) {
    // The box: 6 faces of cells^2 quads; the sphere: 8 * 4^levels facets with corners on the
    // unit sphere. Every front faces the centre (the box's (0.5, 0.5, 0.5), the sphere's
    // origin), and the areas sum to the closed surface's (the sphere's polyhedron a little
    // below 4 pi: 3% at 3 levels).
    const Scene box = make_furnace_box(3, 0.9f, Vec3f(1.0f));
    expect_well_formed(box);
    EXPECT_EQ(box.triangle_count(), 6u * 9u * 2u);
    double box_area = 0.0;
    for (uint32_t t = 0; t < box.triangle_count(); ++t) {
        const Vec3f c = (box.p0[t] + box.p1[t] + box.p2[t]) * (1.0f / 3.0f);
        EXPECT_LT(dot(box.normal[t], c - Vec3f(0.5f)), 0.0f) << t;
        box_area += box.area[t];
    }
    EXPECT_NEAR(box_area, 6.0, 1e-5);
    EXPECT_EQ(box.materials[0].reflectance.x, 0.9f);

    const Scene sphere = make_furnace_sphere(3, 0.5f, Vec3f(2.0f));
    expect_well_formed(sphere);
    EXPECT_EQ(sphere.triangle_count(), 8u * 64u);
    double sphere_area = 0.0;
    for (uint32_t t = 0; t < sphere.triangle_count(); ++t) {
        EXPECT_NEAR(length(sphere.p0[t]), 1.0f, 1e-6f);
        const Vec3f c = (sphere.p0[t] + sphere.p1[t] + sphere.p2[t]) * (1.0f / 3.0f);
        EXPECT_LT(dot(sphere.normal[t], c), 0.0f) << t;
        sphere_area += sphere.area[t];
    }
    EXPECT_LT(sphere_area, 4.0 * 3.14159265358979323846);
    EXPECT_GT(sphere_area, 0.95 * 4.0 * 3.14159265358979323846);
    EXPECT_EQ(sphere.materials[0].emission.x, 2.0f);
}

}  // namespace
}  // namespace clusterbake
