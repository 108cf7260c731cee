// clusterbake bake: import a scene, build (or load) its cluster hierarchy, solve the radiosity
// with Embree shadow rays, and write the input glTF back as a GLB with the light per vertex
// (gltf_export.h, `original` mesh mode), optionally with a JSON report of every stage.

#include <algorithm>
#include <array>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "scene_options.h"
#include "clusterbake/bake_preview.h"
#include "clusterbake/cluster_build.h"
#include "clusterbake/cluster_cache.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/gltf_export.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/log.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/two_sided.h"

namespace clusterbake::cli {
namespace {

constexpr std::string_view kUsage =
    "usage: clusterbake bake SCENE -o OUT.glb [--eps X] [--oracle error|bf] [--no-sharp]\n"
    "                        [--mesh refined|original] [--output lighting|radiance]\n"
    "                        [--emission NAME=R,G,B]... [--emission-scale R,G,B]\n"
    "                        [--sky R,G,B] [--sky-exr FILE] [--exposure X] [--threads N]\n"
    "                        [--max-seconds S] [--cache-dir DIR] [--report R.json]\n"
    "                        [--preview P.png] [--preview-exr P.exr]\n"
    "                        [--probes IN.csv --probes-out OUT.csv] [--quiet]\n"
    "  SCENE             .glb, or .gltf (data URIs or files beside it)\n"
    "  -o OUT.glb        the input with COLOR_0 and _IRRADIANCE per vertex (always a GLB)\n"
    "  --eps             refinement threshold in (0, 1], relative to the largest radiosity\n"
    "                    (default 0.002; smaller is finer and slower)\n"
    "  --oracle          which links to refine: error = where the bounds on a link's transport\n"
    "                    are too far apart (default), bf = BF refinement (for comparison)\n"
    "  --no-sharp        do not resolve sharp changes of light (a lamp hanging just below a\n"
    "                    ceiling), for comparison: proportional energy normalisation, and no\n"
    "                    element split below the minimum area (by default they split up to 2\n"
    "                    more times there, radiosity.h); --sharp, the default, is accepted\n"
    "  --mesh            refined = the solver's elements become the triangles, crack-free\n"
    "                    (default); original = the input topology, vertex values L2-fitted\n"
    "  --output          what COLOR_0 shows: lighting = H / pi (default; baseColor x COLOR_0 is\n"
    "                    the reflected radiance), radiance = B / pi (the final look)\n"
    "  --emission        set the emitted radiance Le (glTF nits, linear RGB) of every material\n"
    "                    named NAME; repeatable\n"
    "  --emission-scale  multiply every material's emission per channel (after --emission)\n"
    "  --sky             a constant sky radiance R,G,B (nits) arriving from every direction\n"
    "                    that no geometry blocks\n"
    "  --sky-exr         an equirectangular OpenEXR sky map (+Y up; row 0 = zenith; the left\n"
    "                    edge looks along -Z); with --sky, the map is multiplied by R,G,B\n"
    "  --exposure        multiplier on COLOR_0 before clamping to [0, 1] (default 1)\n"
    "  --threads         worker threads (default: all)\n"
    "  --max-seconds     an anytime bake: stop refining after S seconds of solving, finish the\n"
    "                    solve and write the result (the report says it was cut short)\n"
    "  --cache-dir       reuse/store the hierarchy in DIR (keyed by geometry); default: no cache\n"
    "  --report          write a JSON report of the stages and the solve to R.json\n"
    "  --preview         render the baked scene (reflectance x H / pi + Le, x --exposure,\n"
    "                    clamped, sRGB) from the glTF camera or an automatic view to P.png\n"
    "  --preview-exr     the same view as linear radiance (no exposure, unclamped) to P.exr\n"
    "  --probes          probes, one x,y,z,nx,ny,nz line each (world space; # comments); with\n"
    "  --probes-out      one Hr,Hg,Hb line per probe: the solved irradiance at the nearest\n"
    "                    surface point whose normal faces the probe's (nan,nan,nan: none),\n"
    "                    gathered at that point from the solved radiosity\n"
    "  --quiet           no progress, warnings or summary on stderr\n";

struct Options {
    std::string scene;
    std::string output_path;
    double eps = RadiositySettings{}.eps;
    RadiositySettings::Oracle oracle = RadiositySettings::Oracle::kError;
    bool sharp = true;  // --no-sharp: RadiositySettings::ignore_sharp_changes
    std::string mesh = "refined";
    double max_seconds = 0.0;
    ExportOptions::Output output = ExportOptions::Output::kLighting;
    SceneOptions scene_options;
    double exposure = 1.0;
    unsigned threads = 0;
    std::string cache_dir;
    std::string report;
    std::string preview, preview_exr;  // PNG, EXR; either, both or neither
    std::string probes, probes_out;  // both or neither
    bool quiet = false;
};

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Expected<Options> parse(Args& args) {
    Options o;
    while (!args.done()) {
        const std::string arg = args.next();
        Status option_error;
        if (parse_scene_option(arg, args, o.scene_options, option_error)) {
            if (!option_error) return option_error;
        } else if (arg == "--quiet") {
            o.quiet = true;
        } else if (arg == "--sharp" || arg == "--no-sharp") {
            o.sharp = arg == "--sharp";
        } else if (arg == "--preview" || arg == "--preview-exr") {
            Expected<std::string> v = args.value_of(arg);
            if (!v) return v.status();
            (arg == "--preview" ? o.preview : o.preview_exr) = *v;
        } else if (arg == "-o" || arg == "--eps" || arg == "--output" || arg == "--exposure" ||
                   arg == "--oracle" || arg == "--mesh" || arg == "--max-seconds" || arg == "--threads" ||
                   arg == "--cache-dir" || arg == "--report" || arg == "--probes" ||
                   arg == "--probes-out") {
            Expected<std::string> v = args.value_of(arg);
            if (!v) return v.status();
            if (arg == "-o") o.output_path = *v;
            if (arg == "--cache-dir") o.cache_dir = *v;
            if (arg == "--report") o.report = *v;
            if (arg == "--probes") o.probes = *v;
            if (arg == "--probes-out") o.probes_out = *v;
            constexpr bool kOpen = true;  // parse_number's lo_open: the lower bound excluded
            Status parsed;
            if (arg == "--eps") parsed = assign(parse_number(*v, arg, 0.0, 1.0, kOpen), o.eps);
            if (arg == "--exposure")
                parsed = assign(parse_number(*v, arg, 0.0, 1e30, kOpen), o.exposure);
            if (arg == "--threads") parsed = assign(parse_threads(*v), o.threads);
            if (arg == "--max-seconds")
                parsed = assign(parse_number(*v, arg, 0.0, 1e9, kOpen), o.max_seconds);
            if (!parsed) return parsed;
            if (arg == "--oracle") {
                if (*v == "error") {
                    o.oracle = RadiositySettings::Oracle::kError;
                } else if (*v == "bf") {
                    o.oracle = RadiositySettings::Oracle::kBf;
                } else {
                    return Status(StatusCode::kInvalidInput,
                                  "--oracle: expected error or bf, got '" + *v + "'");
                }
            }
            if (arg == "--mesh") {
                if (*v != "refined" && *v != "original")
                    return Status(StatusCode::kInvalidInput,
                                  "--mesh: expected refined or original, got '" + *v + "'");
                o.mesh = *v;
            }
            if (arg == "--output") {
                if (*v == "lighting") {
                    o.output = ExportOptions::Output::kLighting;
                } else if (*v == "radiance") {
                    o.output = ExportOptions::Output::kRadiance;
                } else {
                    return Status(StatusCode::kInvalidInput,
                                  "--output: expected lighting or radiance, got '" + *v + "'");
                }
            }
        } else if (Status s = accept_scene_argument(arg, o.scene); !s) {
            return s;
        }
    }
    if (o.scene.empty()) return Status(StatusCode::kInvalidInput, "no SCENE given");
    if (o.output_path.empty()) return Status(StatusCode::kInvalidInput, "no -o OUT.glb given");
    if (o.probes.empty() != o.probes_out.empty())
        return Status(StatusCode::kInvalidInput, "--probes and --probes-out go together");
    return o;
}



Expected<std::vector<uint8_t>> read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Status(StatusCode::kIoError, path + ": cannot open");
    std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in),
                               std::istreambuf_iterator<char>()};
    if (in.bad()) return Status(StatusCode::kIoError, path + ": read error");
    return bytes;
}

struct Stage {
    std::string name;
    bool ran = false;
    double seconds = 0.0;
    std::string why;
};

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
    constexpr float kInvPi = 0.318309886f;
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
    constexpr float kInvPi = 0.318309886f;
    std::vector<std::array<Vec3f, 3>> corners(scene.triangle_count());
    for (size_t t = 0; t < corners.size(); ++t) {
        const Material& m = scene.materials[scene.material[t]];
        for (int k = 0; k < 3; ++k)
            corners[t][k] = m.reflectance * max(h[t][k], Vec3f{}) * kInvPi + m.emission;
    }
    return corners;
}

// The files this run wrote (the GLB is written atomically, so it exists only once complete); an
// interrupted or failed run removes them, and never touches a file it did not write.
struct Written {
    std::vector<std::string> paths;
    void remove_all() {
        std::error_code ec;
        for (const std::string& p : paths) std::filesystem::remove(p, ec);
        paths.clear();
    }
};

}  // namespace

int run_bake(Args& args) {
    for (const std::string_view a : {"--help", "-h"})
        if (args.contains(a)) return print_usage(kUsage);
    Expected<Options> parsed = parse(args);
    if (!parsed) return usage_error(parsed.status().message(), kUsage);
    const Options& o = *parsed;
    if (o.quiet) set_log_level(LogLevel::kError);
    // Probes are read first, so that a bad file fails in milliseconds rather than after a solve.
    Expected<std::vector<Probe>> probes =
        o.probes.empty() ? std::vector<Probe>{} : read_probes_file(o.probes);
    if (!probes) return fail(probes.status());
    const auto total_start = std::chrono::steady_clock::now();
    ProgressBar bar(!o.quiet);
    install_sigint_handler(bar.progress());
    Written written;
    // Every exit after a stage may have been interrupted: a cancelled run leaves no output.
    auto cancelled = [&] {
        if (!bar.progress().cancelled()) return false;
        bar.finish();
        written.remove_all();
        std::fprintf(stderr, "clusterbake: interrupted; no output written\n");
        return true;
    };
    auto failed = [&](const Status& s) {
        bar.finish();
        if (s.code() == StatusCode::kCancelled || bar.progress().cancelled()) {
            written.remove_all();
            std::fprintf(stderr, "clusterbake: interrupted; no output written\n");
            return kExitCancelled;
        }
        return fail(s);
    };
    std::vector<Stage> stages;
    std::vector<std::string> warnings;

    // ---- import
    auto start = std::chrono::steady_clock::now();
    bar.progress().report("import", 0.0);
    Expected<ImportResult> imported = import_gltf_file(o.scene);
    if (!imported) return failed(imported.status());
    bar.progress().report("import", 1.0);
    stages.push_back({"import", true, seconds_since(start), "always: the scene to bake"});
    if (cancelled()) return kExitCancelled;
    Scene& scene = imported->scene;
    warnings = imported->warnings;
    if (scene.triangle_count() == 0)
        return failed(Status(StatusCode::kInvalidInput,
                             o.scene + ": no triangles left to bake (" +
                                 std::to_string(imported->dropped_triangles) + " dropped)"));
    Expected<SceneLight> light = apply_scene_options(scene, o.scene, o.scene_options);
    if (!light) return failed(light.status());
    if (Status s = check_scene_has_light(scene, light->sky, o.scene); !s) return failed(s);

    // ---- two-sided: the solver is one-sided, so double-sided triangles get twins
    start = std::chrono::steady_clock::now();
    const TwoSidedScene two_sided = make_two_sided_scene(scene);
    const Scene& solver_scene = two_sided.scene;
    if (two_sided.twins() > 0)
        stages.push_back({"two_sided", true, seconds_since(start),
                          std::to_string(two_sided.twins()) +
                              " triangle(s) of doubleSided materials: one twin each, facing the "
                              "other way"});
    else
        stages.push_back({"two_sided", false, 0.0, "no doubleSided material"});

    // ---- hierarchy: load or build
    BuildSettings build_settings;
    build_settings.threads = o.threads;
    ClusterTree tree;
    start = std::chrono::steady_clock::now();
    if (!o.cache_dir.empty()) {
        Expected<ClusterCache::Result> cached =
            ClusterCache(o.cache_dir).get_or_build(solver_scene, build_settings, &bar.progress());
        if (!cached) return failed(cached.status());
        tree = std::move(cached->tree);
        warnings.insert(warnings.end(), cached->warnings.begin(), cached->warnings.end());
        if (cached->hit) {
            stages.push_back({"load", true, cached->load_seconds, "cache hit: " + cached->path});
            stages.push_back({"build", false, 0.0, "cache hit: loaded from " + cached->path});
        } else {
            stages.push_back({"load", false, 0.0, "cache miss: no valid " + cached->path});
            stages.push_back({"build", true, cached->build_seconds,
                              "cache miss: built and stored as " + cached->path});
        }
    } else {
        Expected<ClusterTree> built =
            build_cluster_tree(solver_scene, build_settings, &bar.progress());
        if (!built) return failed(built.status());
        tree = std::move(*built);
        stages.push_back({"load", false, 0.0, "no --cache-dir"});
        stages.push_back({"build", true, seconds_since(start), "no --cache-dir: built"});
    }
    if (cancelled()) return kExitCancelled;

    // ---- visibility
    start = std::chrono::steady_clock::now();
    Expected<std::unique_ptr<EmbreeVisibility>> visibility =
        EmbreeVisibility::create(solver_scene);
    if (!visibility) return failed(visibility.status());
    stages.push_back({"visibility", true, seconds_since(start),
                      "shadow rays for the solver's links (Embree scene)"});
    if (cancelled()) return kExitCancelled;

    // ---- solve
    RadiositySettings solve_settings;
    solve_settings.eps = o.eps;
    solve_settings.oracle = o.oracle;
    if (!o.sharp) solve_settings.ignore_sharp_changes();
    solve_settings.max_seconds = o.max_seconds;
    solve_settings.sky = &light->sky;
    solve_settings.visibility = visibility->get();
    start = std::chrono::steady_clock::now();
    bar.progress().report("solve", 0.0);
    Expected<RadiositySolution> solution =
        solve_radiosity(solver_scene, tree, solve_settings, &bar.progress());
    if (!solution) return failed(solution.status());
    if (Status s = (*visibility)->status(); !s) return failed(s);
    bar.progress().report("solve", 1.0);
    char eps_text[32];
    std::snprintf(eps_text, sizeof eps_text, "%g", o.eps);
    const RadiosityStats& stats = solution->stats;
    stages.push_back({"solve", true, seconds_since(start),
                      std::string("always: hierarchical radiosity, eps ") + eps_text +
                          (o.oracle == RadiositySettings::Oracle::kBf ? ", BF oracle"
                                                                      : ", error-driven oracle") +
                          (o.sharp ? ", sharp changes resolved"
                                   : ", sharp changes not resolved (--no-sharp)") +
                          (stats.cut_short ? "; cut short by --max-seconds" : "")});
    {
        std::string why;
        if (!solver_scene.lights.empty())
            why += std::to_string(solver_scene.lights.size()) + " punctual light(s)";
        if (light->sky.emits()) why += std::string(why.empty() ? "" : " and ") + "a sky";
        stages.push_back({"direct_light", !why.empty(), 0.0,
                          why.empty() ? "no punctual light, no sky: only escape rays for the "
                                        "energy normalisation"
                                      : why + ": " + std::to_string(stats.direct_rays) +
                                            " rays, part of the solve"});
    }
    if (cancelled()) return kExitCancelled;

    // ---- export
    start = std::chrono::steady_clock::now();
    bar.progress().report("export", 0.0);
    Expected<std::vector<uint8_t>> original = read_file(o.scene);
    if (!original) return failed(original.status());
    const bool radiance = o.output == ExportOptions::Output::kRadiance;
    const std::vector<uint32_t> sides = output_sides(two_sided, solution->triangle_irradiances());
    const std::vector<uint32_t> output_element = root_elements(solution->elements, sides);
    ExportOptions export_options;
    export_options.output = o.output;
    export_options.exposure = float(o.exposure);
    const bool refined_mode = o.mesh == "refined";
    // What the preview draws: the exported triangles with their corner values.
    Scene preview_scene;
    std::vector<std::array<Vec3f, 3>> preview_corners;
    size_t clamped = 0;
    std::string export_why;
    if (refined_mode) {
        Expected<RefinedMesh> refined = build_refined_mesh(scene, *solution, output_element);
        if (!refined) return failed(refined.status());
        // As in original mode: H and B are >= 0 by definition, so where the L2 fit undershoots
        // beside a sharp change the value is clamped to 0 (and counted).
        for (RefinedObject& object : refined->objects)
            for (std::vector<Vec3f>* field : {&object.irradiance, &object.radiosity})
                for (Vec3f& v : *field)
                    for (int c = 0; c < 3; ++c)
                        if (v[c] < 0.0f) {
                            v[c] = 0.0f;
                            ++clamped;
                        }
        if (Status s = write_refined_glb(o.scene, o.output_path, scene, *refined, export_options);
            !s)
            return failed(s);
        export_why = "--mesh refined: " + std::to_string(refined->triangle_count()) +
                     " triangles (crack-free: " + std::to_string(refined->balance_splits) +
                     " balance splits, " + std::to_string(refined->anchored_leaves) +
                     " anchored leaves; " + std::to_string(refined->split_vertices) +
                     " vertices split where the light jumps)";
        if (!o.preview.empty() || !o.preview_exr.empty()) {
            RefinedWorldScene world = refined_world_scene(scene, *refined);
            preview_corners = radiance_corners(world.scene, world.irradiance);
            preview_scene = std::move(world.scene);
        }
    } else {
        Expected<std::vector<size_t>> counts = primitive_vertex_counts(*original, scene);
        if (!counts) return failed(counts.status());
        const VertexValues values =
            vertex_values(scene, *solution, output_element, *counts, radiance);
        clamped = values.clamped;
        if (Status s =
                write_baked_glb(o.scene, o.output_path, scene, values.values, export_options);
            !s)
            return failed(s);
        export_why = "--mesh original: the input topology, vertex values L2-fitted";
        if (!o.preview.empty() || !o.preview_exr.empty()) {
            preview_corners = preview_corner_values(scene, values.values);
            preview_scene = scene;
        }
    }
    written.paths.push_back(o.output_path);
    bar.progress().report("export", 1.0);
    stages.push_back({"export", true, seconds_since(start),
                      export_why + "; COLOR_0 (" + (radiance ? "radiance" : "lighting") +
                          ") and _IRRADIANCE"});
    if (cancelled()) return kExitCancelled;

    // ---- probes
    if (o.probes.empty()) {
        stages.push_back({"probes", false, 0.0, "no --probes"});
    } else {
        start = std::chrono::steady_clock::now();
        // The value at each probe's point, gathered from the solved radiosity (final_gather.h),
        // rather than the constant of the leaf element holding it.
        const FinalGather gather(solver_scene, *solution, visibility->get(), &light->sky);
        const ProbeResults probed =
            evaluate_probes(solver_scene, tree, *solution, *probes, &gather);
        if (Status s = write_probe_values(o.probes_out, probed.irradiance); !s) return failed(s);
        written.paths.push_back(o.probes_out);
        if (probed.unmatched > 0)
            warnings.push_back(std::to_string(probed.unmatched) + " of " +
                               std::to_string(probes->size()) + " probe(s) in " + o.probes +
                               " face no surface; written as nan,nan,nan");
        stages.push_back({"probes", true, seconds_since(start),
                          "--probes: " + std::to_string(probes->size()) + " probe(s) from " +
                              o.probes + " -> " + o.probes_out + ", final gather, " +
                              std::to_string(gather.rays()) + " shadow rays"});
        if (cancelled()) return kExitCancelled;
    }

    // ---- preview
    if (o.preview.empty() && o.preview_exr.empty()) {
        stages.push_back({"preview", false, 0.0, "no --preview or --preview-exr"});
    } else {
        start = std::chrono::steady_clock::now();
        bar.progress().report("preview", 0.0);
        BakePreviewOptions preview_options;
        preview_options.exposure = float(o.exposure);
        if (Status s = write_bake_preview(preview_scene, preview_corners, preview_options,
                                          o.preview, o.preview_exr);
            !s) {
            // The PNG may exist when only the EXR failed; a failed run leaves no output.
            if (!o.preview.empty()) written.paths.push_back(o.preview);
            written.remove_all();
            return failed(s);
        }
        std::string why = std::string("--preview: ") +
                          (scene.camera ? "the glTF camera" : "automatic view") + ", " +
                          std::to_string(preview_options.width) + " x " +
                          std::to_string(preview_options.height) + " ->";
        for (const std::string* p : {&o.preview, &o.preview_exr}) {
            if (p->empty()) continue;
            written.paths.push_back(*p);
            why += " " + *p;
        }
        bar.progress().report("preview", 1.0);
        stages.push_back({"preview", true, seconds_since(start), why});
        if (cancelled()) return kExitCancelled;
    }
    bar.finish();
    if (clamped > 0)
        warnings.push_back(std::to_string(clamped) +
                           " vertex value channel(s) undershot 0 in the least-squares fit next "
                           "to a sharp change of light; clamped to 0");
    if (!o.quiet)
        for (const std::string& w : warnings) log_warning(w);

    const double total_seconds = seconds_since(total_start);
    const double rss = peak_rss_mb();
    if (!o.report.empty()) {
        nlohmann::json report;
        report["scene"] = o.scene;
        report["output_file"] = o.output_path;
        report["triangles"] = scene.triangle_count();
        report["dropped_triangles"] = imported->dropped_triangles;
        nlohmann::json stage_list = nlohmann::json::array();
        for (const Stage& s : stages)
            stage_list.push_back(
                {{"name", s.name}, {"ran", s.ran}, {"seconds", s.seconds}, {"why", s.why}});
        report["stages"] = stage_list;
        report["links"] = stats.links;
        report["elements"] = stats.elements;
        report["sweeps"] = stats.sweeps;
        report["refine_rounds"] = stats.refine_rounds;
        report["shadow_rays"] = stats.shadow_rays;
        report["final_change"] = stats.final_change;
        report["ambient_corrections"] = stats.ambient_corrections;
        report["direct_rays"] = stats.direct_rays;
        report["enclosed_elements"] = stats.enclosed_elements;
        report["normalisation"] = {{"min", stats.normalisation_min},
                                   {"max", stats.normalisation_max}};
        report["error_estimate"] = stats.error_estimate;
        report["error_estimate_max"] = stats.error_estimate_max;
        report["cut_short"] = stats.cut_short;
        report["max_seconds"] = o.max_seconds;
        report["oracle"] = o.oracle == RadiositySettings::Oracle::kBf ? "bf" : "error";
        report["mesh"] = o.mesh;
        report["sharp"] = o.sharp;
        report["double_sided_twins"] = two_sided.twins();
        report["punctual_lights"] = solver_scene.lights.size();
        report["sky"] = light->sky.kind() == Sky::Kind::kNone       ? "none"
                        : light->sky.kind() == Sky::Kind::kConstant ? "constant"
                                                                    : "map";
        report["peak_rss_mb"] = rss;
        report["eps"] = o.eps;
        report["output"] = radiance ? "radiance" : "lighting";
        report["exposure"] = o.exposure;
        report["clamped_vertex_channels"] = clamped;
        report["seconds"] = total_seconds;
        report["warnings"] = warnings;
        std::ofstream out(o.report, std::ios::binary | std::ios::trunc);
        if (out) written.paths.push_back(o.report);
        out << report.dump(2) << '\n';
        out.close();
        if (!out) {
            written.remove_all();
            return fail(Status(StatusCode::kIoError, o.report + ": cannot write the report"));
        }
        if (cancelled()) return kExitCancelled;
    }
    if (!o.quiet)
        std::fprintf(stderr,
                     "clusterbake: baked %zu triangles in %.2f s: %zu links, %zu elements, "
                     "%zu sweeps, %zu shadow rays, final change %.2g, peak RSS %.0f MB -> %s\n",
                     scene.triangle_count(), total_seconds, stats.links, stats.elements,
                     stats.sweeps, stats.shadow_rays, stats.final_change, rss,
                     o.output_path.c_str());
    return kExitOk;
}

}  // namespace clusterbake::cli
