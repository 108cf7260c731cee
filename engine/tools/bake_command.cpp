// clusterbake bake: flags -> BakeSettings and Lighting -> the bake API (clusterbake.h) -> files:
// the input glTF back as a GLB with the light per vertex, and optionally the JSON report, the
// preview and the probe values.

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
#include "clusterbake/clusterbake.h"
#include "clusterbake/gltf_export.h"
#include "clusterbake/log.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"

namespace clusterbake::cli {
namespace {

constexpr std::string_view kUsage =
    "usage: clusterbake bake SCENE -o OUT.glb [--eps X] [--oracle error|bf] [--no-sharp]\n"
    "                        [--mesh refined|original] [--vertex-values gather|fit]\n"
    "                        [--vertex-rays N] [--no-output-refinement]\n"
    "                        [--double-sided both|brighter]\n"
    "                        [--output lighting|radiance]\n"
    "                        [--emission NAME=R,G,B]... [--emission-scale R,G,B]\n"
    "                        [--sky R,G,B] [--sky-exr FILE] [--exposure X] [--threads N]\n"
    "                        [--max-seconds S] [--cache-dir DIR] [--report R.json]\n"
    "                        [--preview P.png] [--preview-exr P.exr]\n"
    "                        [--probes IN.csv --probes-out OUT.csv] [--allow-external-uris]\n"
    "                        [--quiet]\n"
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
    "  --vertex-values   the refined mesh's vertex values: gather = gathered at each vertex\n"
    "                    from the solved radiosity (default), fit = the L2 fit of the leaf\n"
    "                    elements' averages (for comparison)\n"
    "  --vertex-rays     shadow rays per vertex gather, [1, 65536] (default 512)\n"
    "  --no-output-refinement  keep the solver's leaves as the output triangles; by default,\n"
    "                    with gathered vertex values, a leaf whose light inside is far from\n"
    "                    what its corners interpolate (gathered at its centroid) is split\n"
    "                    once and its new vertices gathered (output_refinement.h)\n"
    "  --double-sided    a doubleSided material's surfaces: both = each side carries its own\n"
    "                    light, as two oppositely wound copies with the material made\n"
    "                    single-sided (default; refined mesh); brighter = one copy, with the\n"
    "                    side that receives more light, shown on both sides\n"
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
    "  --max-seconds     an anytime bake: end within S seconds from the solve's start, plus the\n"
    "                    export; refinement stops early enough to finish the solve (half of S\n"
    "                    when vertex values are gathered), and gathers that would not end in\n"
    "                    time give way to fitted values (the report says what was cut short)\n"
    "  --cache-dir       reuse/store the hierarchy in DIR (keyed by geometry); default: no cache\n"
    "  --report          write a JSON report of the stages and the solve to R.json\n"
    "  --preview         render the baked scene (reflectance x H / pi + Le, x --exposure,\n"
    "                    clamped, sRGB) from the glTF camera or an automatic view to P.png\n"
    "  --preview-exr     the same view as linear radiance (no exposure, unclamped) to P.exr\n"
    "  --probes          probes, one x,y,z,nx,ny,nz line each (world space; # comments); with\n"
    "  --probes-out      one Hr,Hg,Hb line per probe: the solved irradiance at the nearest\n"
    "                    surface point whose normal faces the probe's (nan,nan,nan: none),\n"
    "                    gathered at that point from the solved radiosity\n"
    "  --allow-external-uris  let a .gltf's relative URIs reach files outside its folder\n"
    "                    (absolute paths and file: URIs are always refused)\n"
    "  --quiet           no progress, warnings or summary on stderr\n";

struct Options {
    std::string scene;
    std::string output_path;
    double eps = RadiositySettings{}.eps;
    RadiositySettings::Oracle oracle = RadiositySettings::Oracle::kError;
    bool sharp = true;  // --no-sharp: RadiositySettings::ignore_sharp_changes
    bool output_refinement = true;  // --no-output-refinement
    BakeSettings::DoubleSided double_sided = BakeSettings::DoubleSided::kBoth;
    std::string mesh = "refined";
    BakeSettings::VertexValues vertex_values = BakeSettings::VertexValues::kGather;
    int vertex_rays = BakeSettings{}.vertex_rays;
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
    bool allow_external_uris = false;
};

Expected<Options> parse(Args& args) {
    Options o;
    while (!args.done()) {
        const std::string arg = args.next();
        Status option_error;
        if (parse_scene_option(arg, args, o.scene_options, option_error)) {
            if (!option_error) return option_error;
        } else if (arg == "--quiet") {
            o.quiet = true;
        } else if (arg == "--allow-external-uris") {
            o.allow_external_uris = true;
        } else if (arg == "--sharp" || arg == "--no-sharp") {
            o.sharp = arg == "--sharp";
        } else if (arg == "--no-output-refinement") {
            o.output_refinement = false;
        } else if (arg == "--preview" || arg == "--preview-exr") {
            Expected<std::string> v = args.value_of(arg);
            if (!v) return v.status();
            (arg == "--preview" ? o.preview : o.preview_exr) = *v;
        } else if (arg == "-o" || arg == "--eps" || arg == "--output" || arg == "--exposure" ||
                   arg == "--oracle" || arg == "--mesh" || arg == "--vertex-values" ||
                   arg == "--double-sided" ||
                   arg == "--vertex-rays" || arg == "--max-seconds" || arg == "--threads" ||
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
            if (arg == "--vertex-rays") {
                double rays = 0.0;
                parsed = assign(parse_number(*v, arg, 1.0, 65536.0, false), rays);
                if (parsed && rays != std::floor(rays))
                    parsed = Status(StatusCode::kInvalidInput,
                                    "--vertex-rays: expected a whole number, got '" + *v + "'");
                o.vertex_rays = int(rays);
            }
            if (!parsed) return parsed;
            if (arg == "--vertex-values") {
                if (*v != "gather" && *v != "fit")
                    return Status(StatusCode::kInvalidInput,
                                  "--vertex-values: expected gather or fit, got '" + *v + "'");
                o.vertex_values = *v == "gather" ? BakeSettings::VertexValues::kGather
                                                 : BakeSettings::VertexValues::kFit;
            }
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
            if (arg == "--double-sided") {
                if (*v != "both" && *v != "brighter")
                    return Status(StatusCode::kInvalidInput,
                                  "--double-sided: expected both or brighter, got '" + *v + "'");
                o.double_sided = *v == "both" ? BakeSettings::DoubleSided::kBoth
                                              : BakeSettings::DoubleSided::kBrighter;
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



// The files this run wrote (each written atomically, so it exists only once complete); an
// interrupted or failed run removes them, and never touches a file it did not write.
struct Written {
    std::vector<std::string> paths;
    void remove_all() {
        std::error_code ec;
        for (const std::string& p : paths) std::filesystem::remove(p, ec);
        paths.clear();
    }
};

// Every output path is checked before any work: its directory exists, and it is not the input
// (a bake must never overwrite the scene it reads).
Status check_output_paths(const Options& o) {
    namespace fs = std::filesystem;
    std::vector<std::pair<std::string, std::string>> outputs = {{"-o", o.output_path}};
    if (!o.report.empty()) outputs.push_back({"--report", o.report});
    if (!o.preview.empty()) outputs.push_back({"--preview", o.preview});
    if (!o.preview_exr.empty()) outputs.push_back({"--preview-exr", o.preview_exr});
    if (!o.probes_out.empty()) outputs.push_back({"--probes-out", o.probes_out});
    std::error_code ec;
    for (size_t i = 0; i < outputs.size(); ++i) {
        const auto& [flag, path] = outputs[i];
        if (fs::exists(path, ec) && fs::equivalent(path, o.scene, ec))
            return Status(StatusCode::kInvalidInput,
                          flag + " " + path + ": is the input scene; choose another output path");
        const fs::path dir = fs::path(path).parent_path();
        if (!dir.empty() && !fs::is_directory(dir, ec))
            return Status(StatusCode::kInvalidInput,
                          flag + " " + path + ": directory " + dir.string() + " does not exist");
        for (size_t j = 0; j < i; ++j)
            if (outputs[j].second == path)
                return Status(StatusCode::kInvalidInput, flag + " " + path + ": also given to " +
                                                             outputs[j].first);
    }
    return Status::ok();
}

BakeSettings bake_settings_of(const Options& o, std::vector<Probe> probes) {
    BakeSettings s;
    s.eps = o.eps;
    s.oracle = o.oracle == RadiositySettings::Oracle::kBf ? BakeSettings::Oracle::kBf
                                                          : BakeSettings::Oracle::kError;
    s.sharp = o.sharp;
    s.output_refinement = o.output_refinement;
    s.double_sided = o.double_sided;
    s.mesh = o.mesh == "refined" ? BakeSettings::Mesh::kRefined : BakeSettings::Mesh::kOriginal;
    s.vertex_values = o.vertex_values;
    s.vertex_rays = o.vertex_rays;
    s.output = o.output == ExportOptions::Output::kRadiance ? BakeSettings::Output::kRadiance
                                                            : BakeSettings::Output::kLighting;
    s.exposure = o.exposure;
    s.threads = o.threads;
    s.max_seconds = o.max_seconds;
    s.preview = !o.preview.empty();
    s.preview_exr = !o.preview_exr.empty();
    s.probes = std::move(probes);
    return s;
}

}  // namespace

int run_bake(Args& args) {
    for (const std::string_view a : {"--help", "-h"})
        if (args.contains(a)) return print_usage(kUsage);
    Expected<Options> parsed = parse(args);
    if (!parsed) return usage_error(parsed.status().message(), kUsage);
    const Options& o = *parsed;
    if (o.quiet) set_log_level(LogLevel::kError);
    if (Status s = check_output_paths(o); !s) return fail(s);
    // Probes and the sky map are read first, so that a bad file fails in milliseconds rather
    // than after a solve.
    Expected<std::vector<Probe>> probes =
        o.probes.empty() ? std::vector<Probe>{} : read_probes_file(o.probes);
    if (!probes) return fail(probes.status());
    Expected<Lighting> lighting = lighting_of(o.scene_options);
    if (!lighting) return fail(lighting.status());
    const BakeSettings settings = bake_settings_of(o, std::move(*probes));

    ProgressBar bar(!o.quiet);
    install_sigint_handler(bar.bake_progress());
    Written written;
    auto failed = [&](const Status& s) {
        bar.finish();
        written.remove_all();
        if (s.code() == StatusCode::kCancelled || bar.bake_progress().cancelled()) {
            std::fprintf(stderr, "clusterbake: interrupted; no output written\n");
            return kExitCancelled;
        }
        return fail(s);
    };

    bar.bake_progress().begin_stage("import");
    ImportSettings import_settings;
    import_settings.allow_external_uris = o.allow_external_uris;
    Expected<ImportedScene> imported = import_scene_file(o.scene, import_settings);
    if (!imported) return failed(imported.status());
    if (Status s = validate(*lighting, imported->scene); !s)
        return failed(Status(s.code(), o.scene + ": " + s.message()));
    if (bar.bake_progress().cancelled()) return failed(Status(StatusCode::kCancelled, ""));

    std::optional<DirectoryStore> store;
    if (!o.cache_dir.empty()) store.emplace(o.cache_dir);
    HierarchySettings hierarchy_settings;
    hierarchy_settings.threads = o.threads;
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(
        *imported, hierarchy_settings, store ? &*store : nullptr, &bar.bake_progress());
    if (!hierarchy) return failed(hierarchy.status());

    Expected<BakeResult> baked =
        bake(*imported, **hierarchy, *lighting, settings, &bar.bake_progress());
    if (!baked) return failed(baked.status());
    bar.finish();

    // ---- the files: the GLB first; an output that cannot be written never costs the others
    std::vector<Status> write_errors;
    auto write = [&](const std::string& path, std::span<const uint8_t> bytes) {
        if (path.empty()) return;
        if (Status s = write_file_atomically(path, bytes); !s) {
            write_errors.push_back(s);
            return;
        }
        written.paths.push_back(path);
    };
    write(o.output_path, baked->glb);
    write(o.preview, baked->preview_png);
    write(o.preview_exr, baked->preview_exr);
    BakeReport& report = baked->report;
    if (!o.probes_out.empty()) {
        if (Status s = write_probe_values(o.probes_out, baked->probe_irradiance); !s)
            write_errors.push_back(s);
        else
            written.paths.push_back(o.probes_out);
    }
    for (StageReport& stage : report.stages) {
        if (stage.name == "probes" && stage.ran)
            stage.why = "--probes: " + std::to_string(settings.probes.size()) +
                        " probe(s) from " + o.probes + " -> " + o.probes_out + ", " + stage.why;
        if (stage.name == "probes" && !stage.ran) stage.why = "no --probes";
        if (stage.name == "preview" && stage.ran) {
            stage.why = "--" + stage.why + " ->";
            for (const std::string* p : {&o.preview, &o.preview_exr})
                if (!p->empty()) stage.why += " " + *p;
        }
        if (stage.name == "preview" && !stage.ran) stage.why = "no --preview or --preview-exr";
    }
    if (!o.quiet)
        for (const std::string& w : report.warnings) log_warning(w);

    if (!o.report.empty()) {
        nlohmann::json doc = nlohmann::json::parse(report_json(report));
        doc["output_file"] = o.output_path;
        const std::string text = doc.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
        write(o.report, std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
    }
    if (!write_errors.empty()) {
        for (size_t i = 1; i < write_errors.size(); ++i)
            std::fprintf(stderr, "clusterbake: %s\n", write_errors[i].message().c_str());
        return fail(write_errors.front());
    }
    if (bar.bake_progress().cancelled()) return failed(Status(StatusCode::kCancelled, ""));
    if (!o.quiet)
        std::fprintf(stderr,
                     "clusterbake: baked %zu triangles in %.2f s: %zu links, %zu elements, "
                     "%zu sweeps, %zu shadow rays, final change %.2g, peak RSS %.0f MB -> %s\n",
                     report.triangles, report.seconds, report.links, report.elements,
                     report.sweeps, report.shadow_rays, report.final_change, report.peak_rss_mb,
                     o.output_path.c_str());
    return kExitOk;
}

}  // namespace clusterbake::cli
