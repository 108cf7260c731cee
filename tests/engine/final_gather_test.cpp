#include "clusterbake/final_gather.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include <tbb/task_arena.h>

#include "clusterbake/form_factor.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/probe_error.h"
#include "clusterbake/probes.h"
#include "clusterbake/sampling.h"
#include "clusterbake/scene_generators.h"
#include "clusterbake/two_sided.h"
#include "clusterbake/vertex_gather.h"
#include "solved_scene.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

constexpr double kPi = 3.14159265358979323846;


using testing::SolvedScene;

// `scene` solved at eps with Embree visibility; null (the failure recorded) if that fails.
std::unique_ptr<SolvedScene> solve(Scene scene, double eps) {
    RadiositySettings settings;
    settings.eps = eps;
    Expected<std::unique_ptr<SolvedScene>> solved =
        testing::solve_with_visibility(std::move(scene), settings);
    EXPECT_TRUE(solved) << solved.status().to_string();
    return solved ? std::move(*solved) : nullptr;
}

// A deliberately coarse solve (eps 0.3), so that leaf values are far from point values.
std::unique_ptr<SolvedScene> solve_coarse(bool blocker) {
    return solve(testing::floor_under_emitter(8, blocker), 0.3);  // see test_scenes.h
}

std::vector<Probe> floor_probes(double x_from, double x_to, double z, int count) {
    std::vector<Probe> probes;
    for (int i = 0; i < count; ++i) {
        const double x = x_from + (x_to - x_from) * (i + 0.5) / count;
        probes.push_back({{x, 0.001, z}, {0, 1, 0}});
    }
    return probes;
}

TEST(FinalGather, MatchesTheClosedFormAtPointsWhereLeafValuesDoNot) {
    // Unoccluded: H(x) = E * F(x -> square) exactly, E = pi Le. The gather's form factors are
    // exact and every shadow ray is visible, so it must match to 1e-4 (float rounding); the leaf
    // constants of the coarse solve are off by more than 5% somewhere, which is why probes are
    // gathered.
    const std::unique_ptr<SolvedScene> s = solve_coarse(false);
    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr);
    const std::vector<Probe> probes = floor_probes(-1.9, 1.9, 0.3, 40);
    const ProbeResults gathered = evaluate_probes(s->scene, s->tree, *s->solution, probes, &gather);
    const ProbeResults leaf = evaluate_probes(s->scene, s->tree, *s->solution, probes);
    const Vec3f square[4] = {{-0.5f, 1, -0.5f}, {0.5f, 1, -0.5f}, {0.5f, 1, 0.5f}, {-0.5f, 1, 0.5f}};
    double worst_gather = 0.0, worst_leaf = 0.0;
    for (size_t i = 0; i < probes.size(); ++i) {
        const Vec3f x{float(probes[i].position.x), 0.0f, float(probes[i].position.z)};
        const double exact = kPi * point_to_polygon_form_factor(x, {0, 1, 0}, square);
        worst_gather = std::max(worst_gather, std::fabs(gathered.irradiance[i].x - exact) / exact);
        worst_leaf = std::max(worst_leaf, std::fabs(leaf.irradiance[i].x - exact) / exact);
    }
    std::printf("  worst relative error: gathered %.2e, leaf constants %.3f; %zu rays\n",
                worst_gather, worst_leaf, gather.rays());
    EXPECT_LT(worst_gather, 1e-4);
    EXPECT_GT(worst_leaf, 0.05);
    EXPECT_GT(gather.rays(), 0u);
}

TEST(FinalGather, ShadowAndPenumbraMatchTheClosedForm) {
    // With the blocker, floor points with |x| <= 1.5 are fully hidden (H = 0 to 1e-6). In the
    // penumbra beyond, a point (x, 0, 0) sees exactly the strip of the emitter with
    // ex > 2 - x (the lines from it pass the blocker's edge x = 1 at height 0.5), so
    // H = E * F(x -> strip). Tolerance 3% + 2e-4 W/m^2 (under 1% of the unshadowed value): the
    // gather's visibility is a Monte Carlo estimate (1.8% the largest error measured).
    const std::unique_ptr<SolvedScene> s = solve_coarse(true);
    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr);
    const std::vector<Probe> hidden = floor_probes(-1.4, 1.4, 0.2, 15);
    const ProbeResults dark = evaluate_probes(s->scene, s->tree, *s->solution, hidden, &gather);
    for (size_t i = 0; i < hidden.size(); ++i) EXPECT_LT(dark.irradiance[i].x, 1e-6) << i;

    const std::vector<Probe> penumbra = floor_probes(1.52, 1.98, 0.0, 12);
    const ProbeResults ours = evaluate_probes(s->scene, s->tree, *s->solution, penumbra, &gather);
    for (size_t i = 0; i < penumbra.size(); ++i) {
        const float x = float(penumbra[i].position.x);
        const Vec3f strip[4] = {{2 - x, 1, -0.5f}, {0.5f, 1, -0.5f}, {0.5f, 1, 0.5f},
                                {2 - x, 1, 0.5f}};
        const double exact = kPi * point_to_polygon_form_factor({x, 0, 0}, {0, 1, 0}, strip);
        EXPECT_NEAR(ours.irradiance[i].x, exact, 0.03 * exact + 2e-4) << "x " << x;
    }
}

TEST(FinalGather, IsDeterministic) {
    // Seeded per probe: the same values, bit for bit, on a second run (evaluate_probes runs the
    // probes on TBB threads in whatever order).
    const std::unique_ptr<SolvedScene> s = solve_coarse(true);
    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr);
    const std::vector<Probe> probes = floor_probes(-1.9, 1.9, 0.7, 64);
    const ProbeResults a = evaluate_probes(s->scene, s->tree, *s->solution, probes, &gather);
    const ProbeResults b = evaluate_probes(s->scene, s->tree, *s->solution, probes, &gather);
    for (size_t i = 0; i < probes.size(); ++i) {
        EXPECT_EQ(a.irradiance[i].x, b.irradiance[i].x) << i;
        EXPECT_EQ(a.irradiance[i].z, b.irradiance[i].z) << i;
    }
}

TEST(FinalGather, SeesNothingOfItsSurfacesTwin) {
    // A double-sided sheet, tilted off the axes so that its points are not exact in float, with
    // a lamp on each side (Le = 1, black, facing the sheet). Its twin (two_sided.h) is lit from
    // below, but a point on the top sees only the top lamp: H = pi F(x -> lamp) exactly. The
    // point lies within a float rounding error of the twin's plane; before the coplanar
    // tolerance of form_factor.cpp about half of such points saw the twin's elements as a
    // surface at distance ~0 all around (F = 1) and gathered the underside's radiosity (on the
    // shared Cornell box: +8% to +25% on a block's faces).
    Scene input;
    input.objects.resize(1);
    Material sheet;
    sheet.reflectance = Vec3f(0.8f);
    sheet.double_sided = true;
    Material lamp;
    lamp.emission = Vec3f(1.0f);
    lamp.reflectance = Vec3f(0.0f);
    input.materials = {sheet, lamp};
    const Vec3f o{0.3137f, 0.7071f, 0.1234f};
    const Vec3f u = Vec3f{0.9511f, 0.3090f, 0.0f} * 1.3f;
    const Vec3f v = Vec3f{-0.1045f, 0.3216f, 0.9411f} * 1.1f;
    const Vec3f up = normalize(cross(v, u));
    testing::add_grid(input, o, v, u, 4, 0);  // front along `up`
    const Vec3f top = o + up * 0.8f + (u + v) * 0.3f, bottom = o - up * 0.8f + (u + v) * 0.3f;
    testing::add_grid(input, top, u * 0.4f, v * 0.4f, 1, 1);     // faces down, at the top side
    testing::add_grid(input, bottom, v * 0.4f, u * 0.4f, 1, 1);  // faces up, at the underside
    input.objects[0].triangle_count = uint32_t(input.triangle_count());
    ASSERT_GT(dot(input.normal[0], up), 0.99f);

    const std::unique_ptr<SolvedScene> s = solve(make_two_sided_scene(input).scene, 0.05);
    ASSERT_TRUE(s->solution.has_value());

    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr);
    const Vec3f lamp_corners[4] = {top, top + v * 0.4f, top + (u + v) * 0.4f, top + u * 0.4f};
    Pcg32 rng(7, 1);
    double worst = 0.0;
    for (int i = 0; i < 64; ++i) {
        // Float points on the sheet's top triangles (the input's first 32).
        const uint32_t t = uint32_t(i % 32);
        const Triangle tri{s->scene.p0[t], s->scene.p1[t], s->scene.p2[t]};
        const TriangleSample w = uniform_triangle_sample(rng.next_double(), rng.next_double());
        const Vec3f x = tri.point(w.w0, w.w1, w.w2);
        const double exact =
            kPi * point_to_polygon_form_factor(x, s->scene.normal[t], lamp_corners);
        const double h = gather.irradiance(x, t, uint64_t(i)).x;
        worst = std::max(worst, std::fabs(h - exact) / exact);
    }
    std::printf("  worst relative error on the top: %.2e\n", worst);
    EXPECT_LT(worst, 1e-3);
}

TEST(FinalGather, RegatheringNearSendersMendsTheRoomsEdges) {
    // Points 1 cm from two walls of the Cornell box (scene_generators.h, 0.55 m) take most of
    // their light from the leaves on both sides of the edge, and those are solved too bright:
    // their inherited links carry what their larger ancestors see of the room. Gathering those
    // leaves' B again at their centroids (FinalGatherSettings::near_radii) must bring the edge
    // points closer to the path tracer: measured 0.0183 -> 0.0146 at eps 0.03 (reference noise
    // 0.0046), bound 10% lower. (On the Cornell box of ../shared, with its lamp's 1 cm gap, the
    // gain is larger: CornellReference.RegatheringNearSendersMendsTheRoomsEdges.)
    Scene scene = make_cornell_box();
    const Bounds3f box = scene.bounds();
    const std::unique_ptr<SolvedScene> s = solve(scene, 0.03);
    const Vec3f lo = box.lower, hi = box.upper;
    constexpr float kIn = 0.01f;  // m from each of the two walls
    std::vector<Probe> probes;
    for (int i = 0; i < 8; ++i) {
        const float t = (i + 0.5f) / 8.0f;
        const float x = lo.x + (hi.x - lo.x) * (0.1f + 0.8f * t);
        const float y = lo.y + (hi.y - lo.y) * (0.1f + 0.8f * t);
        // Ceiling and floor along the back wall, back wall along the side walls.
        probes.push_back({{x, hi.y - 1e-4, hi.z - kIn}, {0, -1, 0}});
        probes.push_back({{x, lo.y + 1e-4, hi.z - kIn}, {0, 1, 0}});
        probes.push_back({{lo.x + kIn, y, hi.z - 1e-4}, {0, 0, -1}});
        probes.push_back({{hi.x - kIn, y, hi.z - 1e-4}, {0, 0, -1}});
    }
    ReferenceSettings reference_settings;
    reference_settings.samples_per_probe = 16384;
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(scene, Sky{}, probes, reference_settings);
    ASSERT_TRUE(reference) << reference.status().to_string();

    FinalGatherSettings plain;
    plain.near_radii = 0.0;
    const FinalGather once(s->scene, *s->solution, s->visibility.get(), nullptr, plain);
    const FinalGather twice(s->scene, *s->solution, s->visibility.get(), nullptr);
    const ProbeErrorStats a = probe_errors(
        evaluate_probes(s->scene, s->tree, *s->solution, probes, &once).irradiance, *reference);
    const ProbeErrorStats b = probe_errors(
        evaluate_probes(s->scene, s->tree, *s->solution, probes, &twice).irradiance, *reference);
    std::printf("  %zu edge probes: relative RMS %.4f gathered once, %.4f with near senders "
                "re-gathered (reference noise %.4f)\n", b.scored, a.net_rms, b.net_rms, b.noise);
    EXPECT_EQ(a.scored, probes.size());
    EXPECT_LT(b.net_rms, 0.9 * a.net_rms);
}

TEST(FinalGather, ReGathersEachNearSenderOnce) {
    // Points along the Cornell box's back edges share their near senders. Each sender's second
    // gather is computed once and kept: the same points again trace only their own rays, and a
    // gather on one thread gives the same values and rays as one on all of them.
    Scene scene = make_cornell_box();
    const Bounds3f box = scene.bounds();
    const std::unique_ptr<SolvedScene> s = solve(scene, 0.1);
    std::vector<Probe> probes;
    for (int i = 0; i < 24; ++i) {
        const float x = box.lower.x + (box.upper.x - box.lower.x) * (0.2f + 0.6f * i / 23.0f);
        probes.push_back({{x, box.lower.y + 1e-4f, box.upper.z - 0.01f}, {0, 1, 0}});
    }
    const FinalGather gather(s->scene, *s->solution, s->visibility.get(), nullptr);
    const ProbeResults first = evaluate_probes(s->scene, s->tree, *s->solution, probes, &gather);
    const size_t first_rays = gather.rays(), first_regathers = gather.regathers();
    const ProbeResults again = evaluate_probes(s->scene, s->tree, *s->solution, probes, &gather);
    const size_t again_rays = gather.rays() - first_rays;
    const FinalGather alone(s->scene, *s->solution, s->visibility.get(), nullptr);
    ProbeResults serial;
    tbb::task_arena(1).execute(
        [&] { serial = evaluate_probes(s->scene, s->tree, *s->solution, probes, &alone); });
    std::printf("  %zu points: %zu rays, %zu the second time\n", probes.size(), first_rays,
                again_rays);
    EXPECT_LT(double(again_rays), 0.8 * double(first_rays));
    EXPECT_EQ(alone.rays(), first_rays);
    // The count of second gathers, which the bake's gather stage reports, counts each once.
    EXPECT_GT(first_regathers, 0u);
    EXPECT_EQ(gather.regathers(), first_regathers);
    EXPECT_EQ(alone.regathers(), first_regathers);
    for (size_t i = 0; i < probes.size(); ++i) {
        EXPECT_EQ(first.irradiance[i].x, again.irradiance[i].x) << i;
        EXPECT_EQ(first.irradiance[i].y, serial.irradiance[i].y) << i;
    }
}

TEST(FinalGather, FarEvenlyLitSurfacesGatheredAsOneChangeLittle) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "an accuracy comparison (12 s under the sanitizers); the other gathers run here";
#endif
    // FinalGatherSettings::far_radii: a far split surface whose leaves' B agree within 10% is
    // one sender. On the generated Cornell box, at points spread over its floor, back wall and
    // ceiling, the values must stay within 0.2% of the leaf-by-leaf gather (measured 4.8e-4),
    // and differ somewhere (the lumping is used). Without shadow rays (visibility null), so that
    // the gathers differ by the lumping alone, not by where their rays went.
    Scene scene = make_cornell_box();
    const Bounds3f box = scene.bounds();
    const std::unique_ptr<SolvedScene> s = solve(scene, 0.03);
    const Vec3f lo = box.lower, hi = box.upper, size = hi - lo;
    std::vector<Probe> probes;
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
            const float u = (i + 0.5f) / 6.0f, v = (j + 0.5f) / 6.0f;
            probes.push_back({{lo.x + size.x * u, lo.y + 1e-4, lo.z + size.z * v}, {0, 1, 0}});
            probes.push_back({{lo.x + size.x * u, lo.y + size.y * v, hi.z - 1e-4}, {0, 0, -1}});
            probes.push_back({{lo.x + size.x * u, hi.y - 1e-4, lo.z + size.z * v}, {0, -1, 0}});
        }
    FinalGatherSettings leaf_by_leaf;
    leaf_by_leaf.far_radii = 0.0;
    const FinalGather exact(s->scene, *s->solution, nullptr, nullptr, leaf_by_leaf);
    const FinalGather lumped(s->scene, *s->solution, nullptr, nullptr);
    const ProbeResults a = evaluate_probes(s->scene, s->tree, *s->solution, probes, &exact);
    const ProbeResults b = evaluate_probes(s->scene, s->tree, *s->solution, probes, &lumped);
    double worst = 0.0;
    size_t differ = 0, lit = 0;
    for (size_t i = 0; i < probes.size(); ++i) {
        const double x = a.irradiance[i].x, y = b.irradiance[i].x;
        if (!(x > 0.0)) continue;
        ++lit;
        worst = std::max(worst, std::fabs(y - x) / x);
        differ += y != x;
    }
    std::printf("  %zu lit points: %zu differ, by at most %.2e relative\n", lit, differ, worst);
    EXPECT_GT(lit, probes.size() / 2);
    EXPECT_GT(differ, 0u);
    EXPECT_LT(worst, 2e-3);
}

TEST(FinalGather, WalkingFromTheLinksChangesLittleAndVisitsFewSenders) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "an accuracy comparison of 600 gathers; the sanitizers check the same code in VertexGather";
#endif
    // FinalGatherSettings::links, as the bake's vertex gathers use them, on the generated
    // furnished room: at the centroids of 300 of its triangles, each given the leaf that holds
    // it, the values must stay within 1% RMS (3% at worst) of the whole tree's leaf-by-leaf
    // gather, from under half of its senders. Without shadow rays, so that the gathers differ by
    // the senders alone.
    RadiositySettings settings;
    settings.eps = 0.3;
    settings.keep_links = true;
    Expected<std::unique_ptr<SolvedScene>> solved =
        testing::solve_with_visibility(make_furnished_room(1), settings);
    ASSERT_TRUE(solved) << solved.status().to_string();
    const SolvedScene& s = **solved;
    ASSERT_TRUE(s.solution->links);
    const FinalGatherSettings from_links = vertex_gather_settings(4096, s.solution->links.get());
    const FinalGather whole(s.scene, *s.solution, nullptr, nullptr);
    const FinalGather linked(s.scene, *s.solution, nullptr, nullptr, from_links);
    const ElementHierarchy& elements = s.solution->elements;
    const size_t n = s.scene.triangle_count(), step = std::max<size_t>(1, n / 300);
    double sum2 = 0.0, worst = 0.0;
    size_t lit = 0;
    for (size_t t = 0; t < n; t += step) {
        const Vec3f x = (s.scene.p0[t] + s.scene.p1[t] + s.scene.p2[t]) * (1.0f / 3.0f);
        // A triangle's centroid is its middle child's, all the way down.
        uint32_t leaf = elements.element_of_triangle(uint32_t(t));
        while (elements.child_count(leaf) > 0) leaf = elements.child(leaf, 3);
        const double a = max_component(whole.irradiance(x, uint32_t(t), t));
        const float expected = max_component(s.solution->irradiance[leaf]);
        const double b = max_component(linked.irradiance(x, uint32_t(t), t, expected, leaf));
        if (!(a > 0.0)) continue;
        ++lit;
        const double e = std::fabs(b - a) / a;
        sum2 += e * e;
        worst = std::max(worst, e);
    }
    const double rms = lit ? std::sqrt(sum2 / double(lit)) : 0.0;
    std::printf("  %zu lit points: RMS %.2e, worst %.2e relative; senders %zu from the links, "
                "%zu from the root\n",
                lit, rms, worst, linked.senders(), whole.senders());
    EXPECT_GT(lit, 100u);
    EXPECT_LT(rms, 0.01);
    EXPECT_LT(worst, 0.03);
    EXPECT_LT(linked.senders() * 2, whole.senders());
}

}  // namespace
}  // namespace clusterbake
