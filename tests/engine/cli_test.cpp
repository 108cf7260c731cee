// The `clusterbake` command-line tool, run as a real subprocess (run_process.h): the contract of
// `hierarchy` (the --json keys, the cache states, exit codes, located errors on stderr, the
// picture) and of `sample`. The binary comes from $CLUSTERBAKE_CLI (set by CMake for every ctest
// test), else from beside the test binary; the tests skip when neither exists.
//
// Every test works in its own temporary directory whose name contains a space, so every path on
// a command line also checks that arguments reach the tool unsplit.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "clusterbake/scene_generators.h"
#include "gltf_test_files.h"
#include "cli_fixture.h"
#include "run_process.h"

namespace clusterbake {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::GltfBuilder;
using testing::ProcessResult;
using testing::contains;
using testing::describe;
using testing::read_text;
using testing::run_process;

// Far above what any run here needs (tens of milliseconds; the picture about half a second), so
// only a hang trips it.
constexpr std::chrono::seconds kTimeout{30};

std::vector<uint8_t> read_bytes(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& path, const std::vector<uint8_t>& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    ASSERT_TRUE(out.good()) << "cannot write " << path;
}

// The hierarchy files (*.cbh) in a cache directory.
std::vector<fs::path> cache_files(const fs::path& dir) {
    std::vector<fs::path> files;
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec))
        if (e.path().extension() == ".cbh") files.push_back(e.path());
    return files;
}

class CliTest : public testing::CliFixture {
protected:
    CliTest() : CliFixture("cli", kTimeout) {}

    // `clusterbake sample NAME OUT` into the temporary directory; returns OUT.
    void sample(const std::string& name, fs::path& out,
                const std::vector<std::string>& extra = {}) const {
        out = path(name + ".glb");
        std::vector<std::string> args{"sample", name, out.string()};
        args.insert(args.end(), extra.begin(), extra.end());
        const ProcessResult r = run(args);
        ASSERT_EQ(r.exit_code, 0) << describe(r);
        ASSERT_TRUE(fs::is_regular_file(out)) << out;
    }

    // `clusterbake hierarchy ARGS... --json`, which must succeed and print one JSON object.
    void hierarchy_json(const std::vector<std::string>& args, json& out,
                        ProcessResult* result = nullptr) const {
        std::vector<std::string> full{"hierarchy"};
        full.insert(full.end(), args.begin(), args.end());
        full.push_back("--json");
        const ProcessResult r = run(full);
        if (result) *result = r;
        ASSERT_EQ(r.exit_code, 0) << describe(r);
        // parse() without a callback rejects anything but whitespace after the value, so this
        // also checks that nothing else (progress, warnings) went to stdout.
        out = json::parse(r.out, nullptr, /*allow_exceptions=*/false);
        ASSERT_FALSE(out.is_discarded()) << "stdout is not one JSON value:\n" << r.out;
        ASSERT_TRUE(out.is_object()) << r.out;
    }

};

// The keys every --json output has, with the types scripts rely on.
void expect_contract_keys(const json& j) {
    for (const char* key : {"triangles", "dropped_triangles", "nodes", "depth"}) {
        ASSERT_TRUE(j.contains(key)) << key << " missing in " << j.dump();
        EXPECT_TRUE(j[key].is_number_unsigned()) << key << " = " << j[key].dump();
    }
    for (const char* key : {"sah_cost", "build_seconds", "object_coherence"}) {
        ASSERT_TRUE(j.contains(key)) << key << " missing in " << j.dump();
        EXPECT_TRUE(j[key].is_number()) << key << " = " << j[key].dump();
    }
    ASSERT_TRUE(j.contains("cache")) << j.dump();
    ASSERT_TRUE(j["cache"].is_string()) << j["cache"].dump();
    const std::string cache = j["cache"];
    EXPECT_TRUE(cache == "hit" || cache == "miss" || cache == "off") << cache;
    ASSERT_TRUE(j.contains("load_seconds")) << j.dump();
    EXPECT_TRUE(j["load_seconds"].is_null() || j["load_seconds"].is_number())
        << j["load_seconds"].dump();
}

// The statistics of the tree itself, which a cache hit must reproduce exactly.
json tree_stats(const json& j) {
    return {{"triangles", j["triangles"]}, {"nodes", j["nodes"]},
            {"depth", j["depth"]},         {"sah_cost", j["sah_cost"]},
            {"object_coherence", j["object_coherence"]}};
}

// ---- hierarchy --json --------------------------------------------------------------------

using CliHierarchy = CliTest;

TEST_F(CliHierarchy, JsonOutputHasTheContractKeys) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("furnished_room", scene));
    json j;
    ProcessResult r;
    ASSERT_NO_FATAL_FAILURE(hierarchy_json({scene.string()}, j, &r));
    ASSERT_NO_FATAL_FAILURE(expect_contract_keys(j));

    // The GLB round trip keeps every generated triangle, and none is degenerate.
    const size_t expected = make_furnished_room().triangle_count();
    const uint64_t n = j["triangles"];
    EXPECT_EQ(n, expected);
    EXPECT_EQ(j["dropped_triangles"].get<uint64_t>(), 0u);
    // A binary tree with one triangle per leaf has 2n - 1 nodes.
    const uint64_t nodes = j["nodes"];
    EXPECT_EQ(nodes, 2 * n - 1);
    EXPECT_EQ(n, nodes / 2 + 1);
    // No binary tree over n leaves is shallower than log2(n) edges, none deeper than n - 1.
    const uint64_t depth = j["depth"];
    EXPECT_GE(double(depth), std::ceil(std::log2(double(n))));
    EXPECT_LT(depth, n);
    // No cache asked for: "off", nothing loaded.
    EXPECT_EQ(j["cache"], "off");
    EXPECT_TRUE(j["load_seconds"].is_null()) << j["load_seconds"].dump();
    // SAH cost relative to the root's: every ray that hits the root box pays at least the root.
    EXPECT_GE(j["sah_cost"].get<double>(), 1.0);
    EXPECT_GE(j["build_seconds"].get<double>(), 0.0);
    const double coherence = j["object_coherence"];
    EXPECT_GT(coherence, 0.0);
    EXPECT_LE(coherence, 1.0);
    // Progress went to stderr (and, by the strict parse above, not to stdout).
    EXPECT_FALSE(r.err.empty());
}

TEST_F(CliHierarchy, TextOutputAndQuiet) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("furnished_room", scene));
    const ProcessResult text = run({"hierarchy", scene.string()});
    ASSERT_EQ(text.exit_code, 0) << describe(text);
    EXPECT_TRUE(contains(text.out, std::to_string(make_furnished_room().triangle_count())))
        << text.out;
    EXPECT_FALSE(text.out.starts_with("{")) << "JSON without --json:\n" << text.out;

    const ProcessResult quiet = run({"hierarchy", scene.string(), "--json", "--quiet"});
    ASSERT_EQ(quiet.exit_code, 0) << describe(quiet);
    EXPECT_EQ(quiet.err, "") << "--quiet still wrote to stderr";
    EXPECT_TRUE(json::accept(quiet.out)) << quiet.out;
}

// ---- the cache ---------------------------------------------------------------------------

using CliCache = CliTest;

TEST_F(CliCache, MissThenHitThenRebuildsADamagedFile) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("furnished_room", scene));
    const fs::path cache = path("cache dir");
    const std::vector<std::string> args{scene.string(), "--cache-dir", cache.string()};

    json first;
    ASSERT_NO_FATAL_FAILURE(hierarchy_json(args, first));
    ASSERT_NO_FATAL_FAILURE(expect_contract_keys(first));
    EXPECT_EQ(first["cache"], "miss");
    EXPECT_TRUE(first["load_seconds"].is_null()) << first["load_seconds"].dump();
    const std::vector<fs::path> files = cache_files(cache);
    ASSERT_EQ(files.size(), 1u) << "expected one .cbh file in " << cache;
    const fs::path file = files[0];
    const std::vector<uint8_t> original = read_bytes(file);
    ASSERT_GT(original.size(), 160u) << "shorter than the header of cluster_cache.h";

    json second;
    ASSERT_NO_FATAL_FAILURE(hierarchy_json(args, second));
    EXPECT_EQ(second["cache"], "hit");
    ASSERT_TRUE(second["load_seconds"].is_number()) << second["load_seconds"].dump();
    EXPECT_GE(second["load_seconds"].get<double>(), 0.0);
    EXPECT_EQ(tree_stats(second), tree_stats(first));
    EXPECT_EQ(cache_files(cache).size(), 1u);

    // One flipped byte in the payload: the checksum catches it, the tool warns, naming the file,
    // rebuilds, and replaces the file with a good one.
    std::vector<uint8_t> damaged = original;
    damaged[damaged.size() / 2] ^= 0x5a;
    ASSERT_NO_FATAL_FAILURE(write_bytes(file, damaged));
    json third;
    ProcessResult r;
    ASSERT_NO_FATAL_FAILURE(hierarchy_json(args, third, &r));
    EXPECT_EQ(third["cache"], "miss");
    EXPECT_TRUE(third["load_seconds"].is_null());
    EXPECT_EQ(tree_stats(third), tree_stats(first));
    EXPECT_TRUE(contains(r.err, "warning")) << r.err;
    EXPECT_TRUE(contains(r.err, file.string())) << "warning does not name " << file << ":\n"
                                                << r.err;
    EXPECT_EQ(read_bytes(file), original) << "the damaged file was not replaced by the rebuild";

    json fourth;
    ASSERT_NO_FATAL_FAILURE(hierarchy_json(args, fourth, &r));
    EXPECT_EQ(fourth["cache"], "hit");
    EXPECT_EQ(tree_stats(fourth), tree_stats(first));
    EXPECT_FALSE(contains(r.err, "warning")) << r.err;
}

TEST_F(CliCache, OtherDamageIsAMissToo) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("cornell_box", scene));
    const fs::path cache = path("cache");
    const std::vector<std::string> args{scene.string(), "--cache-dir", cache.string()};
    json j;
    ASSERT_NO_FATAL_FAILURE(hierarchy_json(args, j));
    ASSERT_EQ(cache_files(cache).size(), 1u);
    const fs::path file = cache_files(cache)[0];
    const std::vector<uint8_t> original = read_bytes(file);

    struct Damage {
        const char* what;
        std::vector<uint8_t> bytes;
    };
    std::vector<uint8_t> truncated(original.begin(), original.end() - 1);
    std::vector<uint8_t> trailing = original;
    trailing.push_back(0);
    std::vector<uint8_t> header_only(original.begin(), original.begin() + 160);
    const Damage damages[] = {
        {"empty", {}},
        {"last byte cut off", truncated},
        {"a trailing byte", trailing},
        {"header only", header_only},
    };
    for (const Damage& d : damages) {
        SCOPED_TRACE(d.what);
        ASSERT_NO_FATAL_FAILURE(write_bytes(file, d.bytes));
        ProcessResult r;
        ASSERT_NO_FATAL_FAILURE(hierarchy_json(args, j, &r));
        EXPECT_EQ(j["cache"], "miss");
        EXPECT_TRUE(contains(r.err, file.string())) << r.err;
        EXPECT_EQ(read_bytes(file), original);
    }
}

TEST_F(CliCache, UnusableCacheDirIsOnlyAWarning) {
    // cluster_cache.h: failing to store the hierarchy must not fail the command.
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("cornell_box", scene));
    const fs::path not_a_dir = path("a file");
    ASSERT_NO_FATAL_FAILURE(write_bytes(not_a_dir, {'x'}));
    json j;
    ProcessResult r;
    ASSERT_NO_FATAL_FAILURE(
        hierarchy_json({scene.string(), "--cache-dir", not_a_dir.string()}, j, &r));
    EXPECT_EQ(j["cache"], "miss");
    EXPECT_EQ(j["nodes"].get<uint64_t>(), 2 * make_cornell_box().triangle_count() - 1);
    EXPECT_TRUE(contains(r.err, "warning")) << r.err;
    EXPECT_TRUE(contains(r.err, not_a_dir.string())) << r.err;
}

TEST_F(CliCache, ThreadCountDoesNotChangeTheHierarchy) {
    // Both scenes are above the builder's parallel cutoff (4096 triangles), so more than one
    // thread really splits the work; the architectural one splits several times.
    fs::path room, building;
    ASSERT_NO_FATAL_FAILURE(sample("furnished_room", room));
    ASSERT_NO_FATAL_FAILURE(sample("architectural", building, {"--triangles", "30000"}));
    for (const fs::path& scene : {room, building}) {
        SCOPED_TRACE(scene.filename().string());
        std::vector<json> results;
        std::vector<std::vector<uint8_t>> files;
        for (const char* threads : {"1", "2", "0"}) {
            const fs::path cache = path(scene.stem().string() + " threads " + threads);
            json j;
            ASSERT_NO_FATAL_FAILURE(hierarchy_json(
                {scene.string(), "--threads", threads, "--cache-dir", cache.string()}, j));
            EXPECT_EQ(j["cache"], "miss");
            results.push_back(j);
            const std::vector<fs::path> cbh = cache_files(cache);
            ASSERT_EQ(cbh.size(), 1u) << cache;
            files.push_back(read_bytes(cbh[0]));
        }
        for (size_t i = 1; i < results.size(); ++i) {
            EXPECT_EQ(tree_stats(results[i]), tree_stats(results[0])) << "run " << i;
            EXPECT_TRUE(files[i] == files[0]) << "run " << i << ": the .cbh files differ";
        }
    }
}

// ---- bad input and usage -----------------------------------------------------------------

using CliBadInput = CliTest;

TEST_F(CliBadInput, OutOfRangeIndexIsLocated) {
    GltfBuilder b;
    const int positions = b.add_positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    const int indices = b.add_indices({0, 1, 9});
    const int mesh = b.add_mesh(positions, indices);
    b.set_scene({b.add_node({{"mesh", mesh}})});
    const fs::path scene = path("bad index.glb");
    ASSERT_NO_FATAL_FAILURE(write_bytes(scene, b.glb()));

    for (const bool as_json : {false, true}) {
        SCOPED_TRACE(as_json ? "--json" : "text");
        std::vector<std::string> args{"hierarchy", scene.string()};
        if (as_json) args.push_back("--json");
        const ProcessResult r = run(args);
        EXPECT_EQ(r.exit_code, 2) << describe(r);
        EXPECT_TRUE(contains(r.err, "meshes[0].primitives[0].indices: index 9 >= vertex count 3"))
            << r.err;
        EXPECT_EQ(r.out, "");
    }
}

TEST_F(CliBadInput, NoTrianglesLeft) {
    // Every triangle degenerate: dropped on import, so there is nothing to build over.
    GltfBuilder b;
    const int positions = b.add_positions({{1, 1, 1}, {1, 1, 1}, {1, 1, 1}});
    const int mesh = b.add_mesh(positions);
    b.set_scene({b.add_node({{"mesh", mesh}})});
    const fs::path scene = path("degenerate.glb");
    ASSERT_NO_FATAL_FAILURE(write_bytes(scene, b.glb()));
    const ProcessResult r = run({"hierarchy", scene.string(), "--json"});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_TRUE(contains(r.err, scene.string())) << r.err;
    EXPECT_EQ(r.out, "");
}

TEST_F(CliBadInput, MissingFileIsNamed) {
    const fs::path scene = path("no such scene.glb");
    const ProcessResult r = run({"hierarchy", scene.string(), "--json"});
    EXPECT_NE(r.exit_code, 0) << describe(r);
    EXPECT_LT(r.exit_code, 128) << "killed by a signal: " << describe(r);
    EXPECT_TRUE(contains(r.err, scene.string())) << r.err;
    EXPECT_EQ(r.out, "");
}

TEST_F(CliBadInput, NotGltfIsBadInput) {
    GltfBuilder b;
    b.add_mesh(b.add_positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}));
    const std::vector<uint8_t> glb = b.glb();
    struct Case {
        const char* name;
        std::vector<uint8_t> bytes;
    };
    const std::string text = "this is not a glTF file\n";
    const Case cases[] = {
        {"text.glb", {text.begin(), text.end()}},
        {"text.gltf", {text.begin(), text.end()}},
        {"empty.glb", {}},
        {"truncated.glb", {glb.begin(), glb.begin() + 20}},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const fs::path scene = path(c.name);
        ASSERT_NO_FATAL_FAILURE(write_bytes(scene, c.bytes));
        const ProcessResult r = run({"hierarchy", scene.string(), "--json"});
        EXPECT_EQ(r.exit_code, 2) << describe(r);
        EXPECT_TRUE(contains(r.err, "clusterbake: ")) << r.err;
        EXPECT_EQ(r.out, "");
    }
}

TEST_F(CliBadInput, UsageErrors) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("cornell_box", scene));
    struct Case {
        std::vector<std::string> args;
        const char* in_stderr;  // besides "usage:"
    };
    const Case cases[] = {
        {{}, "usage: clusterbake COMMAND"},
        {{"frobnicate"}, "frobnicate"},
        {{"hierarchy"}, "SCENE"},
        {{"hierarchy", scene.string(), "--frobnicate"}, "--frobnicate"},
        {{"hierarchy", scene.string(), "--threads"}, "--threads"},
        {{"hierarchy", scene.string(), "--threads", "two"}, "--threads"},
        {{"hierarchy", scene.string(), "--threads", "-1"}, "--threads"},
        {{"hierarchy", scene.string(), "--levels", "10,,12"}, "--levels"},
        {{"hierarchy", scene.string(), "--cache-dir"}, "--cache-dir"},
        {{"hierarchy", scene.string(), scene.string()}, "SCENE"},
        {{"sample", "cornell_box"}, "OUT.glb"},
        {{"sample", "architectural", path("a.glb").string(), "--triangles", "10"}, "--triangles"},
    };
    for (const Case& c : cases) expect_usage_error(c.args, "usage:", c.in_stderr);
    // --help is not an error: usage on stdout, exit 0.
    for (const char* command : {"hierarchy", "sample"}) {
        const ProcessResult r = run({command, "--help"});
        EXPECT_EQ(r.exit_code, 0) << describe(r);
        EXPECT_TRUE(contains(r.out, std::string("usage: clusterbake ") + command)) << r.out;
    }
}

// ---- the picture -------------------------------------------------------------------------

// Width and height from a PNG's IHDR chunk (big-endian, right after the 8-byte signature and the
// chunk's length and type); false when the bytes are no PNG.
bool png_size(const std::vector<uint8_t>& png, uint32_t& width, uint32_t& height) {
    static const uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (png.size() < 33 || !std::equal(kSignature, kSignature + 8, png.begin())) return false;
    if (std::string(png.begin() + 12, png.begin() + 16) != "IHDR") return false;
    auto be32 = [&](size_t at) {
        return uint32_t(png[at]) << 24 | uint32_t(png[at + 1]) << 16 |
               uint32_t(png[at + 2]) << 8 | uint32_t(png[at + 3]);
    };
    if (be32(8) != 13) return false;  // IHDR's length is fixed
    width = be32(16);
    height = be32(20);
    return true;
}

using CliPicture = CliTest;

TEST_F(CliPicture, WritesThePanelGrid) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("furnished_room", scene));
    // hierarchy_picture.h: 640 x 480 panels, 3 per row, plus the shaded panel, with a few pixels
    // of gap around each; so 5 levels make a 3 x 2 grid and 2 levels a 3 x 1 row.
    struct Case {
        const char* levels;
        uint32_t rows;
    };
    for (const Case c : {Case{"10,12,14,16,18", 2}, Case{"4,8", 1}}) {
        SCOPED_TRACE(c.levels);
        const fs::path picture = path(std::string("levels ") + c.levels + ".png");
        json j;
        ASSERT_NO_FATAL_FAILURE(hierarchy_json(
            {scene.string(), "--levels", c.levels, "--picture", picture.string()}, j));
        ASSERT_TRUE(j.contains("picture")) << j.dump();
        EXPECT_EQ(j["picture"], picture.string());
        ASSERT_TRUE(fs::is_regular_file(picture)) << picture;
        uint32_t width = 0, height = 0;
        ASSERT_TRUE(png_size(read_bytes(picture), width, height)) << picture << " is no PNG";
        EXPECT_GE(width, 3u * 640);
        EXPECT_LT(width, 3u * 640 + 64) << "gaps only";
        EXPECT_GE(height, c.rows * 480);
        EXPECT_LT(height, c.rows * 480 + 64) << "gaps only";
    }
}

TEST_F(CliPicture, UnwritablePathFails) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(sample("cornell_box", scene));
    const fs::path picture = path("no such dir") / "out.png";
    const ProcessResult r =
        run({"hierarchy", scene.string(), "--picture", picture.string(), "--json"});
    EXPECT_NE(r.exit_code, 0) << describe(r);
    EXPECT_LT(r.exit_code, 128) << describe(r);
    EXPECT_TRUE(contains(r.err, picture.string())) << r.err;
    EXPECT_EQ(r.out, "") << "a result printed although the picture failed";
}

// ---- scenes ------------------------------------------------------------------------------

using CliSharedScene = CliTest;

TEST_F(CliSharedScene, CornellBox) {
    const fs::path scene =
        fs::path(CLUSTERBAKE_SHARED_SCENES) / "cornell_box_mcguire" / "CornellBox-Original.gltf";
    if (!fs::is_regular_file(scene)) GTEST_SKIP() << "shared scene missing: " << scene;
    json j;
    ASSERT_NO_FATAL_FAILURE(hierarchy_json({scene.string()}, j));
    ASSERT_NO_FATAL_FAILURE(expect_contract_keys(j));
    EXPECT_EQ(j["triangles"].get<uint64_t>(), 32u);  // ../shared/scenes/README.md
    EXPECT_EQ(j["dropped_triangles"].get<uint64_t>(), 0u);
    // Every material is doubleSided: the hierarchy is the solver's, over each triangle and its
    // twin (two_sided.h), as a bake builds it.
    EXPECT_EQ(j["double_sided_twins"].get<uint64_t>(), 32u);
    EXPECT_EQ(j["solver_triangles"].get<uint64_t>(), 64u);
    EXPECT_EQ(j["nodes"].get<uint64_t>(), 127u);
}

using CliSample = CliTest;

TEST_F(CliSample, WritesTheGeneratedScenes) {
    struct Case {
        const char* name;
        std::vector<std::string> extra;
        size_t triangles;
    };
    const Case cases[] = {
        {"cornell_box", {}, make_cornell_box().triangle_count()},
        {"furnished_room", {}, make_furnished_room().triangle_count()},
        {"architectural",
         {"--triangles", "5000"},
         make_architectural_scene(5000, 1).triangle_count()},
        {"architectural", {"--triangles", "5000", "--seed", "7"},
         make_architectural_scene(5000, 7).triangle_count()},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        fs::path scene;
        ASSERT_NO_FATAL_FAILURE(sample(c.name, scene, c.extra));
        const std::vector<uint8_t> bytes = read_bytes(scene);
        ASSERT_GE(bytes.size(), 12u);
        EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + 4), "glTF");
        json j;
        ASSERT_NO_FATAL_FAILURE(hierarchy_json({scene.string()}, j));
        EXPECT_EQ(j["triangles"].get<uint64_t>(), c.triangles);
        EXPECT_EQ(j["dropped_triangles"].get<uint64_t>(), 0u);
        if (std::string(c.name) == "architectural") {
            // scene_generators.h: within 10% of the target for targets >= 5,000.
            EXPECT_NEAR(double(c.triangles), 5000.0, 500.0);
        }
    }
}

TEST_F(CliSample, UnknownNameIsAUsageError) {
    const fs::path out = path("teapot.glb");
    const ProcessResult r = run({"sample", "teapot", out.string()});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_TRUE(contains(r.err, "teapot")) << r.err;
    EXPECT_TRUE(contains(r.err, "usage:")) << r.err;
    EXPECT_FALSE(fs::exists(out)) << "a file was written for an unknown sample";
}

TEST_F(CliSample, UnwritableOutputFails) {
    const fs::path out = path("no such dir") / "room.glb";
    const ProcessResult r = run({"sample", "furnished_room", out.string()});
    EXPECT_NE(r.exit_code, 0) << describe(r);
    EXPECT_LT(r.exit_code, 128) << describe(r);
    EXPECT_TRUE(contains(r.err, out.string())) << r.err;
}

}  // namespace
}  // namespace clusterbake
