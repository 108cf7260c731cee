// clusterbake reference: the independent Monte Carlo reference (path_tracer.h). Imports a
// scene, applies the same scene options as bake (so one description means the same light in
// both), and writes the irradiance H and its standard error at each probe.

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "cli.h"
#include "scene_options.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/log.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/probes.h"

namespace clusterbake::cli {
namespace {

constexpr std::string_view kUsageHead =
    "usage: clusterbake reference SCENE --probes IN.csv --probes-out OUT.csv [--spp N]\n"
    "                             [--seed S] [--emission NAME=R,G,B]... [--emission-scale R,G,B]\n"
    "                             [--sky R,G,B] [--sky-exr FILE] [--threads N] [--quiet]\n"
    "  SCENE             .glb, or .gltf (data URIs or files beside it)\n"
    "  --probes          probes, one x,y,z,nx,ny,nz line each (world space; # comments)\n"
    "  --probes-out      one Hr,Hg,Hb,sr,sg,sb line per probe: the irradiance H at the probe\n"
    "                    point with the probe normal, by path tracing, and its standard error;\n"
    "                    nan,nan,nan,nan,nan,nan for a probe that touches another surface\n"
    "  --spp             paths per probe, at least 2 (default 1024); the error falls as\n"
    "                    1 / sqrt(spp)\n"
    "  --seed            random seed (default 1); a seed gives the same numbers for any\n"
    "                    --threads\n";
constexpr std::string_view kUsageTail =
    "  --threads         worker threads (default: all)\n"
    "  --quiet           no progress, warnings or summary on stderr\n";

const std::string& usage() {
    static const std::string text =
        std::string(kUsageHead) + std::string(kSceneOptionsUsage) + std::string(kUsageTail);
    return text;
}

struct Options {
    std::string scene;
    std::string probes, probes_out;
    SceneOptions scene_options;
    int spp = ReferenceSettings{}.samples_per_probe;
    uint64_t seed = ReferenceSettings{}.seed;
    unsigned threads = 0;
    bool quiet = false;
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
        } else if (arg == "--probes" || arg == "--probes-out" || arg == "--spp" ||
                   arg == "--seed" || arg == "--threads") {
            Expected<std::string> v = args.value_of(arg);
            if (!v) return v.status();
            if (arg == "--probes") o.probes = *v;
            if (arg == "--probes-out") o.probes_out = *v;
            Status parsed;
            if (arg == "--spp") parsed = assign(parse_integer(*v, arg, 2, 1 << 30), o.spp);
            if (arg == "--seed") parsed = assign(parse_integer(*v, arg, 0, kMaxSeed), o.seed);
            if (arg == "--threads") parsed = assign(parse_threads(*v), o.threads);
            if (!parsed) return parsed;
        } else if (Status s = accept_scene_argument(arg, o.scene); !s) {
            return s;
        }
    }
    if (o.scene.empty()) return Status(StatusCode::kInvalidInput, "no SCENE given");
    if (o.probes.empty()) return Status(StatusCode::kInvalidInput, "no --probes IN.csv given");
    if (o.probes_out.empty())
        return Status(StatusCode::kInvalidInput, "no --probes-out OUT.csv given");
    return o;
}


}  // namespace

int run_reference(Args& args) {
    for (const std::string_view a : {"--help", "-h"})
        if (args.contains(a)) return print_usage(usage());
    Expected<Options> parsed = parse(args);
    if (!parsed) return usage_error(parsed.status().message(), usage());
    const Options& o = *parsed;
    if (o.quiet) set_log_level(LogLevel::kError);
    // Probes first, so that a bad file fails before the import.
    Expected<std::vector<Probe>> probes = read_probes_file(o.probes);
    if (!probes) return fail(probes.status());
    ProgressBar bar(!o.quiet);
    install_sigint_handler(bar.bake_progress());
    bool wrote = false;
    // A cancelled run leaves no output, whichever stage it stopped in.
    auto interrupted = [&] {
        bar.finish();
        if (wrote) {
            std::error_code ec;
            std::filesystem::remove(o.probes_out, ec);
        }
        std::fprintf(stderr, "clusterbake: interrupted; no output written\n");
        return kExitCancelled;
    };
    auto failed = [&](const Status& s) {
        if (s.code() == StatusCode::kCancelled || bar.progress().cancelled()) return interrupted();
        bar.finish();
        return fail(s);
    };

    bar.progress().report("import", 0.0);
    Expected<ImportResult> imported = import_gltf_file(o.scene);
    if (!imported) return failed(imported.status());
    bar.progress().report("import", 1.0);
    if (bar.progress().cancelled()) return interrupted();
    Scene& scene = imported->scene;
    std::vector<std::string> warnings = imported->warnings;
    Expected<SceneLight> light = apply_scene_options(scene, o.scene, o.scene_options);
    if (!light) return failed(light.status());

    EmbreeDeviceOptions device;
    device.threads = o.threads;
    Expected<PathTracer> tracer = PathTracer::create(scene, light->sky, device);
    if (!tracer) return failed(tracer.status());
    ReferenceSettings settings;
    settings.samples_per_probe = o.spp;
    settings.seed = o.seed;
    settings.threads = o.threads;
    Expected<ReferenceResult> result = tracer->trace(*probes, settings, &bar.progress());
    if (!result) return failed(result.status());
    if (bar.progress().cancelled()) return interrupted();
    if (Status s = write_reference_values(o.probes_out, result->values); !s) return failed(s);
    wrote = true;
    if (bar.progress().cancelled()) return interrupted();
    bar.finish();

    const ReferenceStats& stats = result->stats;
    if (stats.excluded > 0)
        warnings.push_back(std::to_string(stats.excluded) + " of " +
                           std::to_string(stats.probes) + " probe(s) in " + o.probes +
                           " touch another surface (no single answer); written as nan");
    if (!o.quiet) {
        for (const std::string& w : warnings) log_warning(w);
        const double seconds = std::max(stats.seconds, 1e-9);
        std::fprintf(stderr,
                     "clusterbake: reference: %zu probes (%zu excluded) x %d spp in %.2f s "
                     "(%.3g paths/s, %.3g rays/s) -> %s\n",
                     stats.probes, stats.excluded, o.spp, stats.seconds,
                     double(stats.paths) / seconds, double(stats.rays) / seconds,
                     o.probes_out.c_str());
    }
    return kExitOk;
}

}  // namespace clusterbake::cli
