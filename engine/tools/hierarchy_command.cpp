// clusterbake hierarchy: import a scene, build (or load) its cluster hierarchy, print its
// statistics, and optionally draw the paper's figure 2/3 picture.
#include <chrono>
#include <cstdio>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "clusterbake/cluster_tree.h"
#include "clusterbake/clusterbake.h"
#include "clusterbake/hash.h"
#include "clusterbake/hierarchy_picture.h"
#include "clusterbake/hierarchy_stats.h"
#include "clusterbake/log.h"

namespace clusterbake::cli {
namespace {

constexpr std::string_view kUsage =
    "usage: clusterbake hierarchy SCENE [--cache-dir DIR] [--threads N] [--json]\n"
    "                             [--levels L1,L2,...] [--picture OUT.png] [--quiet]\n"
    "  SCENE        .glb, or .gltf (data URIs or files beside it)\n"
    "  --cache-dir  reuse/store the hierarchy in DIR (keyed by geometry); default: no cache\n"
    "  --threads    worker threads for the build (default: all)\n"
    "  --json       print one JSON object on stdout instead of text\n"
    "  --levels     tree levels for --picture (default 10,12,14,16,18)\n"
    "  --picture    draw the bounding boxes at those levels over the scene (PNG)\n"
    "  --quiet      no progress or warnings on stderr\n";

struct Options {
    std::string scene;
    std::string cache_dir;
    unsigned threads = 0;
    bool json = false;
    bool quiet = false;
    std::vector<int> levels{10, 12, 14, 16, 18};
    std::string picture;
};


Expected<Options> parse(Args& args) {
    Options o;
    while (!args.done()) {
        const std::string arg = args.next();
        if (arg == "--json") {
            o.json = true;
        } else if (arg == "--quiet") {
            o.quiet = true;
        } else if (arg == "--cache-dir" || arg == "--picture" || arg == "--threads" ||
                   arg == "--levels") {
            Expected<std::string> v = args.value_of(arg);
            if (!v) return v.status();
            if (arg == "--cache-dir") o.cache_dir = *v;
            if (arg == "--picture") o.picture = *v;
            if (arg == "--threads") {
                if (Status s = assign(parse_threads(*v), o.threads); !s) return s;
            }
            if (arg == "--levels") {
                Expected<std::vector<int>> l = parse_int_list(*v, "--levels", 0, 65535);
                if (!l) return l.status();
                o.levels = *l;
            }
        } else if (Status s = accept_scene_argument(arg, o.scene); !s) {
            return s;
        }
    }
    if (o.scene.empty()) return Status(StatusCode::kInvalidInput, "no SCENE given");
    return o;
}

}  // namespace

int run_hierarchy(Args& args) {
    for (const std::string_view a : {"--help", "-h"})
        if (args.contains(a)) return print_usage(kUsage);
    Expected<Options> parsed = parse(args);
    if (!parsed) return usage_error(parsed.status().message(), kUsage);
    const Options& o = *parsed;
    if (o.quiet) set_log_level(LogLevel::kError);
    ProgressBar bar(!o.quiet);

    Expected<ImportedScene> imported = import_scene_file(o.scene);
    if (!imported) {
        bar.finish();
        return fail(imported.status());
    }
    const double import_seconds = imported->seconds;

    // The hierarchy a bake of this scene uses (double-sided triangles twinned first), so that
    // `hierarchy --cache-dir` and `bake --cache-dir` share one file.
    std::optional<DirectoryStore> store;
    if (!o.cache_dir.empty()) store.emplace(o.cache_dir);
    HierarchySettings settings;
    settings.threads = o.threads;
    Expected<HierarchyHandle> hierarchy =
        prepare_hierarchy(*imported, settings, store ? &*store : nullptr, &bar.bake_progress());
    if (!hierarchy) {
        bar.finish();
        return fail(hierarchy.status());
    }
    const HierarchyInfo& prepared = info(**hierarchy);
    const Scene& scene = solver_scene(**hierarchy);
    const ClusterTree& tree = cluster_tree(**hierarchy);
    const std::string cache_state = prepared.cache;
    const std::string cache_file = prepared.location;
    const double build_seconds = prepared.build_seconds;
    std::optional<double> load_seconds;
    if (prepared.cache == "hit") load_seconds = prepared.load_seconds;
    std::vector<std::string> warnings = imported->warnings;
    warnings.insert(warnings.end(), prepared.warnings.begin(), prepared.warnings.end());

    const ObjectCoherence coherence = object_coherence(scene, tree);
    std::vector<size_t> box_counts;
    if (!o.picture.empty()) {
        bar.progress().report("picture", 0.0);
        HierarchyPictureOptions picture_options;
        picture_options.levels = o.levels;
        Expected<HierarchyPicture> picture = render_hierarchy_image(scene, tree, picture_options);
        if (!picture) return fail(picture.status());
        if (Status s = write_png(picture->image, o.picture); !s) return fail(s);
        box_counts = picture->box_counts;
        bar.progress().report("picture", 1.0);
    }
    bar.finish();
    if (!o.quiet)
        for (const std::string& w : warnings) log_warning(w);

    nlohmann::json out;
    out["scene"] = o.scene;
    out["triangles"] = imported->scene.triangle_count();
    out["solver_triangles"] = scene.triangle_count();
    out["double_sided_twins"] = prepared.twins;
    out["enclosed_back_sides"] = prepared.enclosed_back_sides;
    out["dropped_triangles"] = imported->dropped_triangles;
    out["objects"] = coherence.objects;
    out["nodes"] = tree.node_count();
    out["depth"] = tree.max_depth();
    out["sah_cost"] = sah_cost(tree);
    out["build_seconds"] = build_seconds;
    out["import_seconds"] = import_seconds;
    out["cache"] = cache_state;
    out["cache_file"] = cache_file.empty() ? nlohmann::json(nullptr) : nlohmann::json(cache_file);
    out["load_seconds"] = load_seconds ? nlohmann::json(*load_seconds) : nlohmann::json(nullptr);
    out["object_coherence"] = coherence.mean;
    out["object_coherence_triangle_weighted"] = coherence.triangle_weighted;
    out["key"] = hex64(prepared.key);
    out["warnings"] = warnings;
    if (!o.picture.empty()) {
        out["picture"] = o.picture;
        nlohmann::json levels = nlohmann::json::array();
        for (size_t i = 0; i < o.levels.size(); ++i)
            levels.push_back({{"level", o.levels[i]}, {"boxes", box_counts[i]}});
        out["picture_levels"] = levels;
    }

    if (o.json) {
        std::printf("%s\n", out.dump().c_str());
    } else {
        std::printf("scene              %s\n", o.scene.c_str());
        std::printf("triangles          %zu (%zu dropped, %zu double-sided twins)\n",
                    imported->scene.triangle_count(), imported->dropped_triangles,
                    prepared.twins);
        std::printf("objects            %u\n", coherence.objects);
        std::printf("nodes              %zu, depth %u\n", tree.node_count(), tree.max_depth());
        std::printf("sah cost           %.4f\n", sah_cost(tree));
        std::printf("object coherence   %.4f (triangle-weighted %.4f)\n", coherence.mean,
                    coherence.triangle_weighted);
        std::printf("import             %.3f s\n", import_seconds);
        if (load_seconds)
            std::printf("cache              hit, loaded in %.3f s (%s)\n", *load_seconds,
                        cache_file.c_str());
        else
            std::printf("build              %.3f s (cache %s)\n", build_seconds,
                        cache_state.c_str());
        if (!o.picture.empty()) std::printf("picture            %s\n", o.picture.c_str());
    }
    return kExitOk;
}

}  // namespace clusterbake::cli
