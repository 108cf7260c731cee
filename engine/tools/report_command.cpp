// clusterbake report: error against time. Bakes a scene in-process at several eps with each
// method (the product and the variants the error issue compares), measures every bake against
// the independent Monte Carlo reference (path_tracer.h) at probes placed uniformly by area, and
// writes a CSV, a log-log plot and a Markdown summary with the time to reach each error level
// and the stiff furnaces. The reference's own error against its time (fewer paths per probe against
// the full count) is drawn beside, so the solver is compared with simply tracing longer.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli.h"
#include "scene_options.h"
#include "clusterbake/cluster_build.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/error_plot.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/log.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/peak_memory.h"
#include "clusterbake/probe_error.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/sampling.h"
#include "clusterbake/scene_generators.h"
#include "clusterbake/two_sided.h"

namespace clusterbake::cli {
namespace {

constexpr std::string_view kUsageHead =
    "usage: clusterbake report SCENE --out DIR [--eps-list A,B,...] [--probes N]\n"
    "                          [--reference-spp N] [--seed S] [--emission NAME=R,G,B]...\n"
    "                          [--emission-scale R,G,B] [--sky R,G,B] [--sky-exr FILE]\n"
    "                          [--methods M,...] [--timing-rounds N] [--no-stability]\n"
    "                          [--quiet]\n"
    "  SCENE             .glb, or .gltf (data URIs or files beside it)\n"
    "  --out             the directory for error_vs_time.csv, error_vs_time.png, report.md\n"
    "                    and probes.csv (each probe, its reference and every bake's H);\n"
    "                    created if missing; those four files are replaced\n"
    "  --eps-list        the refinement thresholds to bake at, each in (0, 1]\n"
    "                    (default 0.1,0.03,0.01), with each method: error (the product),\n"
    "                    bf, isotropic, jacobi, quadratic, no_sharp, fit,\n"
    "                    no_output_refinement, brighter_side (report.md\n"
    "                    says what each is)\n"
    "  --probes          probe points, uniform by area over the non-emissive surfaces the bake\n"
    "                    outputs, both sides of a double-sided one (default 200)\n"
    "  --reference-spp   paths per probe of the reference, at least 2 (default 4096); its\n"
    "                    own curve traces 16, 64, 256, ... paths (powers of 4 up to a\n"
    "                    quarter of this)\n"
    "  --seed            random seed of the probes and the reference (default 1)\n"
    "  --methods         the methods to bake, from the list above (default all); e.g. error\n"
    "                    alone on a large scene\n"
    "  --timing-rounds   time every bake and every point of the reference's curve this many\n"
    "                    times, in rounds over the whole list, and keep the fastest\n"
    "                    (default 1; the values are those of the first round)\n";
constexpr std::string_view kUsageTail =
    "  --no-stability    leave out report.md's stability section (closed box and sphere\n"
    "                    furnaces at rho 0.9 to 0.9999, a few seconds)\n"
    "  --quiet           no progress, warnings or summary on stderr\n";

const std::string& usage() {
    static const std::string text =
        std::string(kUsageHead) + std::string(kSceneOptionsUsage) + std::string(kUsageTail);
    return text;
}

struct Options {
    std::string scene;
    std::string out_dir;
    std::vector<double> eps_list{0.1, 0.03, 0.01};
    std::vector<std::string> methods;  // names from kMethods; empty: all
    int probes = 200;
    // 1024 left 7% RMS noise on the Cornell box of ../shared (heavy-tailed: paths that find
    // the lamp's bright gap), which swamps a 5% solver error; 4096 halves it.
    int reference_spp = 4096;
    uint64_t seed = 1;
    // Why rounds over the whole list rather than repeating each run: on a shared machine a slow
    // spell lasts minutes (one Cornell bake measured 0.66 s, then 1.00 s two minutes later), so
    // back-to-back repeats of one run would all fall in it, while a later round finds every
    // line, the bakes and the path tracer alike, at another time.
    int timing_rounds = 1;
    SceneOptions scene_options;
    bool stability = true;
    bool quiet = false;
};

// A method line: the solver settings it changes from the product's defaults.
struct Method {
    const char* name;
    const char* what;  // for report.md
    BakeSettings::Oracle oracle = BakeSettings::Oracle::kError;
    BakeSettings::ClusterTransfer transfer = BakeSettings::ClusterTransfer::kDirectional;
    BakeSettings::Iteration iteration = BakeSettings::Iteration::kGaussSeidel;
    BakeSettings::InitialLinking linking = BakeSettings::InitialLinking::kRootSelfLink;
    bool no_sharp = false;  // BakeSettings::sharp false
    // The product's solve, its output's vertex values L2-fitted (vertex_values "fit").
    bool fit = false;
    // The product's solve, its output without output refinement.
    bool no_output_refinement = false;
    // The product's solve, its output one side per double-sided triangle (the brighter).
    bool brighter_side = false;
    // Set for a method that changes only the output: its line, of baked values only (its
    // gathered probes are the product's).
    const char* baked_line = nullptr;

    void apply(BakeSettings& s) const {
        if (fit) s.vertex_values = BakeSettings::VertexValues::kFit;
        if (no_output_refinement) s.output_refinement = false;
        if (brighter_side) s.double_sided = BakeSettings::DoubleSided::kBrighter;
        s.oracle = oracle;
        s.cluster_transfer = transfer;
        s.iteration = iteration;
        s.initial_linking = linking;
        s.sharp = !no_sharp;
    }
};
// The product's method line, and its bakes read off the output mesh instead of gathered at the
// probes (a curve of its own, not a solver variant: the same bakes).
constexpr std::string_view kProductLine = "error";
constexpr const char* kBakedLine = "error_baked";
constexpr const char* kBakedWhat =
    "the same bakes as `error`, but each probe's value read off the baked output (the refined "
    "mesh's vertex irradiance, gathered at each vertex and interpolated at the probe: what a "
    "renderer of the GLB shows) instead of gathered at the probe; seconds without the gather at "
    "the probes, with the mesh and its vertex gathers";
constexpr const char* kFitLine = "fit_baked";

// Each entry names only what it changes (designated initializers; the rest are the defaults).
const Method kMethods[] = {
    {.name = kProductLine.data(),
     .what = "the product: error-driven oracle, directional clusters, Gauss-Seidel, one root "
             "self-link"},
    {.name = "bf",
     .what = "BF refinement instead of the error-driven oracle",
     .oracle = BakeSettings::Oracle::kBf},
    {.name = "isotropic",
     .what = "isotropic clusters (one average intensity and irradiance per cluster, Smits et al. "
             "1994) instead of directional transfer",
     .transfer = BakeSettings::ClusterTransfer::kIsotropic},
    {.name = "jacobi",
     .what = "Jacobi iteration (each sweep reads the last sweep's B) instead of Gauss-Seidel",
     .iteration = BakeSettings::Iteration::kJacobi},
    {.name = "quadratic",
     .what = "a link between every pair of input triangles to start, instead of the root's "
             "self-link (scenes of at most 4096 triangles)",
     .linking = BakeSettings::InitialLinking::kQuadratic},
    {.name = "no_sharp",
     .what = "proportional energy normalisation and a hard minimum element area (the earlier "
             "defaults, bake --no-sharp) instead of inherited-first normalisation and up to 2 "
             "subdivisions below the minimum area where light changes sharply (radiosity.h)",
     .no_sharp = true},
    {.name = "fit",
     .what = "the product's solve with its output's vertex values L2-fitted to the leaf "
             "elements' averages (the earlier output, vertex_values \"fit\") instead of "
             "gathered at the vertices, read off the output mesh like error_baked (the line "
             "fit_baked)",
     .fit = true,
     .baked_line = kFitLine},
    {.name = "no_output_refinement",
     .what = "the product's solve and gathered vertex values on the solver's leaves alone, "
             "without output refinement (bake --no-output-refinement), read off the output mesh "
             "like error_baked (the line no_output_refinement_baked)",
     .no_output_refinement = true,
     .baked_line = "no_output_refinement_baked"},
    {.name = "brighter_side",
     .what = "the product's solve with one side per double-sided triangle in its output, the one "
             "that receives more light, shown on both sides (bake --double-sided brighter), read "
             "off the output mesh like error_baked (the line brighter_side_baked)",
     .brighter_side = true,
     .baked_line = "brighter_side_baked"},
};

// The name of a method's rows: its own, or its baked line for a method of the output alone.
std::string line_name(const Method& m) { return m.baked_line ? m.baked_line : m.name; }

Expected<std::vector<std::string>> parse_methods(const std::string& text) {
    std::vector<std::string> list;
    for (std::string_view item : split_commas(text)) {
        const bool known = std::any_of(std::begin(kMethods), std::end(kMethods),
                                       [&](const Method& m) { return item == m.name; });
        if (!known) {
            std::string names;
            for (const Method& m : kMethods) names += (names.empty() ? "" : ", ") + std::string(m.name);
            return Status(StatusCode::kInvalidInput,
                          "--methods: unknown method '" + std::string(item) + "' (" + names + ")");
        }
        list.emplace_back(item);
    }
    return list;
}

bool selected(const Options& o, const Method& m) {
    return o.methods.empty() || std::find(o.methods.begin(), o.methods.end(), m.name) != o.methods.end();
}

Expected<std::vector<double>> parse_eps_list(const std::string& text) {
    std::vector<double> list;
    for (std::string_view item : split_commas(text)) {
        Expected<double> x = parse_number(item, "--eps-list", 0.0, 1.0, /*lo_open=*/true);
        if (!x) return x.status();
        list.push_back(*x);
    }
    return list;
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
        } else if (arg == "--no-stability") {
            o.stability = false;
        } else if (arg == "--out" || arg == "--eps-list" || arg == "--probes" ||
                   arg == "--reference-spp" || arg == "--seed" || arg == "--methods" ||
                   arg == "--timing-rounds") {
            Expected<std::string> v = args.value_of(arg);
            if (!v) return v.status();
            if (arg == "--out") o.out_dir = *v;
            if (arg == "--eps-list") {
                Expected<std::vector<double>> list = parse_eps_list(*v);
                if (!list) return list.status();
                o.eps_list = std::move(*list);
            }
            if (arg == "--methods") {
                Expected<std::vector<std::string>> list = parse_methods(*v);
                if (!list) return list.status();
                o.methods = std::move(*list);
            }
            Status parsed;
            if (arg == "--probes") parsed = assign(parse_integer(*v, arg, 1, 1000000), o.probes);
            if (arg == "--reference-spp")
                parsed = assign(parse_integer(*v, arg, 2, 1 << 30), o.reference_spp);
            if (arg == "--seed") parsed = assign(parse_integer(*v, arg, 0, kMaxSeed), o.seed);
            if (arg == "--timing-rounds")
                parsed = assign(parse_integer(*v, arg, 1, 100), o.timing_rounds);
            if (!parsed) return parsed;
        } else if (Status s = accept_scene_argument(arg, o.scene); !s) {
            return s;
        }
    }
    if (o.scene.empty()) return Status(StatusCode::kInvalidInput, "no SCENE given");
    if (o.out_dir.empty()) return Status(StatusCode::kInvalidInput, "no --out DIR given");
    return o;
}


double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}


// One row of the CSV; links and elements are -1 (written empty) for the reference rows.
struct Row {
    std::string method;
    double eps = -1.0;  // < 0: written empty
    double seconds = 0.0;
    double rms = 0.0, net_rms = 0.0, max = 0.0, median = 0.0;  // probe_error.h
    long long links = -1, elements = -1, sweeps = -1;
    unsigned long long rays = 0;
    double peak_mb = 0.0;
    std::vector<Vec3f> values;  // H per probe, for the statistics
};

struct Bake {
    double seconds = 0.0;  // build, solve and the gather at the probes
    BakeReport report;
    std::vector<Vec3f> probe_values;
    // With `as_baked`: the values the GLB carries at the probes (the refined mesh's vertex fit),
    // and the seconds of build, solve and the export of that mesh.
    std::vector<Vec3f> baked_values;
    double baked_seconds = 0.0;
};

// The seconds of the named stages of a bake.
double stage_seconds(const BakeReport& report, std::initializer_list<std::string_view> names) {
    double total = 0.0;
    for (const StageReport& stage : report.stages)
        for (std::string_view name : names)
            if (stage.name == name) total += stage.seconds;
    return total;
}

// A bake through the bake API (clusterbake.h), the hierarchy built afresh each time (no store),
// timed by its stages: build, visibility, solve and the final gather at the probes, not the
// import or the export. The probes go on the output's surfaces: when `probes` is empty, `place`
// gets them (per input triangle its output side and its back side or UINT32_MAX), from the
// hierarchy when both sides of every double-sided surface are output (every front and every
// twin), else from a bake without probes over the same hierarchy (untimed), which tells which
// side is the brighter. With `as_baked`, the values the output mesh carries at the probes too,
// timed with the export instead of the gather.
using PlaceProbes = std::function<std::vector<Probe>(const std::vector<uint32_t>& sides,
                                                     const std::vector<uint32_t>& back_sides)>;
Expected<Bake> bake(const ImportedScene& imported, const Lighting& lighting, double eps,
                    const Method& method, bool as_baked, std::vector<Probe>& probes,
                    const PlaceProbes& place, BakeProgress& progress) {
    BakeSettings settings;
    settings.eps = eps;
    method.apply(settings);
    progress.restart();
    Expected<HierarchyHandle> hierarchy =
        prepare_hierarchy(imported, HierarchySettings{}, nullptr, &progress);
    if (!hierarchy) return hierarchy.status();
    auto run = [&]() -> Expected<BakeResult> {
        return clusterbake::bake(imported, **hierarchy, lighting, settings, &progress);
    };
    if (probes.empty() && settings.outputs_both_sides()) {
        std::vector<uint32_t> fronts(imported.scene.triangle_count());
        std::iota(fronts.begin(), fronts.end(), 0u);
        probes = place(fronts, twin_triangles(**hierarchy));
    }
    if (probes.empty()) {
        Expected<BakeResult> first = run();
        if (!first) return first.status();
        probes = place(first->output_side, first->output_back_side);
        progress.restart();
    }
    settings.probes = probes;
    settings.probes_on_output = as_baked;
    Expected<BakeResult> result = run();
    if (!result) return result.status();
    Bake out;
    out.report = std::move(result->report);
    out.seconds = stage_seconds(out.report, {"build", "visibility", "solve", "probes"});
    out.baked_seconds =
        stage_seconds(out.report, {"build", "visibility", "solve", "gather", "export"});
    out.probe_values = std::move(result->probe_irradiance);
    out.baked_values = std::move(result->probe_irradiance_output);
    return out;
}

std::string number(double x) {
    char text[32];
    std::snprintf(text, sizeof text, "%.6g", x);
    return text;
}

// Equal, NaN equal to NaN (a probe the baked mesh does not reach has no value).
bool same_values(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
        for (int c = 0; c < 3; ++c)
            if (!(a[i][c] == b[i][c]) && !(std::isnan(a[i][c]) && std::isnan(b[i][c])))
                return false;
    return true;
}

double largest_relative_difference(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b) {
    double worst = 0.0;
    for (size_t i = 0; i < a.size() && i < b.size(); ++i)
        for (int c = 0; c < 3; ++c)
            if (a[i][c] != b[i][c])
                worst = std::max(worst, std::abs(double(a[i][c]) - b[i][c]) /
                                            std::max(std::abs(double(a[i][c])), 1e-30));
    return worst;
}

std::string csv_text(const std::vector<Row>& rows) {
    std::string out =
        "method,eps,seconds,rms_rel_error,max_rel_error,links,elements,rays,peak_mb,sweeps,"
        "rms_rel_error_net,median_rel_error\n";
    for (const Row& r : rows) {
        out += r.method + "," + (r.eps < 0 ? "" : number(r.eps)) + "," + number(r.seconds) + "," +
               number(r.rms) + "," + number(r.max) + "," +
               (r.links < 0 ? "" : std::to_string(r.links)) + "," +
               (r.elements < 0 ? "" : std::to_string(r.elements)) + "," + std::to_string(r.rays) +
               "," + number(r.peak_mb) + "," + (r.sweeps < 0 ? "" : std::to_string(r.sweeps)) +
               "," + number(r.net_rms) + "," + number(r.median) + "\n";
    }
    return out;
}

// One line per probe: where it is, the reference's H and standard error (summed over the
// channels, the quantity probe_errors compares), then each bake's H as a column named
// method@eps, so that a reader can see where a method's error sits, not only its RMS.
std::string probes_csv_text(const std::vector<Probe>& probes,
                            const std::vector<ReferenceValue>& reference,
                            const std::vector<Row>& rows) {
    std::string out = "probe,x,y,z,nx,ny,nz,excluded,reference_h,reference_se";
    for (const Row& r : rows) out += "," + r.method + (r.eps < 0 ? "" : "@" + number(r.eps));
    out += "\n";
    for (size_t i = 0; i < probes.size() && i < reference.size(); ++i) {
        const Probe& p = probes[i];
        const ReferenceValue& v = reference[i];
        out += std::to_string(i);
        for (double c : {p.position.x, p.position.y, p.position.z, p.normal.x, p.normal.y,
                         p.normal.z})
            out += "," + number(c);
        out += std::string(",") + (v.excluded ? "1" : "0") + "," +
               number(channel_sum(v.irradiance)) + "," +
               number(channel_sum_standard_error(v.standard_error));
        for (const Row& r : rows)
            out += "," + number(i < r.values.size() ? channel_sum(r.values[i]) : NAN);
        out += "\n";
    }
    return out;
}

std::string cpu_model() {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("model name", 0) == 0) {
            const size_t colon = line.find(':');
            if (colon != std::string::npos) {
                const size_t first = line.find_first_not_of(" \t", colon + 1);
                return first == std::string::npos ? "" : line.substr(first);
            }
        }
    return "unknown (no model name in /proc/cpuinfo)";
}

// The command as a shell would take it back: arguments with anything but safe characters in
// single quotes.
std::string command_line(int argc, char** argv) {
    std::string out;
    for (int i = 0; i < argc; ++i) {
        const std::string a = argv[i];
        const bool safe = !a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyz"
                                                            "ABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                                            "0123456789-_.,/=:+") ==
                                            std::string::npos;
        std::string quoted = a;
        if (!safe) {
            quoted = "'";
            for (char c : a) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
            quoted += "'";
        }
        out += (i ? " " : "") + quoted;
    }
    return out;
}

// The stability section (error issue, section 3): the stiff furnaces, solved as a bake would
// (Embree, default settings but elements no finer than 1e-3 of the area: the closed form needs
// none), each against B = E / (1 - rho). The ctest suite (stability_test.cpp) holds the same
// and more cases to their bounds; this shows the figures beside the error curves.
struct FurnaceCase {
    std::string shape;
    float rho = 0.0f;
    double worst = NAN;  // largest relative error of B over the triangles
    size_t sweeps = 0;
    double seconds = 0.0;
    bool physical = true;  // no NaN, Inf or negative value
    std::string failure;   // the solve's error, if it failed
};

std::vector<FurnaceCase> run_furnaces(Progress& progress) {
    std::vector<FurnaceCase> out;
    for (const char* shape : {"box (48 triangles)", "sphere (128 triangles)"})
        for (float rho : {0.9f, 0.99f, 0.999f, 0.9999f}) {
            FurnaceCase c;
            c.shape = shape;
            c.rho = rho;
            const auto start = std::chrono::steady_clock::now();
            const Scene scene = shape[0] == 'b' ? make_furnace_box(2, rho, Vec3f(1.0f))
                                                : make_furnace_sphere(2, rho, Vec3f(1.0f));
            Expected<ClusterTree> tree = build_cluster_tree(scene);
            Expected<std::unique_ptr<EmbreeVisibility>> visibility =
                EmbreeVisibility::create(scene);
            if (!tree || !visibility) {
                c.failure = !tree ? tree.status().to_string() : visibility.status().to_string();
                out.push_back(c);
                continue;
            }
            RadiositySettings settings;
            settings.min_area_fraction = 1e-3;
            settings.max_sweeps = 1000;
            settings.visibility = visibility->get();
            Expected<RadiositySolution> solution =
                solve_radiosity(scene, *tree, settings, &progress);
            c.seconds = seconds_since(start);
            if (!solution) {
                c.failure = solution.status().to_string();
                out.push_back(c);
                continue;
            }
            const double expected = 3.14159265358979323846 / (1.0 - double(rho));
            c.worst = 0.0;
            for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
                const Vec3f b = solution->triangle_radiosity(t);
                for (int k = 0; k < 3; ++k) c.physical &= std::isfinite(b[k]) && b[k] >= 0.0f;
                c.worst = std::max(c.worst, std::fabs(b.x - expected) / expected);
            }
            c.sweeps = solution->stats.sweeps;
            out.push_back(c);
            if (progress.cancelled()) break;
        }
    return out;
}

void stability_section(std::ostringstream& md, const std::vector<FurnaceCase>& cases) {
    md << "## Stability: closed furnaces\n\n";
    md << "Every triangle emits Le = 1 with reflectance rho inside a closed box or sphere, so "
          "B = pi / (1 - rho) everywhere. It holds when every value is finite and non-negative, "
          "the largest relative error is at most 1% and the solve took at most 100 sweeps. The "
          "other cases (scale, offset, dynamic range, slivers, T-junctions, leaks, one- and "
          "double-sided, the shared scenes) are in the ctest suite, `stability_test.cpp`.\n\n";
    md << "| furnace | rho | worst relative error | sweeps | seconds | holds |\n";
    md << "|---|---|---|---|---|---|\n";
    for (const FurnaceCase& c : cases) {
        const bool holds = c.failure.empty() && c.physical && c.worst <= 0.01 && c.sweeps <= 100;
        md << "| " << c.shape << " | " << number(c.rho) << " | "
           << (c.failure.empty() ? number(c.worst) : c.failure) << " | " << c.sweeps << " | "
           << number(c.seconds) << " | " << (holds ? "yes" : "NO") << " |\n";
    }
    md << "\n";
}

// The time a curve of (seconds, rms) points needs to reach `target`: interpolated log-log
// between the last point above and the first at or below it (in order of time). Negative when
// the curve never gets there; `first_already` says the first point was already below.
double time_to_reach(std::vector<std::pair<double, double>> curve, double target,
                     bool& first_already) {
    std::sort(curve.begin(), curve.end());
    first_already = false;
    for (size_t i = 0; i < curve.size(); ++i) {
        const auto [t, e] = curve[i];
        if (!(e <= target)) continue;
        if (i == 0) {
            first_already = true;
            return t;
        }
        const auto [t0, e0] = curve[i - 1];
        if (!(e0 > 0.0 && e > 0.0 && t0 > 0.0 && t > 0.0) || e0 == e) return t;
        const double f = std::log(e0 / target) / std::log(e0 / e);
        return std::exp(std::log(t0) + f * (std::log(t) - std::log(t0)));
    }
    return -1.0;
}

// report.md's headline (the error issue's benchmark): for 10%, 5%, 2% and 1% RMS, the seconds each
// method and the reference's own curve need, and the reference's time over ours.
void headline(std::ostringstream& md, const std::vector<Row>& rows, double reference_noise) {
    std::vector<std::string> names;
    for (const Method& m : kMethods) {
        names.push_back(line_name(m));
        if (names.back() == kProductLine) names.push_back(kBakedLine);
    }
    names.push_back("reference");
    auto curve_of = [&](const std::string& name) {
        std::vector<std::pair<double, double>> curve;
        for (const Row& r : rows) {
            const bool reference = r.method.rfind("reference_spp_", 0) == 0;
            if ((name == "reference" && reference) || r.method == name)
                curve.push_back({r.seconds, r.net_rms});
        }
        return curve;
    };
    // The issue's 5%, 2% and 1%, and 10% to see where curves stop short of those.
    constexpr double kTargets[] = {0.1, 0.05, 0.02, 0.01};
    constexpr int kCount = int(std::size(kTargets));
    md << "## Time to reach an error\n\n";
    md << "Seconds until the net RMS error (rms_rel_error_net: the reference's own noise, "
       << number(reference_noise)
       << ", removed in quadrature) first reaches each level, interpolated log-log between "
          "the measured points (`<=`: the first point was already there; `-`: never reached "
          "in the measured range). Levels well below that noise are not measurable: "
          "raise --reference-spp (the noise falls as 1 / sqrt(spp)).\n\n";
    md << "| curve | 10% | 5% | 2% | 1% |\n|---|---|---|---|---|\n";
    struct Reached {
        double seconds = -1.0;  // < 0: not reached
        bool at_most = false;   // the first point was already there: an upper bound
    };
    std::vector<Reached> reference(kCount);
    std::vector<std::pair<std::string, std::vector<Reached>>> ours;  // every bake's curve
    for (const std::string& name : names) {
        const auto curve = curve_of(name);
        if (curve.empty()) continue;
        md << "| " << name;
        std::vector<Reached> line(kCount);
        for (int k = 0; k < kCount; ++k) {
            Reached& r = line[size_t(k)];
            r.seconds = time_to_reach(curve, kTargets[k], r.at_most);
            md << " | "
               << (r.seconds < 0 ? std::string("-") : (r.at_most ? "<= " : "") + number(r.seconds));
        }
        md << " |\n";
        if (name == "reference")
            reference = std::move(line);
        else
            ours.push_back({name, std::move(line)});
    }
    // With our time an upper bound the ratio is a lower bound, and the other way round.
    auto ratio_row = [&](const std::string& name, const std::vector<Reached>& ours_line) {
        md << "| reference / " << name;
        for (int k = 0; k < kCount; ++k) {
            const Reached& a = reference[k];
            const Reached& b = ours_line[k];
            md << " | ";
            if (a.seconds < 0 || b.seconds < 0 || (a.at_most && b.at_most)) {
                md << "-";
                continue;
            }
            md << (b.at_most ? ">= " : a.at_most ? "<= " : "") << number(a.seconds / b.seconds);
        }
        md << " |\n";
    };
    for (const auto& [name, line] : ours) ratio_row(name, line);
    md << "\n";
    md << "The error issue's goal is a ratio of at least 10 at 2%.\n\n";
}

std::string markdown(const Options& o, const std::vector<Row>& rows,
                     const std::vector<std::string>& skipped,
                     const std::vector<FurnaceCase>& furnaces, const ProbeErrorStats& scoring,
                     size_t excluded, const std::string& command) {
    std::ostringstream md;
    md << "# Error against time: " << o.scene << "\n\n";
    md << "![relative RMS error against seconds, log-log](error_vs_time.png)\n\n";
    md << "| method | eps | seconds | rms_rel_error | rms_rel_error_net | median_rel_error | "
          "max_rel_error | links | elements | rays | peak_mb | sweeps |\n";
    md << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const Row& r : rows)
        md << "| " << r.method << " | " << (r.eps < 0 ? "" : number(r.eps)) << " | "
           << number(r.seconds) << " | " << number(r.rms) << " | " << number(r.net_rms) << " | "
           << number(r.median) << " | " << number(r.max) << " | "
           << (r.links < 0 ? "" : std::to_string(r.links)) << " | "
           << (r.elements < 0 ? "" : std::to_string(r.elements)) << " | " << r.rays << " | "
           << number(r.peak_mb) << " | " << (r.sweeps < 0 ? "" : std::to_string(r.sweeps))
           << " |\n";
    md << "\n";
    md << "- Methods, each at eps ";
    for (size_t i = 0; i < o.eps_list.size(); ++i) md << (i ? ", " : "") << number(o.eps_list[i]);
    md << ":\n";
    for (const Method& m : kMethods) {
        if (!selected(o, m)) continue;
        md << "  - `" << m.name << "`: " << m.what << "\n";
        if (m.name == kProductLine)
            md << "  - `" << kBakedLine << "`: " << kBakedWhat << "\n";
    }
    md << "  - `reference_spp_N`: the path tracer at N paths per probe (another seed) against "
          "the full reference.\n";
    md << "- Probes: " << o.probes << " uniform by area (seed " << o.seed << "), " << excluded
       << " excluded by the reference (touching another surface), " << scoring.dark
       << " left out as dark (reference H at most 1% of the mean, where a relative error says "
          "nothing), "
       << scoring.scored << " scored (probe_error.h). Reference: " << o.reference_spp
       << " paths per probe; its own relative noise (RMS of standard error / H) is "
       << number(scoring.noise)
       << ": included in rms_rel_error, removed in quadrature from rms_rel_error_net.\n";
    md << "- seconds: the hierarchy build, the Embree scene, the solve and the final gather at "
          "the probes (final_gather.h; for error_baked the refined output mesh instead)"
       << (o.timing_rounds > 1
               ? ", the fastest of " + std::to_string(o.timing_rounds) +
                     " rounds over every bake and point of the reference's curve"
               : std::string())
       << "; "
          "rays: shadow_rays + direct_rays + the gather's (bakes), "
          "all traced rays (reference); "
          "peak_mb: the process's peak RSS so far, when the row was measured.\n";
    md << "\n";
    headline(md, rows, scoring.noise);
    if (!furnaces.empty()) stability_section(md, furnaces);
    if (!skipped.empty()) {
        md << "## Not measured\n\n";
        for (const std::string& line : skipped) md << "- " << line << "\n";
    }
    md << "\n";
    md << "## Machine\n\n";
    md << "- nproc: " << std::thread::hardware_concurrency() << "\n";
    md << "- CPU: " << cpu_model() << "\n\n";
    md << "## Command\n\n```\n" << command << "\n```\n";
    return md.str();
}

// Writes `text` to `path` whole; kIoError naming the path.
Status write_text(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
    out.close();
    if (!out) return Status(StatusCode::kIoError, path + ": cannot write");
    return Status::ok();
}

}  // namespace

int run_report(Args& args, int argc, char** argv) {
    for (const std::string_view a : {"--help", "-h"})
        if (args.contains(a)) return print_usage(usage());
    Expected<Options> parsed = parse(args);
    if (!parsed) return usage_error(parsed.status().message(), usage());
    const Options& o = *parsed;
    if (o.quiet) set_log_level(LogLevel::kError);
    const auto total_start = std::chrono::steady_clock::now();
    ProgressBar bar(!o.quiet);
    install_sigint_handler(bar.bake_progress());
    std::vector<std::string> written;
    // A cancelled or failed run leaves none of its files behind (only those it wrote).
    auto remove_written = [&] {
        std::error_code ec;
        for (const std::string& p : written) std::filesystem::remove(p, ec);
    };
    auto interrupted = [&] {
        bar.finish();
        remove_written();
        std::fprintf(stderr, "clusterbake: interrupted; no output written\n");
        return kExitCancelled;
    };
    auto failed = [&](const Status& s) {
        if (s.code() == StatusCode::kCancelled || bar.progress().cancelled()) return interrupted();
        bar.finish();
        remove_written();
        return fail(s);
    };

    Expected<ImportedScene> imported = import_scene_file(o.scene);
    if (!imported) return failed(imported.status());
    if (bar.progress().cancelled()) return interrupted();
    std::vector<std::string> warnings = imported->warnings;
    Expected<Lighting> lighting = lighting_of(o.scene_options);
    if (!lighting) return failed(lighting.status());
    // A lit copy: the probes avoid its emitters, and the path tracer traces it.
    Scene scene = imported->scene;
    Expected<SceneLight> light = apply_scene_options(scene, o.scene, o.scene_options);
    if (!light) return failed(light.status());
    {
        std::error_code ec;
        std::filesystem::create_directories(o.out_dir, ec);
        if (ec || !std::filesystem::is_directory(o.out_dir, ec))
            return failed(Status(StatusCode::kIoError,
                                 o.out_dir + ": cannot create the output directory"));
    }
    const TwoSidedScene two_sided = make_two_sided_scene(scene);

    // ---- bakes. The first (the first method, first eps) places the probes on its output's
    // surfaces; every bake is evaluated at the same probes.
    std::vector<Row> rows;
    std::vector<Probe> probes;
    const PlaceProbes place = [&](const std::vector<uint32_t>& sides,
                                  const std::vector<uint32_t>& back_sides) {
        return place_probes(scene, sides, back_sides, o.probes, o.seed);
    };
    std::vector<std::string> skipped;
    std::vector<const Method*> methods;
    for (const Method& method : kMethods) {
        if (!selected(o, method)) continue;
        if (method.linking == BakeSettings::InitialLinking::kQuadratic &&
            two_sided.scene.triangle_count() > RadiositySettings::kMaxQuadraticTriangles) {
            skipped.push_back(std::string("`") + method.name + "`: the scene has " +
                              std::to_string(two_sided.scene.triangle_count()) +
                              " triangles (double-sided ones twice), more than " +
                              std::to_string(RadiositySettings::kMaxQuadraticTriangles));
            continue;
        }
        methods.push_back(&method);
    }
    // ---- the reference's own curve at fewer paths (another seed, the same probes): powers of
    // 4 up to a quarter of the reference (closer ones are too close to judge). The tracer is
    // made after the first round's bakes, so that their peak memory leaves its scene out.
    std::optional<PathTracer> tracer;
    std::vector<int> curve_spp;
    for (int spp = 16; 4LL * spp <= o.reference_spp; spp *= 4) curve_spp.push_back(spp);

    // ---- every bake, then every curve point, in rounds (--timing-rounds). The first round makes
    // the rows; each later one runs the same list again, in the same order, and keeps each
    // row's fastest time. Bakes and the reference are deterministic, so a later round whose
    // values differ from the first's is a bug, and fails the report.
    std::vector<Row> reference_rows;
    for (int round = 0; round < o.timing_rounds; ++round) {
        size_t next_row = 0;
        // Row `next_row` again: the same values, the faster time.
        auto again = [&](std::vector<Row>& list, const std::vector<Vec3f>& values,
                         double seconds) -> Status {
            Row& row = list[next_row++];
            if (!same_values(row.values, values))
                return Status(StatusCode::kInternal,
                              "timing round " + std::to_string(round + 1) +
                                  " gave other values than the first for " + row.method +
                                  (row.eps < 0 ? std::string() : " at eps " + number(row.eps)) +
                                  " (largest relative difference " +
                                  number(largest_relative_difference(row.values, values)) +
                                  "; not deterministic)");
            row.seconds = std::min(row.seconds, seconds);
            return Status::ok();
        };
        for (const Method* method : methods)
            for (double eps : o.eps_list) {
                // The product's line also reads the probes off its baked output mesh.
                const bool as_baked = method->name == kProductLine || method->baked_line;
                Expected<Bake> b = bake(*imported, *lighting, eps, *method, as_baked, probes,
                                        place, bar.bake_progress());
                if (!b) return failed(b.status());
                if (bar.progress().cancelled()) return interrupted();
                if (round > 0) {
                    if (!method->baked_line)
                        if (Status s = again(rows, b->probe_values, b->seconds); !s)
                            return failed(s);
                    if (as_baked)
                        if (Status s = again(rows, b->baked_values, b->baked_seconds); !s)
                            return failed(s);
                    continue;
                }
                Row row;
                row.method = method->name;
                row.eps = eps;
                row.seconds = b->seconds;
                row.links = (long long)b->report.links;
                row.elements = (long long)b->report.elements;
                row.rays = b->report.shadow_rays + b->report.direct_rays + b->report.probe_rays;
                row.peak_mb = b->report.peak_rss_mb;
                row.sweeps = (long long)b->report.sweeps;
                row.values = std::move(b->probe_values);
                if (as_baked) {
                    Row baked = row;
                    baked.method = method->baked_line ? method->baked_line : kBakedLine;
                    baked.seconds = b->baked_seconds;
                    baked.rays =
                        b->report.shadow_rays + b->report.direct_rays + b->report.vertex_rays;
                    baked.values = std::move(b->baked_values);
                    if (!method->baked_line) rows.push_back(std::move(row));
                    rows.push_back(std::move(baked));
                    continue;
                }
                rows.push_back(std::move(row));
            }
        if (!tracer) {
            Expected<PathTracer> created = PathTracer::create(scene, light->sky);
            if (!created) return failed(created.status());
            tracer.emplace(std::move(*created));
        }
        next_row = 0;
        for (int spp : curve_spp) {
            ReferenceSettings settings;
            settings.samples_per_probe = spp;
            settings.seed = o.seed + 1;
            Expected<ReferenceResult> r = tracer->trace(probes, settings, &bar.progress());
            if (!r) return failed(r.status());
            if (bar.progress().cancelled()) return interrupted();
            std::vector<Vec3f> values;
            for (const ReferenceValue& v : r->values) values.push_back(v.irradiance);
            if (round > 0) {
                if (Status s = again(reference_rows, values, r->stats.seconds); !s)
                    return failed(s);
                continue;
            }
            Row row;
            row.method = "reference_spp_" + std::to_string(spp);
            row.seconds = r->stats.seconds;
            row.rays = r->stats.rays;
            row.peak_mb = peak_rss_mb();
            row.values = std::move(values);
            reference_rows.push_back(std::move(row));
        }
    }
    ReferenceSettings settings;
    settings.samples_per_probe = o.reference_spp;
    settings.seed = o.seed;
    Expected<ReferenceResult> reference = tracer->trace(probes, settings, &bar.progress());
    if (!reference) return failed(reference.status());
    if (bar.progress().cancelled()) return interrupted();
    const std::vector<ReferenceValue>& ref = reference->values;

    for (std::vector<Row>* list : {&rows, &reference_rows})
        for (Row& r : *list) {
            const ProbeErrorStats e = probe_errors(r.values, ref);
            r.rms = e.rms;
            r.net_rms = e.net_rms;
            r.max = e.max;
            r.median = e.median;
        }
    size_t unmatched = 0;  // bake values only: the reference curve's NaNs are its exclusions
    for (const Row& r : rows)
        for (const Vec3f& v : r.values) unmatched += !std::isfinite(v.x);
    // The reference scored against itself: which probes count, and its own noise over them.
    std::vector<Vec3f> reference_values;
    for (const ReferenceValue& v : ref) reference_values.push_back(v.irradiance);
    const ProbeErrorStats scoring = probe_errors(reference_values, ref);
    if (unmatched > 0)
        warnings.push_back(std::to_string(unmatched) +
                           " probe value(s) of the bakes face no surface; left out");
    if (scoring.scored == 0)
        warnings.push_back("no probe has a reference H above 1% of the mean: the errors are nan");
    rows.insert(rows.end(), reference_rows.begin(), reference_rows.end());

    // ---- the stability section
    std::vector<FurnaceCase> furnaces;
    if (o.stability) {
        furnaces = run_furnaces(bar.progress());
        if (bar.progress().cancelled()) return interrupted();
    }

    // ---- outputs
    const std::filesystem::path dir(o.out_dir);
    const std::string csv_path = (dir / "error_vs_time.csv").string();
    const std::string png_path = (dir / "error_vs_time.png").string();
    const std::string md_path = (dir / "report.md").string();
    if (Status s = write_text(csv_path, csv_text(rows)); !s) return failed(s);
    written.push_back(csv_path);
    const std::string probes_path = (dir / "probes.csv").string();
    if (Status s = write_text(probes_path, probes_csv_text(probes, ref, rows)); !s)
        return failed(s);
    written.push_back(probes_path);

    // One polyline per method over its eps (coarse to fine, as listed), one for the reference.
    constexpr Rgb8 kColors[] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}, {148, 103, 189},
                                {255, 127, 14}, {227, 119, 194}, {188, 189, 34},
                                {23, 190, 207}, {174, 199, 232}};
    static_assert(std::size(kColors) >= std::size(kMethods), "a colour per method");
    std::vector<PlotSeries> series;
    for (const Method& method : kMethods) {
        PlotSeries s{line_name(method), {}, kColors[series.size()]};
        for (const Row& r : rows)
            if (r.method == line_name(method) && r.net_rms > 0.0)
                s.points.push_back({r.seconds, r.net_rms});
        if (!s.points.empty()) series.push_back(std::move(s));  // a skipped method has none
    }
    {
        PlotSeries s{kBakedLine, {}, {140, 86, 75}};
        for (const Row& r : rows)
            if (r.method == kBakedLine && r.net_rms > 0.0)
                s.points.push_back({r.seconds, r.net_rms});
        if (!s.points.empty()) series.push_back(std::move(s));
    }
    if (!reference_rows.empty()) {
        PlotSeries s{"reference", {}, {90, 90, 90}};
        for (const Row& r : reference_rows)
            if (r.net_rms > 0.0) s.points.push_back({r.seconds, r.net_rms});
        series.push_back(std::move(s));
    }
    ErrorPlotOptions plot_options;
    plot_options.title = "RMS error of H vs the path tracer (" + std::to_string(o.reference_spp) +
                         " spp, its noise removed)";
    Expected<ImageRgb8> plot = draw_error_plot(series, plot_options);
    if (!plot) return failed(plot.status());
    if (Status s = write_png(*plot, png_path); !s) return failed(s);
    written.push_back(png_path);

    const std::string md = markdown(o, rows, skipped, furnaces, scoring, reference->stats.excluded,
                                    command_line(argc, argv));
    if (Status s = write_text(md_path, md); !s) return failed(s);
    written.push_back(md_path);
    if (bar.progress().cancelled()) return interrupted();
    bar.finish();

    if (!o.quiet) {
        for (const std::string& w : warnings) log_warning(w);
        std::fprintf(stderr,
                     "clusterbake: report: %zu bakes and %zu reference curve points at %zu "
                     "probes in %.2f s -> %s\n",
                     rows.size() - reference_rows.size(), reference_rows.size(), probes.size(),
                     seconds_since(total_start), md_path.c_str());
    }
    return kExitOk;
}

}  // namespace clusterbake::cli
