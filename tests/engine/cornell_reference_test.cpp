// The solver against the independent Monte Carlo reference (path_tracer.h) on the Cornell box of
// ../shared (its materials are doubleSided; the light is the material "Light" at Le = 17,12,4):
// the area-weighted relative RMS of the irradiance over a few hundred probes placed uniformly by
// area, at the default eps, each probe's value gathered at its point (final_gather.h). The
// issue's bound is 5%.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "clusterbake/final_gather.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/probe_error.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/sampling.h"
#include "clusterbake/two_sided.h"
#include "solved_scene.h"

namespace clusterbake {
namespace {

constexpr const char* kCornell = CLUSTERBAKE_SHARED_SCENES "/cornell_box_mcguire/CornellBox-Original.gltf";

// The imported box (the light at Le = 17,12,4), its two-sided solver scene, and a solve of it.
struct SolvedCornell {
    Scene scene;
    TwoSidedScene two_sided;
    std::unique_ptr<testing::SolvedScene> solved;  // of two_sided.scene
};

std::unique_ptr<SolvedCornell> solve_cornell(const RadiositySettings& settings) {
    auto out = std::make_unique<SolvedCornell>();
    Expected<ImportResult> imported = import_gltf_file(kCornell);
    EXPECT_TRUE(imported) << imported.status().to_string();
    if (!imported) return nullptr;
    out->scene = std::move(imported->scene);
    for (Material& m : out->scene.materials)
        if (m.name == "Light") m.emission = Vec3f{17, 12, 4};
    out->two_sided = make_two_sided_scene(out->scene);
    Expected<std::unique_ptr<testing::SolvedScene>> solved =
        testing::solve_with_visibility(out->two_sided.scene, settings);
    EXPECT_TRUE(solved) << solved.status().to_string();
    if (!solved) return nullptr;
    out->solved = std::move(*solved);
    return out;
}

TEST(CornellReference, SolverMatchesThePathTracer) {
    if (!std::filesystem::exists(kCornell)) GTEST_SKIP() << kCornell << " is absent (no ../shared)";
#ifdef CLUSTERBAKE_SANITIZED
    // An accuracy test (183 s under ASan); the sanitizers check the same code on smaller cases.
    GTEST_SKIP() << "accuracy test, skipped in sanitizer builds";
#endif
    const std::unique_ptr<SolvedCornell> s = solve_cornell({});  // the default eps
    ASSERT_TRUE(s);
    const RadiositySolution& solution = *s->solved->solution;

    // Probes uniform by area over the input triangles, each on the side the bake outputs (the
    // lit one: the inside of the box, the outside of the blocks).
    const std::vector<uint32_t> sides =
        output_sides(s->two_sided, solution.triangle_irradiances());
    constexpr int kProbes = 300;
    const std::vector<Probe> probes = place_probes(s->scene, sides, {}, kProbes, 2026);
    const FinalGather gather(s->solved->scene, solution, s->solved->visibility.get(), nullptr);
    const ProbeResults ours =
        evaluate_probes(s->solved->scene, s->solved->tree, solution, probes, &gather);

    ReferenceSettings reference_settings;
    // The reference's noise is heavy-tailed here (paths that find the bright gap between the
    // lamp's back and the ceiling): at 1024 paths it was 7% RMS and inflated the measured error
    // from 0.105 to 0.125 even after subtraction; at 16384 it is 2%.
    reference_settings.samples_per_probe = 16384;
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(s->scene, Sky{}, probes, reference_settings);
    ASSERT_TRUE(reference) << reference.status().to_string();

    for (size_t i = 0; i < probes.size(); ++i) {
        const Vec3f h = ours.irradiance[i];
        ASSERT_TRUE(std::isfinite(h.x) && std::isfinite(h.y) && std::isfinite(h.z)) << "probe " << i;
    }
    // The reference's own noise is removed in quadrature (net_rms), so the RMS measures the
    // solver; dark probes are left out (probe_error.h).
    const ProbeErrorStats e = probe_errors(ours.irradiance, *reference);
    ASSERT_GT(e.scored, size_t(kProbes / 2));
    std::printf("  %zu probes (%zu dark): relative RMS %.5f (%.5f before removing the "
                "reference's noise %.4f), largest %.3f; %zu links, %zu elements\n",
                e.scored, e.dark, e.net_rms, e.rms, e.noise, e.max, solution.stats.links,
                solution.stats.elements);
    // The solver issue's bound. Measured 0.0234 (0.0305 before removing the reference's noise),
    // 0.0415 with the settings of --no-sharp, where the largest errors were on the ceiling over
    // the lamp (a stiff 1 cm gap, 15-20% low, from the energy normalisation, see radiosity.h)
    // and at a probe on a block 1 mm above the floor (35% low: the floor elements beside the
    // block also cover some floor under it).
    EXPECT_LE(e.net_rms, 0.05);
    // What the GLB carries at these probes is GlbAccuracy.CornellBoxGlbMatchesThePathTracer's
    // subject: the baked file itself, read at the same 300 probes.
}

TEST(CornellReference, RegatheringNearSendersMendsTheRoomsEdges) {
    // Points 1 cm from two of the room's planes (FinalGatherSettings::near_radii says why they
    // are off), with the default settings at eps 0.03, where the edges were half of the RMS error
    // of the report's probes. The RMS over these points must fall by at least 30% when the
    // near senders are gathered again; measured below.
    if (!std::filesystem::exists(kCornell)) GTEST_SKIP() << kCornell << " is absent (no ../shared)";
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "accuracy test, skipped in sanitizer builds";
#endif
    RadiositySettings settings;
    settings.eps = 0.03;
    const std::unique_ptr<SolvedCornell> s = solve_cornell(settings);
    ASSERT_TRUE(s);
    // The room: x in [-1.02, 1], y in [0, 1.99], back wall z = -1.04, open front.
    const double x0 = -1.02, x1 = 1.0, y1 = 1.99, z0 = -1.04, in = 0.01;
    std::vector<Probe> probes;
    for (int i = 0; i < 8; ++i) {
        const double t = 0.1 + 0.8 * (i + 0.5) / 8.0;
        const double x = x0 + (x1 - x0) * t, y = y1 * t, z = z0 + 2.0 * t;
        probes.push_back({{x, y1, z0 + in}, {0, -1, 0}});  // ceiling along the back wall
        probes.push_back({{x, 0.0, z0 + in}, {0, 1, 0}});  // floor along the back wall
        probes.push_back({{x0 + in, y, z0}, {0, 0, 1}});   // back wall along the left wall
        probes.push_back({{x1 - in, y1, z}, {0, -1, 0}});  // ceiling along the right wall
    }
    ReferenceSettings reference_settings;
    reference_settings.samples_per_probe = 16384;
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(s->scene, Sky{}, probes, reference_settings);
    ASSERT_TRUE(reference) << reference.status().to_string();

    FinalGatherSettings plain;
    plain.near_radii = 0.0;
    const testing::SolvedScene& solved = *s->solved;
    const FinalGather once(solved.scene, *solved.solution, solved.visibility.get(), nullptr, plain);
    const FinalGather twice(solved.scene, *solved.solution, solved.visibility.get(), nullptr);
    const auto error = [&](const FinalGather& gather) {
        const ProbeResults values =
            evaluate_probes(solved.scene, solved.tree, *solved.solution, probes, &gather);
        return probe_errors(values.irradiance, *reference);
    };
    const ProbeErrorStats a = error(once), b = error(twice);
    std::printf("  %zu edge probes: relative RMS %.4f gathered once, %.4f with near senders "
                "re-gathered (reference noise %.4f)\n", b.scored, a.net_rms, b.net_rms, b.noise);
    EXPECT_GE(b.scored, probes.size() * 3 / 4);
    EXPECT_LT(b.net_rms, 0.7 * a.net_rms);
}

}  // namespace
}  // namespace clusterbake
