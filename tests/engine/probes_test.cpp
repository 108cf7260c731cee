#include "clusterbake/probes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "clusterbake/cluster_build.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/scene_generators.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

std::string parse_error(std::string_view text) {
    Expected<std::vector<Probe>> probes = parse_probes(text, "probes.csv");
    EXPECT_FALSE(probes) << "parsed: " << text;
    EXPECT_EQ(probes.status().code(), StatusCode::kInvalidInput);
    return probes.status().message();
}

TEST(ProbesCsv, ParsesSkippingBlankAndCommentLines) {
    Expected<std::vector<Probe>> probes = parse_probes(
        "# x,y,z,nx,ny,nz\n\n1,2,3,0,0,2\r\n  # indented comment\n -0.5 , +1e-3,4, 3,4,0 \n",
        "probes.csv");
    ASSERT_TRUE(probes) << probes.status().to_string();
    ASSERT_EQ(probes->size(), 2u);
    const Probe& a = (*probes)[0];
    EXPECT_EQ(a.position, (Vec3d{1, 2, 3}));
    EXPECT_EQ(a.normal, (Vec3d{0, 0, 1}));  // normalized
    const Probe& b = (*probes)[1];
    EXPECT_EQ(b.position, (Vec3d{-0.5, 1e-3, 4}));
    EXPECT_DOUBLE_EQ(b.normal[0], 0.6);
    EXPECT_DOUBLE_EQ(b.normal[1], 0.8);
    EXPECT_EQ(b.normal[2], 0.0);
    // No trailing newline, empty file.
    EXPECT_EQ(parse_probes("0,0,0,1,0,0", "p")->size(), 1u);
    EXPECT_TRUE(parse_probes("", "p")->empty());
}

TEST(ProbesCsv, ErrorsNameTheLine) {
    EXPECT_EQ(parse_error("0,0,0,0,1,0\n# c\n\n\n\n\n1,2,3,4,5\n"),
              "probes.csv:7: expected 6 numbers, got 5");
    EXPECT_EQ(parse_error("1,2,3,4,5,6,7\n"), "probes.csv:1: expected 6 numbers, got 7");
    EXPECT_EQ(parse_error("\n1,2,x,0,1,0\n"), "probes.csv:2: field 3: expected a number, got 'x'");
    EXPECT_EQ(parse_error("1,2,,0,1,0\n"), "probes.csv:1: field 3: expected a number, got ''");
    EXPECT_EQ(parse_error("1,2,3 4,0,1,0\n"),
              "probes.csv:1: field 3: expected a number, got '3 4'");
    EXPECT_EQ(parse_error("0,0,0,0,1,0\n1,2,3,0,1,nan\n"),
              "probes.csv:2: field 6: not finite: 'nan'");
    EXPECT_EQ(parse_error("inf,2,3,0,1,0\n"), "probes.csv:1: field 1: not finite: 'inf'");
    EXPECT_EQ(parse_error("1,2,3,0,0,0\n"), "probes.csv:1: the normal (0, 0, 0) has no direction");
    EXPECT_EQ(parse_error("1,2,3,1e200,1e200,0\n"),
              "probes.csv:1: the normal (1e200, 1e200, 0) has no direction");
}

TEST(ProbesCsv, MissingFileIsAnIoError) {
    Expected<std::vector<Probe>> probes = read_probes_file("/nonexistent/probes.csv");
    ASSERT_FALSE(probes);
    EXPECT_EQ(probes.status().code(), StatusCode::kIoError);
    EXPECT_NE(probes.status().message().find("/nonexistent/probes.csv"), std::string::npos);
}

TEST(ProbesClosestPoint, EveryVoronoiRegion) {
    const Vec3d a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
    auto expect = [&](Vec3d p, Vec3d want) {
        const Vec3d q = closest_point_on_triangle(p, a, b, c);
        for (int k = 0; k < 3; ++k)
            EXPECT_NEAR(q[k], want[k], 1e-12) << "p " << p[0] << "," << p[1] << "," << p[2];
    };
    expect({0.2, 0.3, 5}, {0.2, 0.3, 0});   // face
    expect({-1, -1, 1}, {0, 0, 0});         // vertex a
    expect({3, -1, 0}, {1, 0, 0});          // vertex b
    expect({-0.5, 4, 0}, {0, 1, 0});        // vertex c
    expect({0.5, -2, 1}, {0.5, 0, 0});      // edge ab
    expect({-2, 0.5, -1}, {0, 0.5, 0});     // edge ac
    expect({1, 1, 0}, {0.5, 0.5, 0});       // edge bc
}

using testing::add_grid;

// The unit cube seen from inside: every face's front faces into it. The floor (y = 0, normal
// +y) emits, so that a solve has light to spread.
Scene closed_box(int cells) {
    Scene scene;
    Material m;
    m.name = "wall";
    m.reflectance = Vec3f(0.5f);
    scene.materials.push_back(m);
    scene.objects.push_back({});
    const Vec3f o{0, 0, 0}, x{1, 0, 0}, y{0, 1, 0}, z{0, 0, 1};
    add_grid(scene, o, z, x, cells);      // y = 0, normal +y (floor)
    add_grid(scene, o + y, x, z, cells);  // y = 1, normal -y (ceiling)
    add_grid(scene, o, y, z, cells);      // x = 0, normal +x
    add_grid(scene, o + x, z, y, cells);  // x = 1, normal -x
    add_grid(scene, o, x, y, cells);      // z = 0, normal +z
    add_grid(scene, o + z, y, x, cells);  // z = 1, normal -z
    scene.objects[0].triangle_count = uint32_t(scene.triangle_count());
    return scene;
}

ClusterTree build(const Scene& scene) {
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    EXPECT_TRUE(tree) << tree.status().to_string();
    return tree ? std::move(*tree) : ClusterTree{};
}

void expect_point(const std::optional<FacingPoint>& hit, const Scene& scene, Vec3d want,
                  Vec3f want_normal) {
    ASSERT_TRUE(hit.has_value());
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(hit->point[k], want[k], 1e-6) << "axis " << k;
    EXPECT_EQ(scene.normal[hit->triangle], want_normal);
}

TEST(ProbesNearest, ClosedBoxPicksTheFacingSurface) {
    const Scene scene = closed_box(3);
    const ClusterTree tree = build(scene);
    ASSERT_FALSE(tree.empty());

    // Just above the floor, normal up: the floor below, not the nearby walls.
    Probe p{{0.3, 0.01, 0.4}, {0, 1, 0}};
    expect_point(nearest_facing_point(scene, tree, p), scene, {0.3, 0.0, 0.4}, {0, 1, 0});
    EXPECT_NEAR(nearest_facing_point(scene, tree, p)->distance, 0.01, 1e-9);

    // Same place, normal along +x: the floor is perpendicular (dot 0) and does not count; the
    // wall at x = 0, whose normal is +x, does, though the floor is 20 times closer.
    p.normal = {1, 0, 0};
    expect_point(nearest_facing_point(scene, tree, p), scene, {0.0, 0.01, 0.4}, {1, 0, 0});

    // Normal -z, near the z = 1 wall (normal -z): that wall, not the z = 0 wall behind it.
    p = {{0.7, 0.5, 0.9}, {0, 0, -1}};
    expect_point(nearest_facing_point(scene, tree, p), scene, {0.7, 0.5, 1.0}, {0, 0, -1});

    // An oblique normal still counts every face in its hemisphere: the closest of +y and +x is
    // the floor here.
    p = {{0.5, 0.05, 0.5}, {std::sqrt(0.5), std::sqrt(0.5), 0}};
    expect_point(nearest_facing_point(scene, tree, p), scene, {0.5, 0.0, 0.5}, {0, 1, 0});

    // Outside the box, the closest facing point is still found (on the box's far side).
    p = {{0.5, -2.0, 0.5}, {0, -1, 0}};
    expect_point(nearest_facing_point(scene, tree, p), scene, {0.5, 1.0, 0.5}, {0, -1, 0});
}

TEST(ProbesNearest, NoFacingSurface) {
    Scene scene;
    scene.materials.push_back({});
    scene.objects.push_back({});
    add_grid(scene, {0, 0, 0}, {0, 0, 1}, {1, 0, 0}, 2);  // normal +y only
    const ClusterTree tree = build(scene);
    EXPECT_FALSE(nearest_facing_point(scene, tree, {{0, 1, 0}, {0, -1, 0}}).has_value());
    EXPECT_FALSE(nearest_facing_point(scene, tree, {{0, 1, 0}, {1, 0, 0}}).has_value());
    EXPECT_TRUE(nearest_facing_point(scene, tree, {{0, 1, 0}, {0, 1e-3, 1}}).has_value());
    EXPECT_FALSE(nearest_facing_point(scene, ClusterTree{}, {{0, 1, 0}, {0, 1, 0}}).has_value());
}

// splitmix64, so that the probes are the same on every platform.
uint64_t mix(uint64_t x) {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}
double unit(uint64_t key) { return double(mix(key) >> 11) * 0x1.0p-53; }

TEST(ProbesNearest, TreeWalkMatchesBruteForceOnArchitecturalScene) {
    const Scene scene = make_architectural_scene(20'000, 3);
    const ClusterTree tree = build(scene);
    ASSERT_FALSE(tree.empty());
    const Bounds3f box = scene.bounds();
    size_t matched = 0;
    for (uint64_t i = 0; i < 1000; ++i) {
        Probe p;
        for (int k = 0; k < 3; ++k)
            p.position[k] = box.lower[k] + (box.upper[k] - box.lower[k]) * unit(i * 8 + k);
        // A uniform direction: z uniform in [-1, 1], azimuth uniform.
        const double z = 2.0 * unit(i * 8 + 3) - 1.0, phi = 6.283185307179586 * unit(i * 8 + 4);
        const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
        p.normal = {r * std::cos(phi), r * std::sin(phi), z};

        double best = std::numeric_limits<double>::infinity();
        for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
            if (!faces_probe(scene, t, p)) continue;
            const Vec3d q = closest_point_on_triangle(
                p.position, {scene.p0[t].x, scene.p0[t].y, scene.p0[t].z},
                {scene.p1[t].x, scene.p1[t].y, scene.p1[t].z},
                {scene.p2[t].x, scene.p2[t].y, scene.p2[t].z});
            double d2 = 0.0;
            for (int k = 0; k < 3; ++k) d2 += (q[k] - p.position[k]) * (q[k] - p.position[k]);
            best = std::min(best, d2);
        }
        const std::optional<FacingPoint> hit = nearest_facing_point(scene, tree, p);
        ASSERT_EQ(hit.has_value(), std::isfinite(best)) << "probe " << i;
        if (!hit) continue;
        ++matched;
        // Both evaluate the same double expression: on the same triangle, or on another one at
        // the same distance (a shared edge), so only the square root's rounding differs.
        ASSERT_NEAR(hit->distance, std::sqrt(best), 1e-12) << "probe " << i;
        EXPECT_TRUE(faces_probe(scene, hit->triangle, p));
    }
    EXPECT_GT(matched, 990u);
}

TEST(ProbesIrradiance, PicksTheLeafContainingThePoint) {
    // One emitting floor lighting a closed box: fine refinement near the floor's edges gives
    // elements several levels deep.
    Scene scene = closed_box(2);
    Material light = scene.materials[0];
    light.name = "light";
    light.emission = Vec3f(1.0f);
    scene.materials.push_back(light);
    for (uint32_t t = 0; t < 8; ++t) scene.material[t] = 1;  // the floor's 2 x 2 x 2 triangles
    const ClusterTree tree = build(scene);
    RadiositySettings settings;
    settings.eps = 0.01;
    Expected<RadiositySolution> solution = solve_radiosity(scene, tree, settings);
    ASSERT_TRUE(solution) << solution.status().to_string();
    const ElementHierarchy& elements = solution->elements;

    size_t leaves = 0, deep = 0;
    for (uint32_t e = 0; e < elements.size(); ++e) {
        if (!elements.is_surface(e) || elements.child_count(e) != 0) continue;
        ++leaves;
        if (elements.level(e) >= 2) ++deep;
        const uint32_t t = elements.triangle(e);
        const std::array<Vec3f, 3>& c = elements.corners(e);
        // The centroid and points near each corner of the leaf (inside it, so unambiguous).
        const Vec3f centroid = (c[0] + c[1] + c[2]) * (1.0f / 3.0f);
        for (int k = -1; k < 3; ++k) {
            const Vec3f q = k < 0 ? centroid : c[k] * 0.9f + centroid * 0.1f;
            const Vec3d point{q.x, q.y, q.z};
            ASSERT_EQ(leaf_element_at(elements, t, point), e) << "element " << e << " corner " << k;
            const Vec3f h = probe_irradiance(*solution, t, point);
            EXPECT_EQ(h, solution->irradiance[e]);
        }
    }
    EXPECT_GT(leaves, scene.triangle_count());
    EXPECT_GT(deep, 0u) << "no element 2 levels below its triangle; the test needs refinement";

    // Through the public path: a probe near the floor with a downward normal reads the ceiling
    // (the only surface facing -y) above it.
    const Probe p{{0.05, 0.2, 0.05}, {0, -1, 0}};
    const std::optional<FacingPoint> hit = nearest_facing_point(scene, tree, p);
    ASSERT_TRUE(hit.has_value());
    EXPECT_NEAR(hit->point[1], 1.0, 1e-9);
    const ProbeResults results = evaluate_probes(scene, tree, *solution, {p});
    ASSERT_EQ(results.irradiance.size(), 1u);
    EXPECT_EQ(results.irradiance[0],
              solution->irradiance[leaf_element_at(elements, hit->triangle, hit->point)]);
    EXPECT_GT(results.irradiance[0].x, 0.0f);
}

TEST(ProbesIrradiance, BakedValuesInterpolateTheRefinedMesh) {
    // The closed box lit by its floor, solved finely enough to be refined and balanced. A probe
    // inside a refined triangle, at barycentric (0.2, 0.3, 0.5), reads that mix of its three
    // vertex values: the lookup through the leaf found the right triangle of the mesh.
    Scene scene = closed_box(2);
    Material light = scene.materials[0];
    light.emission = Vec3f(1.0f);
    scene.materials.push_back(light);
    for (uint32_t t = 0; t < 8; ++t) scene.material[t] = 1;
    const ClusterTree tree = build(scene);
    RadiositySettings settings;
    settings.eps = 0.01;
    Expected<RadiositySolution> solution = solve_radiosity(scene, tree, settings);
    ASSERT_TRUE(solution) << solution.status().to_string();
    std::vector<uint32_t> sides(scene.triangle_count());  // one-sided: each its own side
    for (uint32_t t = 0; t < sides.size(); ++t) sides[t] = t;
    Expected<RefinedMesh> refined =
        build_refined_mesh(scene, *solution, root_elements(solution->elements, sides));
    ASSERT_TRUE(refined) << refined.status().to_string();
    ASSERT_EQ(refined->objects.size(), 1u);
    const RefinedObject& object = refined->objects[0];
    ASSERT_TRUE(object.subdivided);

    std::vector<Probe> probes;
    std::vector<Vec3f> expected;
    for (size_t t = 0; t < object.triangles.size(); t += 7) {
        const std::array<uint32_t, 3>& v = object.triangles[t];
        const Vec3f a = object.vertices[v[0]].position, b = object.vertices[v[1]].position,
                    c = object.vertices[v[2]].position;
        const Vec3f x = a * 0.2f + b * 0.3f + c * 0.5f;
        probes.push_back({{x.x, x.y, x.z}, to_double(scene.normal[object.source_triangle[t]])});
        expected.push_back(max(object.irradiance[v[0]], Vec3f{}) * 0.2f +
                           max(object.irradiance[v[1]], Vec3f{}) * 0.3f +
                           max(object.irradiance[v[2]], Vec3f{}) * 0.5f);
    }
    ASSERT_GT(probes.size(), 20u);
    const ProbeResults baked =
        evaluate_probes_on_refined_mesh(scene, tree, *solution, *refined, probes);
    EXPECT_EQ(baked.unmatched, 0u);
    size_t differs_from_leaf = 0;
    const ProbeResults leaf = evaluate_probes(scene, tree, *solution, probes);
    for (size_t i = 0; i < probes.size(); ++i) {
        for (int k = 0; k < 3; ++k)
            EXPECT_NEAR(baked.irradiance[i][k], expected[i][k], 1e-5f * (1.0f + expected[i][k]))
                << "probe " << i;
        differs_from_leaf += std::fabs(baked.irradiance[i].x - leaf.irradiance[i].x) >
                             1e-3f * leaf.irradiance[i].x;
    }
    // The fit is not the leaf constant (which is what the lookup would return if it fell back).
    EXPECT_GT(differs_from_leaf, probes.size() / 2);
}

TEST(ProbesOutput, NineSignificantDigitsAndNan) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    EXPECT_EQ(format_probe_values({Vec3f(1.0f, 0.1f, 123456.789f), Vec3f(nan, 1, 2), Vec3f(-nan)}),
              "1,0.100000001,123456.789\nnan,nan,nan\nnan,nan,nan\n");
    EXPECT_EQ(format_probe_values({}), "");
}

}  // namespace
}  // namespace clusterbake
