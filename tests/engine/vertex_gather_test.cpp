// The refined mesh's vertex values gathered at the vertices (vertex_gather.h) against closed
// forms, and what a vertex copy at a jump of light and the thread count do to them.
#include "clusterbake/vertex_gather.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <tuple>

#include <tbb/task_arena.h>

#include "clusterbake/form_factor.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/scene_generators.h"
#include "solved_scene.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::unique_ptr<testing::SolvedScene> solve(Scene scene, double eps) {
    RadiositySettings settings;
    settings.eps = eps;
    settings.keep_links = true;  // the vertex gathers walk from them, as the bake's do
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
    const FinalGather gather(s.scene, *s.solution, s.visibility.get(), nullptr,
                             vertex_gather_settings(4096, s.solution->links.get()));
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
    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr,
                             vertex_gather_settings(4096, s->solution->links.get()));
    Progress progress;
    progress.cancel();
    EXPECT_EQ(gather_vertex_values(*s->solution, gather, *mesh, &progress),
              GatherEnd::kCancelled);
    EXPECT_EQ(gather.rays(), 0u);
}

TEST(VertexGather, OnlyTheCopiesAtJumpsAreGatheredAgainFromACache) {
    // A vertex that shares its position with another of a different identity (the generated
    // Cornell box's faces meet at hard edges: each face has its own vertices) is a surface of
    // its own, not a copy made where the light jumps: a second gather of the same mesh takes it,
    // like every vertex but the copies, from the cache.
    const std::unique_ptr<testing::SolvedScene> s = solve(make_cornell_box(), 0.1);
    ASSERT_TRUE(s);
    const std::vector<uint32_t> roots = all_roots(*s->solution, s->scene.triangle_count());
    Expected<RefinedMesh> mesh = build_refined_mesh(s->scene, *s->solution, roots);
    ASSERT_TRUE(mesh) << mesh.status().to_string();
    size_t vertices = 0, copies = 0, hard_edge = 0;
    for (const RefinedObject& r : mesh->objects) {
        vertices += r.vertices.size();
        std::map<std::tuple<std::array<uint32_t, 3>, std::array<double, 3>, bool>, int> identities;
        std::map<std::tuple<float, float, float>, std::set<std::array<uint32_t, 3>>> at_position;
        for (const RefinedVertex& v : r.vertices) {
            ++identities[{v.source, v.weight, v.back}];
            at_position[{v.position.x, v.position.y, v.position.z}].insert(v.source);
        }
        for (const auto& [identity, count] : identities) copies += count > 1 ? count : 0;
        for (const auto& [position, sources] : at_position) hard_edge += sources.size() > 1;
    }
    ASSERT_GT(copies, 0u);     // the blocks' contact shadows
    ASSERT_GT(hard_edge, 0u);  // positions shared by vertices of different identities
    // Few rays: which vertices are cached does not depend on how well they are gathered.
    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr,
                             vertex_gather_settings(64, s->solution->links.get()));
    VertexValueCache cache;
    VertexGatherStats first, second;
    ASSERT_EQ(gather_vertex_values(*s->solution, gather, *mesh, nullptr, &first, std::nullopt,
                                   &cache),
              GatherEnd::kDone);
    EXPECT_EQ(first.cached, 0u);
    ASSERT_EQ(gather_vertex_values(*s->solution, gather, *mesh, nullptr, &second, std::nullopt,
                                   &cache),
              GatherEnd::kDone);
    std::printf("  %zu vertices, %zu copies at jumps, %zu positions shared across hard edges; "
                "%zu cached the second time\n",
                vertices, copies, hard_edge, second.cached);
    EXPECT_EQ(second.cached, vertices - copies);
}

}  // namespace
}  // namespace clusterbake
