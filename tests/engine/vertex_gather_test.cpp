// The refined mesh's vertex values gathered at the vertices (vertex_gather.h) against closed
// forms, and what a vertex copy at a jump of light and the thread count do to them.
#include "clusterbake/vertex_gather.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include <tbb/task_arena.h>

#include "clusterbake/form_factor.h"
#include "clusterbake/refined_mesh.h"
#include "solved_scene.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::unique_ptr<testing::SolvedScene> solve(Scene scene, double eps) {
    RadiositySettings settings;
    settings.eps = eps;
    Expected<std::unique_ptr<testing::SolvedScene>> solved =
        testing::solve_with_visibility(std::move(scene), settings);
    EXPECT_TRUE(solved) << solved.status().to_string();
    return solved ? std::move(*solved) : nullptr;
}

std::vector<uint32_t> all_roots(const RadiositySolution& solution, size_t triangles) {
    std::vector<uint32_t> ids(triangles);
    for (uint32_t t = 0; t < triangles; ++t) ids[t] = t;
    return root_elements(solution.elements, ids);
}

RefinedMesh gathered_mesh(const testing::SolvedScene& s, const std::vector<uint32_t>& roots,
                          VertexGatherStats* stats = nullptr) {
    Expected<RefinedMesh> mesh = build_refined_mesh(s.scene, *s.solution, roots);
    EXPECT_TRUE(mesh) << mesh.status().to_string();
    const FinalGather gather(s.scene, *s.solution, s.visibility.get(), nullptr);
    EXPECT_EQ(gather_vertex_values(*s.solution, gather, *mesh, nullptr, stats),
              GatherEnd::kDone);
    return std::move(*mesh);
}

// H at a floor point under the unit-square emitter of floor_under_emitter: E F, E = pi Le.
double closed_form(Vec3f x) {
    const Vec3f square[4] = {{-0.5f, 1, -0.5f}, {0.5f, 1, -0.5f}, {0.5f, 1, 0.5f}, {-0.5f, 1, 0.5f}};
    return kPi * point_to_polygon_form_factor(x, {0, 1, 0}, square);
}

TEST(VertexGather, FloorVerticesMatchTheClosedFormWhereTheFitDoesNot) {
    // A coarse solve (eps 0.3): the leaves' averages are far from the point values, so the
    // fit's vertices are off by more than 5% somewhere; gathered, every floor vertex carries
    // E F(x) (nothing blocks, the form factors are exact) at a point 1% of the way into its
    // triangles (vertex_gather.h): within 0.5% of the value at the vertex itself.
    const std::unique_ptr<testing::SolvedScene> s = solve(testing::floor_under_emitter(8, false), 0.3);
    ASSERT_TRUE(s);
    const std::vector<uint32_t> roots = all_roots(*s->solution, s->scene.triangle_count());
    Expected<RefinedMesh> fitted = build_refined_mesh(s->scene, *s->solution, roots);
    ASSERT_TRUE(fitted);
    VertexGatherStats stats;
    const RefinedMesh gathered = gathered_mesh(*s, roots, &stats);
    const RefinedObject& floor = gathered.objects[0];
    ASSERT_EQ(floor.vertices.size(), fitted->objects[0].vertices.size());
    double worst_gather = 0.0, worst_fit = 0.0;
    for (size_t v = 0; v < floor.vertices.size(); ++v) {
        const double exact = closed_form(floor.vertices[v].position);
        worst_gather = std::max(worst_gather, std::fabs(floor.irradiance[v].x - exact) / exact);
        worst_fit = std::max(worst_fit,
                             std::fabs(fitted->objects[0].irradiance[v].x - exact) / exact);
    }
    std::printf("  %zu floor vertices, %zu gathers: worst relative error gathered %.2e, "
                "fitted %.3f\n", floor.vertices.size(), stats.gathers, worst_gather, worst_fit);
    EXPECT_LT(worst_gather, 5e-3);  // measured 4.5e-3; at the vertex itself it was 9.8e-5
    EXPECT_GT(worst_fit, 0.05);
    EXPECT_GE(stats.vertices, floor.vertices.size());
}

TEST(VertexGather, TheSameValuesOnAnyThreadCount) {
    const std::unique_ptr<testing::SolvedScene> s = solve(testing::floor_under_emitter(8, true), 0.1);
    ASSERT_TRUE(s);
    const std::vector<uint32_t> roots = all_roots(*s->solution, s->scene.triangle_count());
    RefinedMesh one, two;
    tbb::task_arena(1).execute([&] { one = gathered_mesh(*s, roots); });
    tbb::task_arena(2).execute([&] { two = gathered_mesh(*s, roots); });
    ASSERT_EQ(one.objects.size(), two.objects.size());
    for (size_t o = 0; o < one.objects.size(); ++o)
        for (size_t v = 0; v < one.objects[o].irradiance.size(); ++v)
            ASSERT_EQ(one.objects[o].irradiance[v], two.objects[o].irradiance[v])
                << "object " << o << " vertex " << v;
}

TEST(VertexGather, ACancelStopsIt) {
    const std::unique_ptr<testing::SolvedScene> s = solve(testing::floor_under_emitter(8, false), 0.3);
    ASSERT_TRUE(s);
    const std::vector<uint32_t> roots = all_roots(*s->solution, s->scene.triangle_count());
    Expected<RefinedMesh> mesh = build_refined_mesh(s->scene, *s->solution, roots);
    ASSERT_TRUE(mesh);
    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr);
    Progress progress;
    progress.cancel();
    EXPECT_EQ(gather_vertex_values(*s->solution, gather, *mesh, &progress),
              GatherEnd::kCancelled);
    EXPECT_EQ(gather.rays(), 0u);
}

}  // namespace
}  // namespace clusterbake
