// The solver against the independent Monte Carlo reference (path_tracer.h) on the Cornell box of
// ../shared (its materials are doubleSided; the light is the material "Light" at Le = 17,12,4):
// the area-weighted relative RMS of the irradiance over a few hundred probes placed uniformly by
// area, at the default eps, each probe's value gathered at its point (final_gather.h). The
// issue's bound is 5%.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "clusterbake/cluster_build.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/probe_error.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/sampling.h"
#include "clusterbake/two_sided.h"

namespace clusterbake {
namespace {

constexpr const char* kCornell = CLUSTERBAKE_SHARED_SCENES "/cornell_box_mcguire/CornellBox-Original.gltf";

TEST(CornellReference, SolverMatchesThePathTracer) {
    if (!std::filesystem::exists(kCornell)) GTEST_SKIP() << kCornell << " is absent (no ../shared)";
#ifdef CLUSTERBAKE_SANITIZED
    // An accuracy test (183 s under ASan); the sanitizers check the same code on smaller cases.
    GTEST_SKIP() << "accuracy test, skipped in sanitizer builds";
#endif
    Expected<ImportResult> imported = import_gltf_file(kCornell);
    ASSERT_TRUE(imported) << imported.status().to_string();
    Scene& scene = imported->scene;
    for (Material& m : scene.materials)
        if (m.name == "Light") m.emission = Vec3f{17, 12, 4};

    const TwoSidedScene two_sided = make_two_sided_scene(scene);
    Expected<ClusterTree> tree = build_cluster_tree(two_sided.scene);
    ASSERT_TRUE(tree);
    Expected<std::unique_ptr<EmbreeVisibility>> visibility =
        EmbreeVisibility::create(two_sided.scene);
    ASSERT_TRUE(visibility);
    RadiositySettings settings;  // the default eps
    settings.visibility = visibility->get();
    Expected<RadiositySolution> solution = solve_radiosity(two_sided.scene, *tree, settings);
    ASSERT_TRUE(solution) << solution.status().to_string();

    // Probes uniform by area over the input triangles, each on the side the bake outputs (the
    // lit one: the inside of the box, the outside of the blocks).
    const std::vector<uint32_t> sides = output_sides(two_sided, solution->triangle_irradiances());
    constexpr int kProbes = 300;
    const std::vector<Probe> probes = place_probes(scene, sides, kProbes, 2026);
    const FinalGather gather(two_sided.scene, *solution, visibility->get(), nullptr);
    const ProbeResults ours = evaluate_probes(two_sided.scene, *tree, *solution, probes, &gather);

    ReferenceSettings reference_settings;
    // The reference's noise is heavy-tailed here (paths that find the bright gap between the
    // lamp's back and the ceiling): at 1024 paths it was 7% RMS and inflated the measured error
    // from 0.105 to 0.125 even after subtraction; at 16384 it is 2%.
    reference_settings.samples_per_probe = 16384;
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(scene, Sky{}, probes, reference_settings);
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
                e.scored, e.dark, e.net_rms, e.rms, e.noise, e.max, solution->stats.links,
                solution->stats.elements);
    // The solver issue's bound. Measured 0.0425 (0.0468 before removing the reference's noise):
    // the largest errors are on the ceiling over the lamp (a stiff 1 cm gap, 15-20% low, from
    // the energy normalisation, see radiosity.h) and at a probe on a block 1 mm above the floor
    // (35% low: the floor elements beside the block also cover some floor under it).
    EXPECT_LE(e.net_rms, 0.05);
}

}  // namespace
}  // namespace clusterbake
