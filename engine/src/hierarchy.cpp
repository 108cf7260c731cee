// prepare_hierarchy (clusterbake.h): the twins first, then the tree by the solver geometry's key,
// loaded from the store or built and stored.
#include <chrono>
#include <memory>
#include <string>

#include "clusterbake/cluster_build.h"
#include "clusterbake/cluster_cache.h"
#include "clusterbake/clusterbake.h"
#include "clusterbake/embree_device.h"
#include "clusterbake/enclosed_sides.h"
#include "clusterbake/hash.h"
#include "clusterbake/peak_memory.h"
#include "prepared_hierarchy.h"

namespace clusterbake {
namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

const HierarchyInfo& info(const Hierarchy& hierarchy) { return hierarchy.info; }
const ClusterTree& cluster_tree(const Hierarchy& hierarchy) { return hierarchy.tree; }
const Scene& solver_scene(const Hierarchy& hierarchy) { return hierarchy.two_sided.scene; }
const std::vector<uint32_t>& twin_triangles(const Hierarchy& hierarchy) {
    return hierarchy.two_sided.twin;
}

std::string hierarchy_file_name(uint64_t key) { return hex64(key) + ".cbh"; }

Expected<HierarchyHandle> prepare_hierarchy(const ImportedScene& scene,
                                            const HierarchySettings& settings, Store* store,
                                            BakeProgress* progress) {
    try {
        if (progress) progress->begin_stage("hierarchy");
        Progress* engine_progress = progress ? &progress->engine() : nullptr;
        auto out = std::make_shared<Hierarchy>();
        HierarchyInfo& info = out->info;
        StageLog stages{info.stages};

        auto start = std::chrono::steady_clock::now();
        EmbreeDeviceOptions device_options;
        device_options.threads = settings.threads;
        Expected<EmbreeDevice> device = EmbreeDevice::create(device_options);
        if (!device) return device.status();
        Expected<std::vector<uint8_t>> enclosed = enclosed_back_sides(scene.scene, *device);
        if (!enclosed) return enclosed.status();
        out->two_sided = make_two_sided_scene(scene.scene, &*enclosed);
        const Scene& solver = out->two_sided.scene;
        info.twins = out->two_sided.twins();
        info.enclosed_back_sides = out->two_sided.enclosed_left_out;
        info.solver_triangles = solver.triangle_count();
        if (info.twins + info.enclosed_back_sides > 0)
            stages.push_back(
                {"two_sided", true, seconds_since(start),
                 std::to_string(info.twins) +
                     " triangle(s) of doubleSided materials: one twin each, facing the other way; " +
                     std::to_string(info.enclosed_back_sides) +
                     " back side(s) facing into a closed solid left out (enclosed_sides.h)"});
        else
            stages.push_back({"two_sided", false, 0.0, "no doubleSided material"});

        BuildSettings build_settings;
        build_settings.threads = settings.threads;
        info.key = hierarchy_key(solver, build_settings);
        const std::string name = hierarchy_file_name(info.key);
        bool loaded = false;
        if (store) {
            info.location = store->where(name);
            start = std::chrono::steady_clock::now();
            Expected<std::optional<std::vector<uint8_t>>> bytes = store->get(name);
            if (!bytes) {
                info.warnings.push_back("cannot read the stored hierarchy (" +
                                        bytes.status().message() + "); rebuilding");
            } else if (*bytes) {
                if (engine_progress) engine_progress->report("load", 0.0);
                Expected<ClusterTree> tree = deserialize_cluster_tree(**bytes, info.key, &solver);
                if (tree) {
                    out->tree = std::move(*tree);
                    loaded = true;
                    info.cache = "hit";
                    info.load_seconds = seconds_since(start);
                    stages.push_back(
                        {"load", true, info.load_seconds, "cache hit: " + info.location});
                    stages.push_back(
                        {"build", false, 0.0, "cache hit: loaded from " + info.location});
                    if (engine_progress) engine_progress->report("load", 1.0);
                } else {
                    info.warnings.push_back("ignoring damaged cache file (" + info.location +
                                            ": " + tree.status().message() + "); rebuilding");
                }
            }
        }
        if (progress && progress->cancelled()) return Status(StatusCode::kCancelled, "cancelled");
        if (!loaded) {
            start = std::chrono::steady_clock::now();
            Expected<ClusterTree> built = build_cluster_tree(solver, build_settings, engine_progress);
            if (!built) return built.status();
            out->tree = std::move(*built);
            info.build_seconds = seconds_since(start);
            if (store) {
                info.cache = "miss";
                stages.push_back({"load", false, 0.0, "cache miss: no valid " + info.location});
                stages.push_back({"build", true, info.build_seconds,
                                  "cache miss: built and stored as " + info.location});
                const std::vector<uint8_t> bytes = serialize_cluster_tree(out->tree, info.key);
                if (Status s = store->put(name, bytes); !s)
                    info.warnings.push_back("cannot write cache file: " + s.message());
            } else {
                stages.push_back({"load", false, 0.0, "no hierarchy store (no --cache-dir)"});
                stages.push_back({"build", true, info.build_seconds, "no store: built"});
            }
        }
        return HierarchyHandle(std::move(out));
    } catch (const std::bad_alloc&) {
        return Status(StatusCode::kTooLarge, "out of memory while preparing the hierarchy");
    } catch (const std::exception& e) {
        return Status(StatusCode::kInternal, std::string("prepare_hierarchy: ") + e.what());
    }
}

}  // namespace clusterbake
