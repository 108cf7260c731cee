// The engine's bake API (DESIGN.md 2, "The engine API"): everything the command-line tool, the
// report, the benchmarks and the HTTP server call for a bake. A bake is four calls:
//
//     Expected<ImportedScene> scene = import_scene(bytes, import_settings);
//     Status ok = validate(lighting, scene->scene);
//     Expected<HierarchyHandle> hierarchy = prepare_hierarchy(*scene, store, &progress);
//     Expected<BakeResult> baked = bake(*scene, **hierarchy, lighting, settings, &progress);
//
// Every call returns a typed Status for bad input and never throws. Inputs are plain values; a
// prepared hierarchy is immutable and may be shared by any number of bakes running at once
// (re-lighting the same geometry reuses it). A bake runs in a TBB arena of its own thread count
// and gives the same bytes whether it runs alone or beside other bakes in the process.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "clusterbake/probe.h"
#include "clusterbake/progress.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

// ---- import ----------------------------------------------------------------------------------

struct ImportSettings {
    // What the scene is called in messages and the report: a file path or an upload's name.
    std::string name = "scene";
    // Untrusted mode (the server's): GLB or .gltf with data: URIs only, no file-system access.
    // Trusted mode (the CLI's): a .gltf may reference files beside it, in base_dir.
    bool untrusted = false;
    std::string base_dir;
    // Trusted mode: relative URIs may resolve outside base_dir (never absolute ones).
    bool allow_external_uris = false;
    size_t max_bytes = size_t(512) << 20;       // input size cap, bytes (default 512 MiB)
    size_t max_triangles = size_t(20'000'000);  // drawn triangles cap (default 20M)
};

// An imported scene and the bytes it came from. The bytes are kept, read-only and shared, so
// the export edits the user's own file without reading it again.
struct ImportedScene {
    Scene scene;
    size_t dropped_triangles = 0;       // degenerate, zero-area or non-finite triangles
    std::vector<std::string> warnings;  // located, human-readable
    std::shared_ptr<const std::vector<uint8_t>> original;
    ImportSettings settings;            // as imported (name, trust, base_dir)
    double seconds = 0.0;               // time to parse, validate and flatten
};

// Parses, validates and flattens a .glb or .gltf. Errors: kInvalidInput with the located
// message (prefixed by settings.name), kTooLarge over a cap, kIoError for a sidecar file that
// cannot be read; kNothingToBake when no triangle is left after dropping degenerate ones.
Expected<ImportedScene> import_scene(std::vector<uint8_t> bytes, const ImportSettings& settings);
// Reads `path` once and imports it in trusted mode with base_dir its directory and name the
// path (settings' caps and trust apply; their name and base_dir are replaced).
Expected<ImportedScene> import_scene_file(const std::string& path, ImportSettings settings = {});

class BakeProgress;  // below
struct ClusterTree;  // cluster_tree.h
struct RelightLinks;  // below

// ---- lighting --------------------------------------------------------------------------------

// Light given with a bake request, on top of the scene's own emissive materials and
// KHR_lights_punctual lights. Plain values; JSON keys in parentheses.
struct Lighting {
    struct Emission {
        std::string material;  // every material of this name
        Vec3f radiance;        // Le, glTF nits, linear RGB, each >= 0
    };
    std::vector<Emission> emission;    // ("emission": {"NAME": [r, g, b], ...}), replaces Le
    Vec3f emission_scale{1.0f};        // ("emission_scale": [r, g, b]) x every material's Le
    std::optional<Vec3f> sky;          // ("sky": [r, g, b]) constant sky radiance, nits
    // An equirectangular OpenEXR sky map, the file's bytes (+Y up, row 0 = zenith); multiplied
    // by `sky` when both are given. Not a JSON key: the server takes it as a part of its own.
    std::vector<uint8_t> sky_exr;
    float light_scale = 1.0f;          // ("light_scale") x every punctual light's intensity
};

// kInvalidInput when an emission override names no material of the scene (listing the names
// there are), a value is negative or not finite, or the sky map does not decode;
// kNothingToBake when the scene then has no light at all: no emissive material, no punctual
// light with intensity, no sky (the message says how to add light). This is the one "is there
// any light?" rule.
Status validate(const Lighting& lighting, const Scene& scene);

// ---- the hierarchy and its store ---------------------------------------------------------------

// Where prepared hierarchies (and the server's scenes and results) are kept, by name. The first
// implementation is a directory; the interface is what an object store would implement.
class Store {
public:
    virtual ~Store() = default;
    // The bytes under `name`, or std::nullopt when there are none. kIoError when present but
    // unreadable.
    virtual Expected<std::optional<std::vector<uint8_t>>> get(const std::string& name) const = 0;
    // Stores atomically: a reader sees the old bytes or all of the new ones.
    virtual Status put(const std::string& name, std::span<const uint8_t> bytes) = 0;
    virtual Status remove(const std::string& name) = 0;
    // A path or URL for messages.
    virtual std::string where(const std::string& name) const = 0;
};

// Files in one directory (created when first written). Names must be plain file names.
class DirectoryStore final : public Store {
public:
    explicit DirectoryStore(std::string directory) : directory_(std::move(directory)) {}
    Expected<std::optional<std::vector<uint8_t>>> get(const std::string& name) const override;
    Status put(const std::string& name, std::span<const uint8_t> bytes) override;
    Status remove(const std::string& name) override;
    std::string where(const std::string& name) const override;
    const std::string& directory() const { return directory_; }

private:
    std::string directory_;
};

struct StageReport {
    std::string name;   // import, two_sided, load, build, visibility, solve, direct_light,
                        // gather, export, probes, preview
    bool ran = false;
    double seconds = 0.0;
    std::string why;    // why it ran or not, for the reader of the report
    // The process's peak resident memory (MiB) when the stage ended (the import's: when the bake
    // began, after the hierarchy's stages); 0 if it did not run.
    double peak_rss_mb = 0.0;
};

// The cluster hierarchy of a scene's solver geometry (double-sided triangles already twinned).
// Immutable once prepared; shared between bakes.
struct Hierarchy;
using HierarchyHandle = std::shared_ptr<const Hierarchy>;

struct HierarchyInfo {
    uint64_t key = 0;                    // hash of the solver geometry (cluster_cache.h)
    std::string cache = "off";           // "hit", "miss" or "off" (no store)
    std::string location;                // the store's name for it, when there is a store
    size_t solver_triangles = 0;         // input triangles + double-sided twins
    size_t twins = 0;
    size_t enclosed_back_sides = 0;      // double-sided triangles whose back (enclosed) got no twin
    double load_seconds = 0.0, build_seconds = 0.0;
    std::vector<StageReport> stages;     // two_sided, load, build
    std::vector<std::string> warnings;   // e.g. a damaged cache file that was rebuilt
};
const HierarchyInfo& info(const Hierarchy& hierarchy);
// The tree and the solver's scene, for diagnostics (statistics, pictures).
const ClusterTree& cluster_tree(const Hierarchy& hierarchy);
const Scene& solver_scene(const Hierarchy& hierarchy);
// Per input triangle, its double-sided twin in solver_scene (the back side), or UINT32_MAX: the
// back sides a bake with double_sided "both" outputs (BakeResult::output_back_side).
const std::vector<uint32_t>& twin_triangles(const Hierarchy& hierarchy);

struct HierarchySettings {
    unsigned threads = 0;  // 0 = all hardware threads
};

// Loads the hierarchy of `scene` from `store` (by its geometry key) or builds it and stores it.
// `store` may be null (build, no cache). A damaged, truncated or foreign stored file is reported
// in the warnings and rebuilt; a store that cannot be written is a warning, not a failure.
// Progress stage "hierarchy"; kCancelled when cancelled.
Expected<HierarchyHandle> prepare_hierarchy(const ImportedScene& scene,
                                            const HierarchySettings& settings, Store* store,
                                            BakeProgress* progress = nullptr);

// ---- bake settings ---------------------------------------------------------------------------

// How to bake. Values only; every field has a default and a range, checked by validate(), and
// a JSON key (the same name) in parse_bake_options and the server's options.
struct BakeSettings {
    enum class Oracle { kError, kBf };
    enum class Mesh { kRefined, kOriginal };
    enum class Output { kLighting, kRadiance };
    enum class ClusterTransfer { kDirectional, kIsotropic };
    enum class Iteration { kGaussSeidel, kJacobi };
    enum class InitialLinking { kRootSelfLink, kQuadratic };
    enum class VertexValues { kGather, kFit };
    enum class DoubleSided { kBoth, kBrighter };

    double eps = 0.002;        // "eps" (0, 1]: refinement threshold, relative to the largest B
    Oracle oracle = Oracle::kError;  // "oracle": "error" | "bf"
    bool sharp = true;         // "sharp": resolve sharp changes of light (radiosity.h)
    Mesh mesh = Mesh::kRefined;      // "mesh": "refined" | "original"
    // "vertex_values": "gather" = the refined mesh's vertex values gathered at each vertex
    // from the solved radiosity (vertex_gather.h), "fit" = the L2 fit of the leaves' averages
    // (the earlier output, for comparison). The original mesh is always fitted.
    VertexValues vertex_values = VertexValues::kGather;
    int vertex_rays = 512;     // "vertex_rays" [1, 65536]: shadow rays per vertex gather
    // "output_refinement": with gathered vertex values, split the leaves whose gathered centroid
    // the mesh's interpolation misses, and gather the new vertices (output_refinement.h).
    bool output_refinement = true;
    // "double_sided": "both" = each side of a doubleSided surface carries its own light, as two
    // oppositely wound single-sided copies (refined mesh; the material is made single-sided so
    // viewers cull the side facing away), "brighter" = one copy with the side that receives
    // more light, shown on both sides by the doubleSided material (the original mesh always).
    DoubleSided double_sided = DoubleSided::kBoth;
    Output output = Output::kLighting;  // "output": "lighting" (H / pi) | "radiance" (B / pi)
    double exposure = 1.0;     // "exposure" (0, 1e30]: multiplier on COLOR_0 before clamping
    unsigned threads = 0;      // "threads" [0, 1024]: worker threads, 0 = all
    // "max_seconds" [0, 1e9]: an anytime bake ends within this (from the solve's start) plus
    // the export: refinement stops early enough to finish the solve, in half of it when vertex
    // values are gathered, and gathers that would end late give way to fitted values. 0 = never.
    double max_seconds = 0.0;
    bool unlit = true;         // "unlit": give baked materials KHR_materials_unlit
    bool preview = false;      // "preview": render a PNG of the baked scene
    bool preview_exr = false;  // "preview_exr": and a linear EXR of the same view
    int preview_width = 960;   // "preview_width" [16, 8192]
    int preview_height = 720;  // "preview_height" [16, 8192]
    // "probes": [[x, y, z, nx, ny, nz], ...]: points whose irradiance the result lists,
    // gathered from the solved radiosity (final_gather.h). At most 1M.
    std::vector<Probe> probes;
    // "probes_on_output": also read each probe's value off the baked output mesh (what a
    // renderer of the GLB shows), refined mesh only.
    bool probes_on_output = false;
    // Solver variants the report compares ("cluster_transfer": "directional" | "isotropic",
    // "iteration": "gauss_seidel" | "jacobi", "initial_linking": "root" | "quadratic").
    ClusterTransfer cluster_transfer = ClusterTransfer::kDirectional;
    Iteration iteration = Iteration::kGaussSeidel;
    InitialLinking initial_linking = InitialLinking::kRootSelfLink;

    // kInvalidInput naming the failing field: the message starts with its JSON key and ':'.
    Status validate() const;
    // Whether each side of a double-sided surface is output on its own: "both", refined mesh.
    bool outputs_both_sides() const {
        return double_sided == DoubleSided::kBoth && mesh == Mesh::kRefined;
    }
};

// One JSON object of options, the server's contract: the BakeSettings keys above and the
// Lighting keys ("emission", "emission_scale", "sky", "light_scale"). kInvalidInput naming
// the key for an unknown key, a wrong type or a value out of range (and setting `failing_key`
// to it when given); not JSON at all too ("options").
struct BakeOptions {
    Lighting lighting;
    BakeSettings settings;
};
Expected<BakeOptions> parse_bake_options(std::string_view json_text,
                                         std::string* failing_key = nullptr);

// The settings' keys with their type, default and range, for --help texts and the server's docs.
struct SettingKey {
    std::string_view key;
    std::string_view type;     // "number", "integer", "boolean", "string", "rgb", ...
    std::string_view fallback; // the default, as JSON
    std::string_view range;
};
std::span<const SettingKey> bake_setting_keys();

// ---- progress --------------------------------------------------------------------------------

// A bake's progress for pollers and progress bars, and its cancel switch. Thread-safe. Stages
// in order: import, hierarchy, visibility, solve, gather (gathered vertex values only), export,
// probes, preview, done.
struct ProgressSnapshot {
    std::string stage;          // the bake stage running
    std::string detail;         // the engine's sub-stage ("build", "refine", "sweep", ...)
    double stage_fraction = 0;  // [0, 1] of that stage
    double fraction = 0;        // [0, 1] of the whole bake (stages weighted by their usual share)
    double elapsed_seconds = 0;
    double eta_seconds = -1;    // estimated seconds left; -1 while unknown
    bool cancelled = false;
};

class BakeProgress {
public:
    using Callback = std::function<void(const ProgressSnapshot&)>;
    // `callback`, when given, is called on every update, from the bake's threads, never on two
    // at once.
    explicit BakeProgress(Callback callback = {});
    BakeProgress(const BakeProgress&) = delete;
    BakeProgress& operator=(const BakeProgress&) = delete;

    ProgressSnapshot snapshot() const;
    // Any thread; the bake stops within a second and returns kCancelled.
    void cancel() { engine_.cancel(); }
    bool cancelled() const { return engine_.cancelled(); }

    // The engine-level progress the stages report through (progress.h). The bake API moves it
    // between stages; callers pass the BakeProgress itself.
    Progress& engine() { return engine_; }
    void begin_stage(std::string_view stage);
    // Starts the clock and the fraction again for another bake (the cancel switch stays).
    void restart();

private:
    void update(std::string_view detail, double fraction);
    void notify();

    Callback callback_;
    std::mutex callback_mutex_;  // the callback is never called on two threads at once
    mutable std::mutex mutex_;
    ProgressSnapshot state_;
    std::chrono::steady_clock::time_point start_;
    double stage_start_fraction_ = 0.0, stage_weight_ = 0.0;
    Progress engine_;
};

// Writes `bytes` to `path` atomically (a temporary file beside it, fsync, rename): a reader sees
// the old file or all of the new one. kIoError naming the path and the failing step.
Status write_file_atomically(const std::string& path, std::span<const uint8_t> bytes);

// ---- the bake --------------------------------------------------------------------------------

struct BakeReport {
    std::string scene;                     // ImportSettings::name
    size_t triangles = 0, dropped_triangles = 0;
    std::vector<StageReport> stages;       // every stage, run or not, and why
    // The solve (radiosity.h RadiosityStats).
    size_t links = 0, elements = 0, sweeps = 0, refine_rounds = 0, shadow_rays = 0;
    size_t ambient_corrections = 0, direct_rays = 0, enclosed_elements = 0;
    double final_change = 0.0, normalisation_min = 1.0, normalisation_max = 1.0;
    double error_estimate = 0.0, error_estimate_max = 0.0;
    bool cut_short = false;
    size_t double_sided_twins = 0, punctual_lights = 0;
    size_t enclosed_back_sides = 0;  // double-sided triangles whose enclosed back got no twin
    std::string sky = "none";              // "none", "constant" or "map"
    std::string hierarchy_cache = "off";   // "hit", "miss", "off"
    size_t clamped_vertex_channels = 0;    // fitted values below 0, clamped
    size_t output_triangles = 0;           // triangles in the GLB's baked primitives
    size_t probe_rays = 0;                 // shadow rays of the final gather at the probes
    size_t vertex_rays = 0;                // shadow rays of the gather at the output vertices
    size_t output_splits = 0;              // leaves split where the mesh missed the gathered light
    size_t output_back_sides = 0;          // input triangles whose back side is output too
    // Re-lighting (Relight): whether the solve started from an earlier bake's links, how many,
    // and why it did or did not.
    bool links_reused = false;
    size_t reused_links = 0;
    std::string relight_why = "no earlier links given";
    double peak_rss_mb = 0.0;              // of the process, at the end of the bake
    double seconds = 0.0;                  // import + hierarchy + bake
    BakeSettings settings;                 // as baked (the probes themselves are not repeated)
    std::vector<std::string> warnings;
};

// The report as one JSON object (the keys `clusterbake bake --report` has always written:
// scene, triangles, stages [{name, ran, seconds, why}], links, ..., warnings), and the service's.
std::string report_json(const BakeReport& report, int indent = 2);

struct BakeResult {
    std::vector<uint8_t> glb;                     // the input glTF with the light added, GLB
    std::vector<Vec3f> probe_irradiance;          // H per settings.probes; NaN where none faces
    std::vector<Vec3f> probe_irradiance_output;   // with probes_on_output: read off the GLB
    size_t unmatched_probes = 0;
    std::vector<uint8_t> preview_png, preview_exr;  // when asked for
    // Per input triangle, the solver triangle whose light the output carries: itself, or its
    // twin when that side of a double-sided triangle is the brighter (two_sided.h; double_sided
    // "brighter" or the original mesh).
    std::vector<uint32_t> output_side;
    // Per input triangle, the solver triangle of its back side when the output carries that
    // too (double_sided "both"), else UINT32_MAX. Empty when no back side is output.
    std::vector<uint32_t> output_back_side;
    BakeReport report;
};

// Re-lighting (DESIGN.md 7): the links of a solved bake do not depend on emission, sky, punctual
// lights or reflectance, so a later bake of the same hierarchy under other light starts from
// them, computes the direct light and solves again, and refines further only where the new
// light asks for it. RelightLinks is opaque: the solved links and the hierarchy they belong to
// (kept alive by them).
struct Relight {
    // In: an earlier bake's `solved` over the same hierarchy and with the same eps, oracle,
    // sharp and solver variants; otherwise the bake starts cold and its report says why.
    std::shared_ptr<const RelightLinks> from;
    // Out: this bake's links, to re-light from next.
    std::shared_ptr<const RelightLinks> solved;
};
// The number of links kept, for the caller's memory budget (about 16 bytes each).
size_t link_count(const RelightLinks& links);

// Solves the radiosity of `scene` lit by `lighting` over `hierarchy` (prepared from the same
// scene) and exports it. kInvalidInput for bad settings or lighting (validate), kCancelled when
// `progress` was cancelled, kInternal for a failed invariant. Never throws. With `relight`, the
// solve starts from relight->from when it fits and leaves its own links in relight->solved.
Expected<BakeResult> bake(const ImportedScene& scene, const Hierarchy& hierarchy,
                          const Lighting& lighting, const BakeSettings& settings,
                          BakeProgress* progress = nullptr, Relight* relight = nullptr);

}  // namespace clusterbake
