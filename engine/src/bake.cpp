// bake (clusterbake.h): solve, export, probes, preview, report, in a task arena of the bake's
// own thread count. Each stage says in the report whether it ran and why (DESIGN.md 6).
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "clusterbake/bake_preview.h"
#include "clusterbake/clusterbake.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/final_gather.h"
#include "clusterbake/gltf_export.h"
#include "clusterbake/image.h"
#include "clusterbake/lit_scene.h"
#include "clusterbake/output_refinement.h"
#include "clusterbake/peak_memory.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/two_sided.h"
#include "clusterbake/vertex_fit.h"
#include "clusterbake/vertex_gather.h"
#include "prepared_hierarchy.h"

namespace clusterbake {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
    return std::chrono::duration<double>(Clock::now() - start).count();
}

constexpr float kInvPi = 0.318309886f;

struct VertexValues {
    BakedVertexValues values;
    size_t clamped = 0;  // vertex channels of H or B below 0 after the fit, set to 0
};

// Per object: each triangle's area-averaged H (and B) on all three corners, L2-fitted onto the
// vertices. The fit may undershoot next to a sharp change; H and B are >= 0 by definition, so
// such values are clamped to 0 (and counted).
VertexValues vertex_values(const Scene& scene, const RadiositySolution& solution,
                           const std::vector<uint32_t>& output_element,
                           const std::vector<size_t>& vertex_counts, bool with_radiosity) {
    VertexValues out;
    out.values.objects.resize(scene.objects.size());
    auto fit = [&](size_t object, auto&& value_of) {
        const SceneObject& obj = scene.objects[object];
        std::vector<std::array<Vec3f, 3>> corners(obj.triangle_count);
        for (uint32_t i = 0; i < obj.triangle_count; ++i) {
            const Vec3f v = value_of(obj.first_triangle + i);
            corners[i] = {v, v, v};
        }
        std::vector<Vec3f> fitted =
            fit_object_vertex_values(scene, object, vertex_counts[object], corners);
        for (Vec3f& v : fitted)
            for (int c = 0; c < 3; ++c)
                if (v[c] < 0.0f) {
                    v[c] = 0.0f;
                    ++out.clamped;
                }
        return fitted;
    };
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        if (scene.objects[i].triangle_count == 0) continue;  // nothing drawn: left unbaked
        BakedVertexValues::Object& o = out.values.objects[i];
        o.irradiance = fit(i, [&](uint32_t t) { return solution.irradiance[output_element[t]]; });
        if (with_radiosity)
            o.radiosity = fit(i, [&](uint32_t t) { return solution.radiosity[output_element[t]]; });
    }
    return out;
}

// The displayed radiance at each triangle's corners for the preview: reflectance x H / pi + Le
// (what leaves a Lambertian surface), H from the fitted vertex values, so the preview shows
// what the GLB carries rather than the element solution.
std::vector<std::array<Vec3f, 3>> preview_corner_values(const Scene& scene,
                                                        const BakedVertexValues& values) {
    std::vector<std::array<Vec3f, 3>> corners(scene.triangle_count());
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const SceneObject& obj = scene.objects[i];
        const std::vector<Vec3f>& h = values.objects[i].irradiance;
        for (uint32_t t = obj.first_triangle; t < obj.first_triangle + obj.triangle_count; ++t) {
            const Material& m = scene.materials[scene.material[t]];
            for (int k = 0; k < 3; ++k)
                corners[t][k] = m.reflectance * h[scene.source_vertices[t][k]] * kInvPi +
                                m.emission;
        }
    }
    return corners;
}

// The same from per-triangle corner irradiance (the refined mesh's world-space view); values
// the fit undershot below 0 are drawn as 0.
std::vector<std::array<Vec3f, 3>> radiance_corners(const Scene& scene,
                                                   const std::vector<std::array<Vec3f, 3>>& h) {
    std::vector<std::array<Vec3f, 3>> corners(scene.triangle_count());
    for (size_t t = 0; t < corners.size(); ++t) {
        const Material& m = scene.materials[scene.material[t]];
        for (int k = 0; k < 3; ++k)
            corners[t][k] = m.reflectance * max(h[t][k], Vec3f{}) * kInvPi + m.emission;
    }
    return corners;
}

// The share of max_seconds the solve may take when the vertex values are gathered after it.
constexpr double kSolveShareOfMaxSeconds = 0.5;

RadiositySettings solver_settings(const BakeSettings& s) {
    RadiositySettings out;
    out.eps = s.eps;
    out.oracle = s.oracle == BakeSettings::Oracle::kBf ? RadiositySettings::Oracle::kBf
                                                       : RadiositySettings::Oracle::kError;
    out.cluster_transfer = s.cluster_transfer == BakeSettings::ClusterTransfer::kIsotropic
                               ? RadiositySettings::ClusterTransfer::kIsotropic
                               : RadiositySettings::ClusterTransfer::kDirectional;
    out.iteration = s.iteration == BakeSettings::Iteration::kJacobi
                        ? RadiositySettings::Iteration::kJacobi
                        : RadiositySettings::Iteration::kGaussSeidel;
    out.initial_linking = s.initial_linking == BakeSettings::InitialLinking::kQuadratic
                              ? RadiositySettings::InitialLinking::kQuadratic
                              : RadiositySettings::InitialLinking::kRootSelfLink;
    if (!s.sharp) out.ignore_sharp_changes();
    // Gathered vertex values pay more than refinement does once time is short (the furnished
    // room's GLB: 11% RMS gathered, 27% fitted), so the refined-mesh solve leaves them half.
    const bool gathers = s.mesh == BakeSettings::Mesh::kRefined &&
                         s.vertex_values == BakeSettings::VertexValues::kGather;
    out.max_seconds = gathers ? kSolveShareOfMaxSeconds * s.max_seconds : s.max_seconds;
    return out;
}

std::string number_text(double x) {
    char text[32];
    std::snprintf(text, sizeof text, "%g", x);
    return text;
}

const Status kCancelledStatus(StatusCode::kCancelled, "the bake was cancelled");

Expected<BakeResult> bake_stages(const ImportedScene& imported, const Hierarchy& hierarchy,
                                 const Lighting& lighting, const BakeSettings& settings,
                                 BakeProgress* progress, Relight* relight) {
    const auto total_start = Clock::now();
    Progress* engine = progress ? &progress->engine() : nullptr;
    auto cancelled = [&] { return progress && progress->cancelled(); };
    auto begin = [&](std::string_view stage) {
        if (progress) progress->begin_stage(stage);
    };

    BakeResult result;
    BakeReport& report = result.report;
    report.scene = imported.settings.name;
    report.triangles = imported.scene.triangle_count();
    report.dropped_triangles = imported.dropped_triangles;
    report.settings = settings;
    report.settings.probes.clear();
    report.warnings = imported.warnings;
    report.warnings.insert(report.warnings.end(), hierarchy.info.warnings.begin(),
                           hierarchy.info.warnings.end());
    report.hierarchy_cache = hierarchy.info.cache;
    report.double_sided_twins = hierarchy.info.twins;
    report.enclosed_back_sides = hierarchy.info.enclosed_back_sides;
    StageLog stages{report.stages};
    stages.push_back({"import", true, imported.seconds, "always: the scene to bake"});
    report.stages.insert(report.stages.end(), hierarchy.info.stages.begin(),
                         hierarchy.info.stages.end());

    // The light of this request, in copies of the scene's materials and lights; the hierarchy
    // and the imported scene stay as they are for other bakes.
    Scene scene = imported.scene;
    Expected<Sky> sky = apply_lighting(lighting, scene);
    if (!sky) return sky.status();
    if (Status s = require_light(scene, *sky); !s) return s;
    Scene solver = hierarchy.two_sided.scene;
    solver.materials = scene.materials;  // twins keep their material indices (two_sided.h)
    solver.lights = scene.lights;
    report.punctual_lights = solver.lights.size();
    report.sky = sky->kind() == Sky::Kind::kNone       ? "none"
                 : sky->kind() == Sky::Kind::kConstant ? "constant"
                                                       : "map";

    // ---- visibility
    begin("visibility");
    auto start = Clock::now();
    EmbreeVisibilityOptions visibility_options;
    visibility_options.device.threads = settings.threads;
    Expected<std::unique_ptr<EmbreeVisibility>> visibility =
        EmbreeVisibility::create(solver, visibility_options);
    if (!visibility) return visibility.status();
    stages.push_back({"visibility", true, seconds_since(start),
                      "shadow rays for the solver's links (Embree scene)"});
    if (cancelled()) return kCancelledStatus;

    // ---- solve
    begin("solve");
    RadiositySettings solve_settings = solver_settings(settings);
    solve_settings.sky = &*sky;
    solve_settings.visibility = visibility->get();
    // The refined mesh's vertex values gathered at the vertices (the export below).
    const bool gather_values = settings.mesh == BakeSettings::Mesh::kRefined &&
                               settings.vertex_values == BakeSettings::VertexValues::kGather;
    // The vertex gathers walk from each leaf's links (final_gather.h); a re-light starts from them.
    solve_settings.keep_links = gather_values;
    if (relight) {
        solve_settings.keep_links = true;
        if (relight->from) {
            std::string why = "solved over another hierarchy";
            if (relight->from->hierarchy.get() == &hierarchy && relight->from->links &&
                compatible_start(*relight->from->links, hierarchy.tree, solve_settings, &why)) {
                solve_settings.start = relight->from->links.get();
                report.relight_why = "started from the links of an earlier bake";
            } else {
                report.relight_why = "earlier links not used: " + why;
            }
        }
    }
    start = Clock::now();
    const auto solve_start = start;
    Expected<RadiositySolution> solution =
        solve_radiosity(solver, hierarchy.tree, solve_settings, engine);
    if (!solution) return solution.status();
    if (Status s = (*visibility)->status(); !s) return s;
    if (cancelled()) return kCancelledStatus;
    const RadiosityStats& stats = solution->stats;
    report.links_reused = solve_settings.start != nullptr;
    report.reused_links = stats.reused_links;
    if (relight && solution->links)
        relight->solved = std::make_shared<const RelightLinks>(
            RelightLinks{hierarchy.shared_from_this(), solution->links});
    const bool bf = settings.oracle == BakeSettings::Oracle::kBf;
    stages.push_back({"solve", true, seconds_since(start),
                      "always: hierarchical radiosity, eps " + number_text(settings.eps) +
                          (bf ? ", BF oracle" : ", error-driven oracle") +
                          (settings.sharp ? ", sharp changes resolved"
                                          : ", sharp changes not resolved (sharp: false)") +
                          (stats.cut_short ? "; cut short by max_seconds" : "") +
                          (report.links_reused
                               ? "; re-lit from " + std::to_string(stats.reused_links) +
                                     " links of an earlier bake"
                               : std::string())});
    {
        std::string why;
        if (!solver.lights.empty())
            why += std::to_string(solver.lights.size()) + " punctual light(s)";
        if (sky->emits()) why += std::string(why.empty() ? "" : " and ") + "a sky";
        stages.push_back({"direct_light", !why.empty(), 0.0,
                          why.empty() ? "no punctual light, no sky: only escape rays for the "
                                        "energy normalisation"
                                      : why + ": " + std::to_string(stats.direct_rays) +
                                            " rays, part of the solve"});
    }

    // ---- export (the vertex gathers first, their own progress stage)
    begin(gather_values ? "gather" : "export");
    start = Clock::now();
    const bool radiance = settings.output == BakeSettings::Output::kRadiance;
    // Each side of a double-sided surface on its own (refined mesh), or one side per input
    // triangle, the brighter (two_sided.h).
    const bool both_sides = settings.outputs_both_sides() && hierarchy.two_sided.twins() > 0;
    std::vector<uint32_t> sides, back_sides;
    if (both_sides) {
        sides.resize(hierarchy.two_sided.twin.size());
        std::iota(sides.begin(), sides.end(), 0u);
        back_sides = hierarchy.two_sided.twin;
        report.output_back_sides = hierarchy.two_sided.twins();
    } else {
        sides = output_sides(hierarchy.two_sided, solution->triangle_irradiances());
    }
    const std::vector<uint32_t> output_element = root_elements(solution->elements, sides);
    const std::vector<uint32_t> back_element = root_elements(solution->elements, back_sides);
    ExportOptions export_options;
    export_options.output =
        radiance ? ExportOptions::Output::kRadiance : ExportOptions::Output::kLighting;
    export_options.exposure = float(settings.exposure);
    export_options.unlit = settings.unlit;
    export_options.untrusted = imported.settings.untrusted;
    export_options.max_bytes = imported.settings.max_bytes;
    const std::string& base_dir = imported.settings.base_dir;
    const bool want_preview = settings.preview || settings.preview_exr;
    Scene preview_scene;  // what the preview draws: the exported triangles, corner values
    std::vector<std::array<Vec3f, 3>> preview_corners;
    std::optional<RefinedMesh> refined_mesh;
    // The leaves the refined mesh shows: the solution's, or their copy split by output
    // refinement.
    std::optional<RadiositySolution> output_leaves;
    std::string export_why;
    // The vertex gathers run inside the export but are reported as their own stage.
    StageReport gather_stage{"gather", false, 0.0,
                             "the vertex values are L2-fitted to the leaves (vertex_values: fit)"};
    if (settings.mesh == BakeSettings::Mesh::kRefined) {
        Expected<RefinedMesh> refined =
            build_refined_mesh(scene, *solution, output_element, back_element);
        if (!refined) return refined.status();
        if (cancelled()) return kCancelledStatus;
        if (gather_values) {
            const auto gather_start = Clock::now();
            std::optional<Clock::time_point> deadline;
            if (settings.max_seconds > 0.0)
                deadline = solve_start + std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(settings.max_seconds));
            // Gathers, then output refinement (output_refinement.h) of a copy of the leaves and
            // the new vertices' gathers, pass after pass; a pass cut short keeps the last mesh
            // fully gathered. The gather itself reads the solution, which stays as solved.
            OutputRefinementSettings refinement;
            if (!settings.output_refinement) refinement.passes = 0;
            const FinalGather gather(
                solver, *solution, visibility->get(), &*sky,
                vertex_gather_settings(settings.vertex_rays, solution->links.get()));
            output_leaves = RadiositySolution{solution->elements, solution->radiosity,
                                              solution->irradiance, {}, nullptr};
            RadiositySolution& output = *output_leaves;
            VertexValueCache cache;
            VertexGatherStats gathered;
            // The last mesh whose every vertex was gathered, and the leaves it shows.
            std::optional<RefinedMesh> done;
            std::optional<RadiositySolution> done_leaves;
            size_t output_splits = 0, pending_splits = 0, output_candidates = 0;
            GatherEnd end = GatherEnd::kDone;
            // The stage's progress: the first gathers 80% (measured on the main job: 30 s of
            // 38), each refinement pass an equal step of the rest, its centroid gathers the
            // first half of the step.
            const double first = refinement.passes > 0 ? 0.8 : 1.0;
            const double step = (1.0 - first) / std::max(1, refinement.passes);
            for (int pass = 0;; ++pass) {
                VertexGatherStats pass_stats;
                const std::array<double, 2> share =
                    pass == 0 ? std::array{0.0, first}
                              : std::array{first + step * (pass - 0.5), first + step * pass};
                end = gather_vertex_values(output, gather, *refined, engine, &pass_stats,
                                           deadline, refinement.passes > 0 ? &cache : nullptr,
                                           share);
                if (end != GatherEnd::kDone) break;
                gathered.vertices = pass_stats.vertices;
                gathered.gathers += pass_stats.gathers;
                gathered.cached += pass_stats.cached;
                output_splits += pending_splits;
                if (pass == refinement.passes) break;
                // Only a deadline can leave a pass unfinished and call for the leaves before it.
                if (deadline) done_leaves = output;
                const OutputRefinementPass split =
                    refine_for_output(output, *refined, gather, refinement);
                if (engine) engine->report("gather", first + step * (pass + 0.5));
                output_candidates += split.candidates;
                pending_splits = split.split;
                if (split.split == 0 || cancelled()) break;
                done = std::move(*refined);
                Expected<RefinedMesh> again =
                    build_refined_mesh(scene, output, output_element, back_element);
                if (!again) return again.status();
                refined = std::move(again);
            }
            const size_t rays = gather.rays();
            if (end == GatherEnd::kCancelled || cancelled()) return kCancelledStatus;
            if (end == GatherEnd::kOutOfTime && done) {
                // Refinement's gathers ran out of time: the mesh before it is shipped.
                refined = std::move(*done);
                output = std::move(*done_leaves);
                end = GatherEnd::kDone;
                report.warnings.push_back("max_seconds (" + number_text(settings.max_seconds) +
                                          " s) left too little time for output refinement's "
                                          "gathers: the leaves are output as solved");
            }
            report.output_splits = output_splits;
            std::string why;
            if (end == GatherEnd::kOutOfTime) {
                why = "vertex values L2-fitted: the vertex gathers would have ended after "
                      "max_seconds";
                report.warnings.push_back("max_seconds (" + number_text(settings.max_seconds) +
                                          " s) leaves too little time for the vertex gathers "
                                          "(stopped after " +
                                          number_text(seconds_since(gather_start)) +
                                          " s): the vertex values are fitted, not gathered");
            } else {
                report.vertex_rays = rays;
                why = "vertex values gathered at " + std::to_string(gathered.vertices) +
                      " vertices (" + std::to_string(gathered.gathers) + " gathers, " +
                      std::to_string(rays) + " rays, " + std::to_string(gather.senders()) +
                      " senders, " + std::to_string(gather.regathers()) +
                      " near leaves re-gathered, " + number_text(seconds_since(gather_start)) +
                      " s); " +
                      std::to_string(output_splits) + " leaves split where the mesh missed the "
                      "light at their centroid (" + std::to_string(output_candidates) +
                      " checked; " + std::to_string(gathered.cached) +
                      " vertices of the rebuilt mesh kept their values)";
            }
            gather_stage = with_peak_memory(
                {"gather", end == GatherEnd::kDone, seconds_since(gather_start), why});
            begin("export");
        }
        // As in original mode: H and B are >= 0 by definition, so where the L2 fit undershoots
        // beside a sharp change the value is clamped to 0 (and counted).
        for (RefinedObject& object : refined->objects)
            for (std::vector<Vec3f>* field : {&object.irradiance, &object.radiosity})
                for (Vec3f& v : *field)
                    for (int c = 0; c < 3; ++c)
                        if (v[c] < 0.0f) {
                            v[c] = 0.0f;
                            ++report.clamped_vertex_channels;
                        }
        Expected<ExportResult> exported =
            export_refined_glb(*imported.original, scene, *refined, export_options, base_dir);
        if (!exported) return exported.status();
        result.glb = std::move(exported->glb);
        report.warnings.insert(report.warnings.end(), exported->warnings.begin(),
                               exported->warnings.end());
        report.output_triangles = refined->triangle_count();
        export_why = "mesh refined: " + std::to_string(refined->triangle_count()) +
                     " triangles (crack-free: " + std::to_string(refined->balance_splits) +
                     " balance splits, " + std::to_string(refined->anchored_leaves) +
                     " anchored leaves; " + std::to_string(refined->split_vertices) +
                     " vertices split where the light jumps; " +
                     (both_sides ? std::to_string(report.output_back_sides) +
                                       " double-sided triangles output on both sides"
                                 : std::string("one side per input triangle")) +
                     "); " + gather_stage.why;
        if (want_preview) {
            RefinedWorldScene world = refined_world_scene(scene, *refined);
            preview_corners = radiance_corners(world.scene, world.irradiance);
            preview_scene = std::move(world.scene);
        }
        refined_mesh = std::move(*refined);
    } else {
        Expected<std::vector<size_t>> counts = primitive_vertex_counts(*imported.original, scene);
        if (!counts) return counts.status();
        const VertexValues values =
            vertex_values(scene, *solution, output_element, *counts, radiance);
        report.clamped_vertex_channels = values.clamped;
        if (cancelled()) return kCancelledStatus;
        Expected<ExportResult> exported =
            export_baked_glb(*imported.original, scene, values.values, export_options, base_dir);
        if (!exported) return exported.status();
        result.glb = std::move(exported->glb);
        report.warnings.insert(report.warnings.end(), exported->warnings.begin(),
                               exported->warnings.end());
        report.output_triangles = scene.triangle_count();
        export_why = "mesh original: the input topology, vertex values L2-fitted";
        if (want_preview) {
            preview_corners = preview_corner_values(scene, values.values);
            preview_scene = scene;
        }
    }
    if (settings.mesh == BakeSettings::Mesh::kOriginal)
        gather_stage.why = "mesh original: its vertex values are L2-fitted";
    stages.push_back(gather_stage);
    stages.push_back({"export", true, seconds_since(start) - gather_stage.seconds,
                      export_why + "; COLOR_0 (" + (radiance ? "radiance" : "lighting") +
                          ") and _IRRADIANCE"});
    if (cancelled()) return kCancelledStatus;

    // ---- probes
    if (settings.probes.empty()) {
        stages.push_back({"probes", false, 0.0, "no probes"});
    } else {
        begin("probes");
        start = Clock::now();
        // The value at each probe's point, gathered from the solved radiosity (final_gather.h),
        // rather than the constant of the leaf element holding it.
        const FinalGather gather(solver, *solution, visibility->get(), &*sky);
        ProbeResults probed =
            evaluate_probes(solver, hierarchy.tree, *solution, settings.probes, &gather);
        if (cancelled()) return kCancelledStatus;
        result.probe_irradiance = std::move(probed.irradiance);
        report.probe_rays = gather.rays();
        result.unmatched_probes = probed.unmatched;
        if (probed.unmatched > 0)
            report.warnings.push_back(std::to_string(probed.unmatched) + " of " +
                                      std::to_string(settings.probes.size()) +
                                      " probe(s) face no surface; their values are NaN");
        std::string why = std::to_string(settings.probes.size()) + " probe(s), final gather, " +
                          std::to_string(gather.rays()) + " shadow rays";
        if (settings.probes_on_output && refined_mesh) {
            result.probe_irradiance_output =
                evaluate_probes_on_refined_mesh(solver, hierarchy.tree,
                                                output_leaves ? *output_leaves : *solution,
                                                *refined_mesh, settings.probes,
                                                other_sides(hierarchy.two_sided))
                    .irradiance;
            why += "; also read off the output mesh";
        }
        stages.push_back({"probes", true, seconds_since(start), why});
    }

    // ---- preview
    if (!want_preview) {
        stages.push_back({"preview", false, 0.0, "no preview asked for"});
    } else {
        begin("preview");
        start = Clock::now();
        BakePreviewOptions preview_options;
        preview_options.exposure = float(settings.exposure);
        preview_options.width = settings.preview_width;
        preview_options.height = settings.preview_height;
        Expected<BakePreview> preview =
            render_bake_preview(preview_scene, preview_corners, preview_options);
        if (!preview) return preview.status();
        if (settings.preview) result.preview_png = encode_png(preview->image);
        if (settings.preview_exr) {
            Expected<std::vector<uint8_t>> exr = encode_bake_preview_exr(*preview);
            if (!exr) return exr.status();
            result.preview_exr = std::move(*exr);
        }
        stages.push_back({"preview", true, seconds_since(start),
                          std::string("preview: ") +
                              (scene.camera ? "the glTF camera" : "automatic view") + ", " +
                              std::to_string(preview_options.width) + " x " +
                              std::to_string(preview_options.height)});
    }
    if (cancelled()) return kCancelledStatus;

    if (report.clamped_vertex_channels > 0)
        report.warnings.push_back(std::to_string(report.clamped_vertex_channels) +
                                  " vertex value channel(s) undershot 0 in the least-squares fit "
                                  "next to a sharp change of light; clamped to 0");
    report.links = stats.links;
    report.elements = stats.elements;
    report.sweeps = stats.sweeps;
    report.refine_rounds = stats.refine_rounds;
    report.shadow_rays = stats.shadow_rays;
    report.ambient_corrections = stats.ambient_corrections;
    report.direct_rays = stats.direct_rays;
    report.enclosed_elements = stats.enclosed_elements;
    report.final_change = stats.final_change;
    report.normalisation_min = stats.normalisation_min;
    report.normalisation_max = stats.normalisation_max;
    report.error_estimate = stats.error_estimate;
    report.error_estimate_max = stats.error_estimate_max;
    report.cut_short = stats.cut_short;
    report.peak_rss_mb = peak_rss_mb();
    report.seconds = imported.seconds + hierarchy.info.load_seconds +
                     hierarchy.info.build_seconds + seconds_since(total_start);
    result.output_side = std::move(sides);
    result.output_back_side = std::move(back_sides);
    begin("done");
    return result;
}

}  // namespace

size_t link_count(const RelightLinks& links) {
    return links.links ? link_count(*links.links) : 0;
}

Expected<BakeResult> bake(const ImportedScene& scene, const Hierarchy& hierarchy,
                          const Lighting& lighting, const BakeSettings& settings,
                          BakeProgress* progress, Relight* relight) {
    try {
        if (Status s = settings.validate(); !s) return s;
        if (hierarchy.two_sided.twin.size() != scene.scene.triangle_count())
            return Status(StatusCode::kInvalidInput,
                          "bake: the hierarchy was prepared from another scene");
        if (progress && progress->cancelled()) return kCancelledStatus;
        auto run = [&] {
            return bake_stages(scene, hierarchy, lighting, settings, progress, relight);
        };
        if (settings.threads == 0) return run();
        // One arena per bake, not a process-wide limit: bakes side by side each get their own.
        tbb::task_arena arena(int(settings.threads));
        return arena.execute(run);
    } catch (const std::bad_alloc&) {
        return Status(StatusCode::kTooLarge, "out of memory during the bake");
    } catch (const std::exception& e) {
        return Status(StatusCode::kInternal, std::string("bake: ") + e.what());
    }
}

}  // namespace clusterbake
