// Sharp changes of light (radiosity.h, "Sharp changes" and "Energy normalisation"): a lamp hanging
// 1 cm below a ceiling, as in the Cornell box of ../shared, where the lamp's back (reflectance 1,
// emitting like its front) and the ceiling make a stiff cavity whose light leaks out at its rim.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <vector>

#include "clusterbake/cluster_build.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/final_gather.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/two_sided.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

using testing::add_grid;

constexpr float kCeiling = 2.0f;
constexpr float kGap = 0.01f;
constexpr float kLampHalf = 0.25f;
// The solver's minimum element area; 10x coarser under the sanitizers, where the default's
// bakes take a minute and a half each.
#ifdef CLUSTERBAKE_SANITIZED
constexpr double kMinAreaFraction = 1e-4;
#else
constexpr double kMinAreaFraction = RadiositySettings{}.min_area_fraction;
#endif

// A 2 x 2 m ceiling (facing down) over a floor, both of reflectance 0.72, and a 0.5 x 0.5 m
// double-sided lamp 1 cm below the ceiling that emits Le = 1 from both sides and reflects
// everything (the solver sees it as two sheets, two_sided.h).
Scene lamp_under_a_ceiling() {
    Scene scene;
    Material grey, lamp;
    grey.reflectance = Vec3f(0.72f);
    lamp.reflectance = Vec3f(1.0f);
    lamp.emission = Vec3f(1.0f);
    lamp.double_sided = true;
    scene.materials = {grey, lamp};
    scene.objects.resize(3);
    add_grid(scene, {-1, kCeiling, -1}, {2, 0, 0}, {0, 0, 2}, 4, 0, 0);  // ceiling, faces -y
    add_grid(scene, {-1, 0, -1}, {0, 0, 2}, {2, 0, 0}, 4, 0, 1);         // floor, faces +y
    const float y = kCeiling - kGap, s = 2 * kLampHalf;
    add_grid(scene, {-kLampHalf, y, -kLampHalf}, {s, 0, 0}, {0, 0, s}, 1, 1, 2);  // faces -y
    return scene;
}

// Probes on the ceiling inside the gap, facing down.
std::vector<Probe> gap_probes() {
    std::vector<Probe> probes;
    for (double x : {-0.15, 0.0, 0.15})
        for (double z : {-0.15, 0.0, 0.15}) probes.push_back({{x, kCeiling, z}, {0, -1, 0}});
    return probes;
}

// The tree on the heap: the solution's element hierarchy refers to it.
struct Bake {
    std::unique_ptr<ClusterTree> tree;
    std::optional<RadiositySolution> solution;
};

Bake bake(const Scene& scene, const Visibility* visibility, bool sharp) {
    Bake b;
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    EXPECT_TRUE(tree);
    b.tree = std::make_unique<ClusterTree>(std::move(*tree));
    RadiositySettings settings;
    settings.eps = 0.01;
    settings.min_area_fraction = kMinAreaFraction;
    settings.visibility = visibility;
    if (!sharp) settings.ignore_sharp_changes();
    Expected<RadiositySolution> solution = solve_radiosity(scene, *b.tree, settings);
    EXPECT_TRUE(solution) << solution.status().to_string();
    if (solution) b.solution.emplace(std::move(*solution));
    return b;
}

// The relative error of the gathered irradiance at the probes against the path tracer: its
// mean (signed) and its largest magnitude.
struct RelativeErrors {
    double mean = 0.0;
    double worst = 0.0;
};

RelativeErrors relative_errors(const Scene& scene, const Bake& b, const Visibility* visibility,
                               const std::vector<Probe>& probes,
                               const std::vector<ReferenceValue>& reference) {
    const FinalGather gather(scene, *b.solution, visibility, nullptr);
    const ProbeResults ours = evaluate_probes(scene, *b.tree, *b.solution, probes, &gather);
    RelativeErrors out;
    for (size_t i = 0; i < probes.size(); ++i) {
        const double h = ours.irradiance[i].x, ref = reference[i].irradiance.x;
        EXPECT_TRUE(std::isfinite(h) && h >= 0.0) << "probe " << i;
        const double e = (h - ref) / ref;
        out.mean += e / double(probes.size());
        out.worst = std::max(out.worst, std::fabs(e));
    }
    return out;
}

// The scene, its visibility and both bakes, made once per process, when a test first asks (ctest
// runs each test in a process of its own).
struct Shared {
    Scene input;               // what the path tracer sees (double-sided lamp)
    TwoSidedScene two_sided;   // what the solver sees (the lamp as two sheets)
    std::unique_ptr<EmbreeVisibility> visibility;
    Bake plain, sharp;
};

const Shared& shared() {
    static const Shared* made = [] {
        auto* s = new Shared{lamp_under_a_ceiling(), {}, nullptr, {}, {}};
        s->two_sided = make_two_sided_scene(s->input);
        Expected<std::unique_ptr<EmbreeVisibility>> visibility =
            EmbreeVisibility::create(s->two_sided.scene);
        EXPECT_TRUE(visibility) << visibility.status().to_string();
        if (visibility) s->visibility = std::move(*visibility);
        s->plain = bake(s->two_sided.scene, s->visibility.get(), false);
        s->sharp = bake(s->two_sided.scene, s->visibility.get(), true);
        return s;
    }();
    return *made;
}

TEST(SharpChanges, TheDefaultKeepsTheLightOfALampsGap) {
#ifdef CLUSTERBAKE_SANITIZED
    // An accuracy test; the sanitizers check the same code in the test below.
    GTEST_SKIP() << "accuracy test, skipped in sanitizer builds";
#endif
    // The ceiling inside the gap against the path tracer, with the default settings (sharp).
    // A gap leaf's over-coverage comes from the links it inherits from coarser ceiling elements
    // half outside the gap, which see the floor that the lamp hides from the leaf; the default
    // normalisation takes it from those inherited links first, so the lamp's light stays.
    // Proportional normalisation (--no-sharp, printed for comparison, not asserted) takes it
    // from all of a leaf's links alike, and the cavity's inter-reflection amplifies the loss.
    const Shared& b = shared();
    ASSERT_TRUE(b.visibility && b.plain.solution && b.sharp.solution);
    const Scene& scene = b.two_sided.scene;
    const Visibility* visibility = b.visibility.get();
    const std::vector<Probe> probes = gap_probes();
    ReferenceSettings reference_settings;
    reference_settings.samples_per_probe = 16384;
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(b.input, Sky{}, probes, reference_settings);
    ASSERT_TRUE(reference) << reference.status().to_string();
    double noise = 0.0;
    for (const ReferenceValue& r : *reference) {
        ASSERT_FALSE(r.excluded);
        noise = std::max(noise, double(r.standard_error.x / r.irradiance.x));
    }

    const Bake& plain = b.plain;
    const Bake& sharp = b.sharp;
    const RelativeErrors plain_error = relative_errors(scene, plain, visibility, probes, *reference);
    const RelativeErrors sharp_error = relative_errors(scene, sharp, visibility, probes, *reference);
    std::printf("  gap ceiling, relative error: default (sharp) mean %+.4f, worst %.4f (%zu "
                "links); --no-sharp mean %+.4f, worst %.4f (%zu links); reference noise at most "
                "%.4f (%d paths)\n",
                sharp_error.mean, sharp_error.worst, sharp.solution->stats.links,
                plain_error.mean, plain_error.worst, plain.solution->stats.links, noise,
                reference_settings.samples_per_probe);
    // Tolerance: 5%, for the mean and for every probe. Measured: mean -2.9%, worst 3.3%, with
    // a reference of 16384 paths per probe (relative standard error at most 0.13%).
    // --no-sharp measured mean -27.0%, worst 28.9% (radiosity.h, "Energy normalisation").
    EXPECT_LT(std::fabs(sharp_error.mean), 0.05);
    EXPECT_LT(sharp_error.worst, 0.05);
}

// The smallest leaf of `scene`'s ceiling (its first 32 triangles) and whether every leaf below
// `min_area` lies within `band` of the lamp's outline.
struct CeilingLeaves {
    float smallest = INFINITY;
    size_t below_min_area = 0;
    size_t below_min_area_off_the_outline = 0;
};

CeilingLeaves ceiling_leaves(const RadiositySolution& solution, float min_area, float band) {
    CeilingLeaves out;
    const ElementHierarchy& el = solution.elements;
    for (uint32_t e = 0; e < el.size(); ++e) {
        if (!el.is_surface(e) || el.child_count(e) != 0 || el.triangle(e) >= 32) continue;
        const float a = el.area(e);
        out.smallest = std::min(out.smallest, a);
        if (a >= min_area) continue;
        ++out.below_min_area;
        const std::array<Vec3f, 3>& c = el.corners(e);
        const Vec3f centre = (c[0] + c[1] + c[2]) * (1.0f / 3.0f);
        // Distance to the outline of the square |x|, |z| <= kLampHalf (Chebyshev is enough).
        const float outline =
            std::fabs(std::max(std::fabs(centre.x), std::fabs(centre.z)) - kLampHalf);
        if (outline > band) ++out.below_min_area_off_the_outline;
    }
    return out;
}

TEST(SharpChanges, SplitBelowTheMinimumAreaOnlyAtTheLampsOutline) {
    const Shared& b = shared();
    ASSERT_TRUE(b.visibility && b.plain.solution && b.sharp.solution);
    double total_area = 0.0;
    for (float a : b.two_sided.scene.area) total_area += a;
    const float min_area = float(kMinAreaFraction * total_area);
    const Bake& plain = b.plain;
    const Bake& sharp = b.sharp;
    // A few leaves of the minimum area (1.3 cm across by default, 4 cm under the sanitizers).
    const float band = 4.0f * std::sqrt(2.0f * min_area);
    const CeilingLeaves p = ceiling_leaves(*plain.solution, min_area, band);
    const CeilingLeaves s = ceiling_leaves(*sharp.solution, min_area, band);
    std::printf("  ceiling leaves below the minimum area %.2e: proportional %zu, sharp %zu "
                "(%zu off the outline, smallest %.2e)\n",
                min_area, p.below_min_area, s.below_min_area, s.below_min_area_off_the_outline,
                s.smallest);
    EXPECT_EQ(p.below_min_area, 0u);
    EXPECT_GT(s.below_min_area, 0u);
    EXPECT_EQ(s.below_min_area_off_the_outline, 0u);
    const int levels = RadiositySettings::kSharpLevels;
    EXPECT_GE(s.smallest, std::ldexp(min_area, -2 * levels) * 0.999f);
}

}  // namespace
}  // namespace clusterbake
