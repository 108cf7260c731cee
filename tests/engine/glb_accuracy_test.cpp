// The baked GLB's own accuracy: its _IRRADIANCE, read back from the file's bytes at surface
// points that do not come from the output mesh (glb_irradiance_at.h), against the independent
// path tracer (path_tracer.h), scored as the other accuracy tests score (probe_error.h: relative
// RMS over probes uniform by area, dark and contact probes left out, the reference's noise
// removed). Two scenes: the shared Cornell box (lit by its lamp) and a generated floor with two
// blocks under a constant sky. Each bake is the public API's with default BakeSettings.
//
// The same probes are read off the in-memory output mesh too (BakeSettings::probes_on_output):
// the file must carry exactly what the bake measured on its mesh, so the two agree to float
// rounding; a difference would be an export or a read-back defect.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "clusterbake/clusterbake.h"
#include "clusterbake/gltf_scene_writer.h"
#include "clusterbake/lit_scene.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/probe_error.h"
#include "clusterbake/probes.h"
#include "clusterbake/scene_generators.h"
#include "clusterbake/sky.h"
#include "glb_irradiance_at.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

constexpr const char* kCornell =
    CLUSTERBAKE_SHARED_SCENES "/cornell_box_mcguire/CornellBox-Original.gltf";

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// A bake of `imported` (default `settings` unless given) with `count` probes uniform by area over
// the surfaces a viewer of it sees (place_probes, `seed`): the front of every input triangle and
// the back of every double-sided one that is not enclosed (its twin, known before the solve),
// and their values on the in-memory output mesh. With double_sided "both" those are the sides
// the bake outputs; with "brighter" a back probe reads the side output there.
struct BakedWithProbes {
    BakeResult result;
    std::vector<Probe> probes;          // on the output sides
    std::vector<Vec3f> on_output_mesh;  // probes_on_output at them
    double seconds = 0.0;               // hierarchy + bake
};

std::optional<BakedWithProbes> bake_with_probes(const ImportedScene& imported,
                                                const Lighting& lighting, int count,
                                                uint64_t seed, BakeSettings settings = {}) {
    const auto start = std::chrono::steady_clock::now();
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(imported, {}, nullptr);
    EXPECT_TRUE(hierarchy) << hierarchy.status().to_string();
    if (!hierarchy) return std::nullopt;
    const Scene& scene = imported.scene;
    std::vector<uint32_t> fronts(scene.triangle_count());
    for (uint32_t t = 0; t < fronts.size(); ++t) fronts[t] = t;
    const bool both = settings.double_sided == BakeSettings::DoubleSided::kBoth;
    const std::vector<uint32_t>& backs = twin_triangles(**hierarchy);
    BakedWithProbes out;
    out.probes = place_probes(scene, fronts, backs, count, seed);
    settings.probes = out.probes;
    settings.probes_on_output = true;
    Expected<BakeResult> baked = bake(imported, **hierarchy, lighting, settings);
    EXPECT_TRUE(baked) << baked.status().to_string();
    if (!baked) return std::nullopt;
    out.seconds = seconds_since(start);
    EXPECT_EQ(baked->probe_irradiance_output.size(), settings.probes.size());
    if (baked->probe_irradiance_output.size() != settings.probes.size()) return std::nullopt;
    const bool any_back = std::any_of(backs.begin(), backs.end(),
                                      [](uint32_t t) { return t != UINT32_MAX; });
    EXPECT_EQ(baked->output_back_side, any_back && both ? backs : std::vector<uint32_t>());
    out.on_output_mesh = std::move(baked->probe_irradiance_output);
    out.result = std::move(*baked);
    return out;
}

// A generated scene as a user's upload: written to a GLB and imported from its bytes.
Expected<ImportedScene> imported_scene(const Scene& scene, const char* name) {
    Expected<std::vector<uint8_t>> glb = scene_to_glb(scene);
    if (!glb) return glb.status();
    ImportSettings settings;
    settings.name = name;
    settings.untrusted = true;
    return import_scene(std::move(*glb), settings);
}

// Scores the GLB's values at the probes against the path tracer (`samples` paths per probe) over
// `imported` lit by `lighting`, prints the figures and checks the RMS against `bound`; then checks
// the GLB against the in-memory output mesh at the same probes.
void check_glb(const char* label, const ImportedScene& imported, const Lighting& lighting,
               const BakedWithProbes& baked, int samples, double bound) {
    auto start = std::chrono::steady_clock::now();
    Expected<testing::GlbIrradianceAt> from_file =
        testing::glb_irradiance_at(baked.result.glb, baked.probes);
    ASSERT_TRUE(from_file) << from_file.status().to_string();
    const double read_seconds = seconds_since(start);
    // Every probe lies on an input surface, which the output mesh covers.
    EXPECT_EQ(from_file->unmatched, 0u) << "probes no output triangle faces";

    Scene lit = imported.scene;
    Expected<Sky> sky = apply_lighting(lighting, lit);
    ASSERT_TRUE(sky) << sky.status().to_string();
    ReferenceSettings reference_settings;
    reference_settings.samples_per_probe = samples;
    start = std::chrono::steady_clock::now();
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(lit, *sky, baked.probes, reference_settings);
    ASSERT_TRUE(reference) << reference.status().to_string();
    const double reference_seconds = seconds_since(start);

    const ProbeErrorStats e = probe_errors(from_file->irradiance, *reference);
    const ProbeErrorStats mesh = probe_errors(baked.on_output_mesh, *reference);
    std::printf("  %s: GLB (%zu output triangles) at %zu probes (%zu dark, %zu unmatched): "
                "relative RMS %.5f (%.5f with the reference's noise %.4f at %d paths), median "
                "%.4f, largest %.3f; the in-memory mesh %.5f; bake %.1f s, read %.2f s, "
                "reference %.1f s\n",
                label, from_file->triangles, e.scored, e.dark, from_file->unmatched, e.net_rms,
                e.rms, e.noise, samples, e.median, e.max, mesh.net_rms, baked.seconds,
                read_seconds, reference_seconds);
    // A third at least: the outside of a double-sided box is an output surface, but dark.
    ASSERT_GT(e.scored, baked.probes.size() / 3);
    EXPECT_LE(e.net_rms, bound);

    // The file against the bake's own reading of its mesh: the same vertex values interpolated
    // at the same point, found by another route (the solver leaf under the point there, the
    // nearest GLB triangle here), so only float rounding of positions and weights differs.
    double largest_difference = 0.0;
    size_t largest_at = 0;
    // Relative to the probe's value, or, at a dark probe, to a hundredth of the mean: there the
    // rounding of the barycentric weights acts on brighter corners than the result.
    double mean = 0.0;
    for (const Vec3f& v : baked.on_output_mesh)
        if (std::isfinite(channel_sum(v))) mean += channel_sum(v) / double(baked.probes.size());
    for (size_t i = 0; i < baked.probes.size(); ++i) {
        const double a = channel_sum(from_file->irradiance[i]);
        const double b = channel_sum(baked.on_output_mesh[i]);
        ASSERT_TRUE(std::isfinite(b)) << "probe " << i << " has no value on the output mesh";
        const double difference =
            std::abs(a - b) / std::max({std::abs(a), std::abs(b), 0.01 * mean, 1e-6});
        if (difference > largest_difference) {
            largest_difference = difference;
            largest_at = i;
        }
    }
    std::printf("  %s: GLB vs the in-memory mesh: largest relative difference %.3g (probe %zu: "
                "%.7g vs %.7g)\n",
                label, largest_difference, largest_at,
                channel_sum(from_file->irradiance[largest_at]),
                channel_sum(baked.on_output_mesh[largest_at]));
    // Measured 3.3e-7 (Cornell box) and 7.7e-8 (floor with blocks): a few float ulps.
    EXPECT_LE(largest_difference, 4e-6);
}

// A 4 x 4 m floor (rho 0.5) with a unit cube and a 0.6 x 1.8 x 0.6 m block 0.3 m from it (rho
// 0.7), every face one-sided and facing out, under the sky: shadowed contacts on the floor,
// a narrow gap between the blocks, and their faces lit by the floor.
Scene floor_with_blocks() {
    Scene scene;
    Material floor, block;
    floor.name = "floor";
    floor.reflectance = Vec3f(0.5f);
    block.name = "block";
    block.reflectance = Vec3f(0.7f, 0.65f, 0.6f);
    scene.materials = {floor, block};
    testing::add_indexed_grid(scene, {-2, 0, -2}, {0, 0, 4}, {4, 0, 0}, 8, 0);  // faces +y
    testing::add_box(scene, {{-1.0f, 0, -0.5f}, {0, 1, 0.5f}}, 2, 1);
    testing::add_box(scene, {{0.3f, 0, -0.3f}, {0.9f, 1.8f, 0.3f}}, 2, 1);
    return scene;
}

TEST(GlbAccuracy, CornellBoxGlbMatchesThePathTracer) {
    if (!std::filesystem::exists(kCornell)) GTEST_SKIP() << kCornell << " is absent (no ../shared)";
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "accuracy test (a default bake and a 16384-path reference), skipped in "
                    "sanitizer builds";
#endif
    Expected<ImportedScene> imported = import_scene_file(kCornell);
    ASSERT_TRUE(imported) << imported.status().to_string();
    Lighting lighting;
    lighting.emission.push_back({"Light", Vec3f(17, 12, 4)});
    constexpr int kProbes = 600;
    const std::optional<BakedWithProbes> baked =
        bake_with_probes(*imported, lighting, kProbes, 2026);
    ASSERT_TRUE(baked);
    // Every surface of this box is double-sided, so about half the probes lie on its dark
    // outside or inside its blocks (left out as dark): 600 probes score about 290. 16384 paths,
    // at which the reference's noise is 1.9% (at 1024 its heavy tail made it 7%). Measured
    // 0.0497 (median 0.021, largest 0.56: low, on the floor beside the tall block), and 0.0501
    // at the same probes with double_sided "brighter": the back sides cost the front nothing.
    // With the 300 probes of CornellReference's placement (the lit sides only) it was 0.0360;
    // a few probes at features dominate either figure. The bound leaves 0.005 for changes.
    check_glb("Cornell box", *imported, lighting, *baked, 16384, 0.055);
}

TEST(GlbAccuracy, SkyLitFloorWithBlocksGlbMatchesThePathTracer) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "accuracy test (a default bake and a path-traced reference), skipped in "
                    "sanitizer builds";
#endif
    Expected<ImportedScene> imported = imported_scene(floor_with_blocks(), "floor with blocks");
    ASSERT_TRUE(imported) << imported.status().to_string();
    Lighting lighting;
    lighting.sky = Vec3f(1.0f);
    constexpr int kProbes = 300;
    const std::optional<BakedWithProbes> baked =
        bake_with_probes(*imported, lighting, kProbes, 2027);
    ASSERT_TRUE(baked);
    // 4096 paths: the sky has no heavy tail, the reference's noise is 0.27%. Measured 0.0164
    // (median 0.008, largest 0.11: low, on the tall block's side 2 cm above the floor); the bound
    // leaves 0.0036 for solver changes.
    check_glb("floor with blocks under the sky", *imported, lighting, *baked, 4096, 0.02);
}

TEST(GlbAccuracy, FurnishedRoomsGapsNeedOutputRefinement) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "accuracy test (a bake and a path-traced reference), skipped in sanitizer "
                    "builds";
#endif
    // The bundled sample, lit by its lamp, at a coarse eps: its leaves are large beside the
    // gaps behind its cabinet and shelf and under its tables, where the light fades within
    // centimetres and a leaf's gathered corners interpolate it badly (output_refinement.h).
    Expected<ImportedScene> imported = imported_scene(make_furnished_room(), "furnished room");
    ASSERT_TRUE(imported) << imported.status().to_string();
    BakeSettings settings;
    settings.eps = 0.1;
    constexpr int kProbes = 200;
    const std::optional<BakedWithProbes> baked =
        bake_with_probes(*imported, {}, kProbes, 2028, settings);
    ASSERT_TRUE(baked);
    EXPECT_GT(baked->result.report.output_splits, 0u);
    // 4096 paths: the reference's noise is 1.1%. Measured 0.285 (median 0.041, largest 2.76,
    // in a gap), without output refinement 0.323 (largest 3.09); the report's 200 probes (seed
    // 1) gave 0.260 and 0.383.
    check_glb("furnished room at eps 0.1", *imported, {}, *baked, 4096, 0.3);
}

// A double-sided panel 0.5 m above a floor 4 m square: its top sees the sky, its underside the
// floor, which the sky lights through reflectance 0.5.
Scene panel_over_floor() {
    Scene scene;
    Material floor, panel;
    floor.name = "floor";
    floor.reflectance = Vec3f(0.5f);
    panel.name = "panel";
    panel.reflectance = Vec3f(0.6f);
    panel.double_sided = true;
    scene.materials = {floor, panel};
    testing::add_indexed_grid(scene, {-2, 0, -2}, {0, 0, 4}, {4, 0, 0}, 8, 0);  // faces +y
    testing::add_indexed_grid(scene, {-0.5f, 0.5f, -0.5f}, {0, 0, 1}, {1, 0, 0}, 4, 1);
    return scene;
}

TEST(GlbAccuracy, EachSideOfADoubleSidedPanelCarriesItsOwnLight) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "accuracy test (two bakes and a path-traced reference), skipped in "
                    "sanitizer builds";
#endif
    Expected<ImportedScene> imported = imported_scene(panel_over_floor(), "panel over a floor");
    ASSERT_TRUE(imported) << imported.status().to_string();
    Lighting lighting;
    lighting.sky = Vec3f(1.0f);
    constexpr int kProbes = 300;
    const std::optional<BakedWithProbes> both =
        bake_with_probes(*imported, lighting, kProbes, 2029);
    ASSERT_TRUE(both);
    EXPECT_EQ(both->result.report.output_back_sides, 32u);  // the panel's 2 x 4 x 4 triangles
    size_t under = 0;
    for (const Probe& p : both->probes) under += p.normal.y < -0.5;
    EXPECT_GT(under, 5u) << "probes on the panel's underside";
    // 4096 paths (noise 0.19%). Measured 0.0093 (largest 0.062); the bound is that of the floor
    // with blocks.
    check_glb("panel over a floor, both sides", *imported, lighting, *both, 4096, 0.02);

    // One side per triangle, shown on both: the underside shows the top's sky light.
    BakeSettings brighter;
    brighter.double_sided = BakeSettings::DoubleSided::kBrighter;
    const std::optional<BakedWithProbes> one =
        bake_with_probes(*imported, lighting, kProbes, 2029, brighter);
    ASSERT_TRUE(one);
    EXPECT_EQ(one->result.report.output_back_sides, 0u);
    ASSERT_EQ(one->probes.size(), both->probes.size());
    for (size_t i = 0; i < one->probes.size(); ++i)
        ASSERT_TRUE(one->probes[i].position == both->probes[i].position &&
                    one->probes[i].normal == both->probes[i].normal)
            << "probe " << i;
    Scene lit = imported->scene;
    Expected<Sky> sky = apply_lighting(lighting, lit);
    ASSERT_TRUE(sky);
    ReferenceSettings reference_settings;
    reference_settings.samples_per_probe = 1024;
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(lit, *sky, one->probes, reference_settings);
    ASSERT_TRUE(reference) << reference.status().to_string();
    Expected<testing::GlbIrradianceAt> from_file =
        testing::glb_irradiance_at(one->result.glb, one->probes);
    ASSERT_TRUE(from_file) << from_file.status().to_string();
    const ProbeErrorStats e = probe_errors(from_file->irradiance, *reference);
    std::printf("  panel over a floor, brighter side only: GLB relative RMS %.4f, largest %.3f\n",
                e.net_rms, e.max);
    // Measured 0.301 (largest 1.45, on the underside): what "both" exists to remove.
    EXPECT_GT(e.net_rms, 0.1);
}

TEST(GlbAccuracy, AFileWithoutIrradianceIsRefusedNotReadAsDark) {
    // An unbaked file: the reader must fail naming the primitive, not report zeros.
    Expected<std::vector<uint8_t>> glb = scene_to_glb(floor_with_blocks());
    ASSERT_TRUE(glb) << glb.status().to_string();
    const std::vector<Probe> probes{{{0.0, 0.0, 1.5}, {0.0, 1.0, 0.0}}};
    Expected<testing::GlbIrradianceAt> read = testing::glb_irradiance_at(*glb, probes);
    ASSERT_FALSE(read);
    EXPECT_NE(read.status().message().find("meshes[0].primitives[0]: no _IRRADIANCE"),
              std::string::npos)
        << read.status().message();
}

}  // namespace
}  // namespace clusterbake
