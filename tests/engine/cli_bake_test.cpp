// `clusterbake bake`, run as a real subprocess (run_process.h): the output GLB (COLOR_0 and
// _IRRADIANCE on every primitive, sized like its POSITION), the --report keys and stages, the
// "no light" and unknown-material errors, usage errors, and the shared Cornell box with its
// light set by --emission. The binary comes from $CLUSTERBAKE_CLI (set by CMake for every ctest
// test), else from beside the test binary; the tests skip when neither exists.
//
// Every test works in its own temporary directory whose name contains a space.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <tiny_gltf.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "clusterbake/radiosity.h"
#include "clusterbake/vec.h"
#include "cli_fixture.h"
#include "run_process.h"

namespace clusterbake {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::ProcessResult;
using testing::contains;
using testing::describe;
using testing::read_text;
using testing::run_process;

// The generated Cornell box bakes in well under a second; only a hang trips this.
constexpr std::chrono::seconds kTimeout{60};

// A FLOAT VEC3 accessor's values (the exporter writes _IRRADIANCE, and COLOR_0 by default, so).
std::vector<Vec3f> read_float_vec3(const tinygltf::Model& m, int index) {
    const tinygltf::Accessor& a = m.accessors[size_t(index)];
    EXPECT_EQ(a.type, TINYGLTF_TYPE_VEC3);
    EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
    if (a.type != TINYGLTF_TYPE_VEC3 || a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT ||
        a.bufferView < 0)
        return {};
    const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
    const size_t stride = v.byteStride ? v.byteStride : 12;
    const std::vector<unsigned char>& data = m.buffers[size_t(v.buffer)].data;
    EXPECT_LE(v.byteOffset + a.byteOffset + stride * (a.count - 1) + 12, data.size());
    if (a.count == 0 || v.byteOffset + a.byteOffset + stride * (a.count - 1) + 12 > data.size())
        return {};
    std::vector<Vec3f> out(a.count);
    for (size_t i = 0; i < a.count; ++i)
        std::memcpy(&out[i], data.data() + v.byteOffset + a.byteOffset + i * stride, 12);
    return out;
}

int attribute(const tinygltf::Primitive& p, const std::string& name) {
    const auto it = p.attributes.find(name);
    return it == p.attributes.end() ? -1 : it->second;
}

class CliBakeTest : public testing::CliFixture {
protected:
    CliBakeTest() : CliFixture("bake", kTimeout) {}

    // `clusterbake sample cornell_box` into the temporary directory.
    void cornell_box(fs::path& out) const {
        out = path("cornell box.glb");
        const ProcessResult r = run({"sample", "cornell_box", out.string()});
        ASSERT_EQ(r.exit_code, 0) << describe(r);
        ASSERT_TRUE(fs::is_regular_file(out)) << out;
    }

};

void load_glb(const fs::path& file, tinygltf::Model& model) {
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, file.string()))
        << file << ": " << err;
}

json load_json(const fs::path& file) {
    std::ifstream in(file);
    const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    return json::parse(text, nullptr, /*allow_exceptions=*/false);
}

// Every primitive of every mesh has COLOR_0 and _IRRADIANCE, one value per POSITION; the
// irradiance is finite and >= 0, COLOR_0 in [0, 1]. `largest`: the largest irradiance channel.
void check_baked_attributes(const tinygltf::Model& model, float* largest_out = nullptr) {
    float largest = 0.0f;
    EXPECT_FALSE(model.meshes.empty());
    for (size_t m = 0; m < model.meshes.size(); ++m) {
        for (size_t p = 0; p < model.meshes[m].primitives.size(); ++p) {
            SCOPED_TRACE("meshes[" + std::to_string(m) + "].primitives[" + std::to_string(p) +
                         "]");
            const tinygltf::Primitive& prim = model.meshes[m].primitives[p];
            const int position = attribute(prim, "POSITION");
            const int color = attribute(prim, "COLOR_0");
            const int irradiance = attribute(prim, "_IRRADIANCE");
            ASSERT_GE(position, 0);
            ASSERT_GE(color, 0) << "no COLOR_0";
            ASSERT_GE(irradiance, 0) << "no _IRRADIANCE";
            const size_t vertices = model.accessors[size_t(position)].count;
            EXPECT_EQ(model.accessors[size_t(color)].count, vertices);
            EXPECT_EQ(model.accessors[size_t(irradiance)].count, vertices);
            const std::vector<Vec3f> h = read_float_vec3(model, irradiance);
            ASSERT_EQ(h.size(), vertices);
            for (size_t i = 0; i < h.size(); ++i) {
                ASSERT_TRUE(is_finite(h[i])) << "vertex " << i << ": " << h[i];
                for (int c = 0; c < 3; ++c) ASSERT_GE(h[i][c], 0.0f) << "vertex " << i;
                largest = std::max(largest, max_component(h[i]));
            }
            for (const Vec3f& c : read_float_vec3(model, color))
                for (int k = 0; k < 3; ++k) {
                    EXPECT_GE(c[k], 0.0f);
                    EXPECT_LE(c[k], 1.0f);
                }
        }
    }
    if (largest_out) *largest_out = largest;
}

const json* find_stage(const json& report, const std::string& name) {
    for (const json& s : report["stages"])
        if (s.is_object() && s.value("name", "") == name) return &s;
    return nullptr;
}

// ---- the generated Cornell box --------------------------------------------------------------

using CliBake = CliBakeTest;

TEST_F(CliBake, BakesTheCornellBoxWithAReport) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const fs::path out = path("baked box.glb");
    const fs::path report_file = path("bake report.json");
    const ProcessResult r =
        run({"bake", scene.string(), "-o", out.string(), "--eps", "0.05", "--report",
             report_file.string()});
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    EXPECT_EQ(r.out, "") << "bake prints nothing on stdout";
    EXPECT_TRUE(contains(r.err, "baked")) << "no summary line:\n" << r.err;
    EXPECT_TRUE(contains(r.err, out.string())) << r.err;

    tinygltf::Model model;
    ASSERT_NO_FATAL_FAILURE(load_glb(out, model));
    float largest = 0.0f;
    ASSERT_NO_FATAL_FAILURE(check_baked_attributes(model, &largest));
    EXPECT_GT(largest, 0.0f) << "the light reached no vertex";

    const json report = load_json(report_file);
    ASSERT_TRUE(report.is_object()) << report_file << " is no JSON object";
    for (const char* key : {"triangles", "stages", "links", "elements", "sweeps", "shadow_rays",
                            "final_change", "peak_rss_mb", "eps", "output"})
        EXPECT_TRUE(report.contains(key)) << key << " missing in " << report.dump();
    ASSERT_TRUE(report["stages"].is_array()) << report.dump();
    // Each stage's peak memory as it ended: never less than the last one's, from the bake's own
    // stages on (the import's is stamped when the bake begins, after the hierarchy's stages).
    double peak = 0.0;
    bool bake_stages = false;
    for (const json& s : report["stages"]) {
        ASSERT_TRUE(s.is_object()) << s.dump();
        EXPECT_TRUE(s["name"].is_string()) << s.dump();
        EXPECT_TRUE(s["ran"].is_boolean()) << s.dump();
        EXPECT_TRUE(s["seconds"].is_number()) << s.dump();
        ASSERT_TRUE(s["why"].is_string()) << s.dump();
        EXPECT_FALSE(s["why"].get<std::string>().empty()) << s.dump();
        ASSERT_TRUE(s.contains("peak_rss_mb") && s["peak_rss_mb"].is_number()) << s.dump();
        const double stage_peak = s["peak_rss_mb"].get<double>();
        if (!s["ran"].get<bool>()) {
            EXPECT_EQ(stage_peak, 0.0) << s.dump();
            continue;
        }
        EXPECT_GT(stage_peak, 0.0) << s.dump();
        bake_stages = bake_stages || s["name"] == "visibility";
        if (bake_stages) {
            EXPECT_GE(stage_peak, peak) << s.dump();
        }
        peak = std::max(peak, stage_peak);
    }
    EXPECT_LE(peak, report["peak_rss_mb"].get<double>());
    for (const char* name : {"import", "build", "solve", "export"}) {
        const json* stage = find_stage(report, name);
        ASSERT_NE(stage, nullptr) << "no stage " << name << " in " << report.dump();
        EXPECT_TRUE((*stage)["ran"].get<bool>()) << stage->dump();
    }
    EXPECT_GT(report["triangles"].get<double>(), 0.0);
    EXPECT_GT(report["links"].get<double>(), 0.0);
    EXPECT_GT(report["elements"].get<double>(), 0.0);
    EXPECT_GT(report["sweeps"].get<double>(), 0.0);
    EXPECT_GT(report["shadow_rays"].get<double>(), 0.0) << "Embree was not used";
    EXPECT_GT(report["peak_rss_mb"].get<double>(), 1.0);
    EXPECT_EQ(report["eps"].get<double>(), 0.05);  // the flag's
    EXPECT_EQ(report["output"], "lighting");
}

TEST_F(CliBake, CacheHitSkipsTheBuildAndRadianceOutput) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const fs::path cache = path("cache dir");
    const fs::path out = path("out.glb");
    const fs::path report_file = path("report.json");
    const std::vector<std::string> args{
        "bake",    scene.string(),       "-o",          out.string(), "--cache-dir",
        cache.string(), "--report", report_file.string(), "--output", "radiance",
        "--eps", "0.05", "--quiet"};
    for (const bool hit : {false, true}) {
        SCOPED_TRACE(hit ? "second run" : "first run");
        const ProcessResult r = run(args);
        ASSERT_EQ(r.exit_code, 0) << describe(r);
        EXPECT_EQ(r.err, "") << "--quiet still wrote to stderr";
        const json report = load_json(report_file);
        ASSERT_TRUE(report.is_object());
        const json* build = find_stage(report, "build");
        const json* load = find_stage(report, "load");
        ASSERT_NE(build, nullptr) << report.dump();
        ASSERT_NE(load, nullptr) << report.dump();
        EXPECT_EQ((*build)["ran"].get<bool>(), !hit) << build->dump();
        EXPECT_EQ((*load)["ran"].get<bool>(), hit) << load->dump();
        EXPECT_TRUE(contains((*build)["why"].get<std::string>(), hit ? "cache hit" : "cache miss"))
            << build->dump();
        EXPECT_EQ(report["output"], "radiance");
        EXPECT_EQ(report["eps"].get<double>(), 0.05);
        tinygltf::Model model;
        ASSERT_NO_FATAL_FAILURE(load_glb(out, model));
        ASSERT_NO_FATAL_FAILURE(check_baked_attributes(model));
    }
}

// `hierarchy --cache-dir` and `bake --cache-dir` share one file even when every material is
// doubleSided: both build the hierarchy over the solver's geometry, twins included.
TEST_F(CliBake, HierarchyAndBakeShareTheCacheFileOfADoubleSidedScene) {
    const fs::path scene =
        fs::path(CLUSTERBAKE_SHARED_SCENES) / "cornell_box_mcguire" / "CornellBox-Original.gltf";
    if (!fs::is_regular_file(scene)) GTEST_SKIP() << "shared scene missing: " << scene;
    const fs::path cache = path("cache");
    const ProcessResult h = run({"hierarchy", scene.string(), "--cache-dir", cache.string(),
                                 "--json", "--quiet"});
    ASSERT_EQ(h.exit_code, 0) << describe(h);
    const json hierarchy = json::parse(h.out);
    EXPECT_EQ(hierarchy["cache"], "miss");
    EXPECT_GT(hierarchy["double_sided_twins"].get<uint64_t>(), 0u);
    const fs::path out = path("out.glb");
    const fs::path report_file = path("report.json");
    const ProcessResult b =
        run({"bake", scene.string(), "-o", out.string(), "--emission", "Light=17,12,4", "--eps",
             "0.1", "--cache-dir", cache.string(), "--report", report_file.string(), "--quiet"});
    ASSERT_EQ(b.exit_code, 0) << describe(b);
    const json report = load_json(report_file);
    EXPECT_EQ(report["hierarchy_cache"], "hit") << report.dump();
    const json* load = find_stage(report, "load");
    ASSERT_NE(load, nullptr);
    EXPECT_TRUE(contains((*load)["why"].get<std::string>(),
                         hierarchy["cache_file"].get<std::string>()))
        << load->dump() << " vs " << hierarchy["cache_file"];
}

// Output paths are checked before any work: none may be the input, and their directories must
// exist; nothing is built or written when one is wrong.
TEST_F(CliBake, BadOutputPathsFailBeforeAnyWork) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const std::string before = read_text(scene);
    const fs::path cache = path("cache");
    struct Case {
        std::vector<std::string> flags;
        const char* message;
    };
    const Case cases[] = {
        {{"-o", scene.string()}, "is the input scene"},
        {{"-o", path("no such dir/out.glb").string()}, "does not exist"},
        {{"-o", path("out.glb").string(), "--report", path("missing/r.json").string()},
         "--report"},
        {{"-o", path("out.glb").string(), "--preview", path("out.glb").string()},
         "also given to -o"},
    };
    for (const Case& c : cases) {
        std::vector<std::string> args{"bake", scene.string(), "--cache-dir", cache.string()};
        args.insert(args.end(), c.flags.begin(), c.flags.end());
        const ProcessResult r = run(args);
        EXPECT_EQ(r.exit_code, 2) << describe(r);
        EXPECT_TRUE(contains(r.err, c.message)) << r.err;
        EXPECT_FALSE(fs::exists(cache)) << "work was done before the paths were checked";
        EXPECT_FALSE(fs::exists(path("out.glb")));
    }
    EXPECT_EQ(read_text(scene), before) << "the input was changed";
}

// One emitting triangle in a .gltf beside its .bin, for the bad-input rows below; `edit` changes
// the document first.
fs::path write_triangle_scene(const fs::path& dir, const std::string& name,
                              const std::function<void(json&)>& edit = {}) {
    const float corners[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    std::ofstream(dir / "tri.bin", std::ios::binary)
        .write(reinterpret_cast<const char*>(corners), 36);
    json doc = {
        {"asset", {{"version", "2.0"}}}, {"scene", 0}, {"scenes", {{{"nodes", {0}}}}},
        {"nodes", {{{"mesh", 0}}}},
        {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}, {"material", 0}}}}}}},
        {"materials", {{{"emissiveFactor", {1, 1, 1}}}}},
        {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", 3},
                        {"type", "VEC3"}, {"min", {0, 0, 0}}, {"max", {1, 1, 0}}}}},
        {"bufferViews", {{{"buffer", 0}, {"byteLength", 36}}}},
        {"buffers", {{{"uri", "tri.bin"}, {"byteLength", 36}}}}};
    if (edit) edit(doc);
    const fs::path file = dir / (name + ".gltf");
    std::ofstream(file) << doc.dump();
    return file;
}

// A .gltf's buffer URIs stay inside its folder: "../" (also percent-encoded, also through a
// symbolic link) is refused unless --allow-external-uris; absolute paths and file: URIs always,
// as absolute. Each refusal is bad input (exit 2), names the scene and the field, and happens
// before any output exists.
TEST_F(CliBake, BufferUrisOutsideTheScenesFolderAreRefused) {
    const fs::path scene_dir = path("scene");
    fs::create_directories(scene_dir);
    const float corners[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    std::ofstream(path("outside.bin"), std::ios::binary)
        .write(reinterpret_cast<const char*>(corners), 36);
    fs::create_symlink(path("outside.bin"), scene_dir / "link.bin");
    auto write_scene = [&](const std::string& name, const std::string& uri) {
        return write_triangle_scene(scene_dir, name,
                                    [&](json& doc) { doc["buffers"][0]["uri"] = uri; });
    };
    struct Case {
        const char* name;
        const char* uri;
        const char* message;
    };
    const Case refused[] = {
        {"up", "../outside.bin", "resolves outside the scene's folder"},
        {"passwd", "../../../../../../etc/passwd", "resolves outside the scene's folder"},
        {"encoded", "%2e%2e/outside.bin", "resolves outside the scene's folder"},
        {"link", "link.bin", "resolves outside the scene's folder"},
        {"file", "file:///etc/passwd", "absolute URI"},
        {"absolute", "/etc/passwd", "absolute URI"},
    };
    const fs::path out = path("out.glb");
    for (const Case& c : refused) {
        SCOPED_TRACE(c.name);
        const fs::path scene = write_scene(c.name, c.uri);
        const ProcessResult r = run({"bake", scene.string(), "-o", out.string(), "--eps", "0.5"});
        EXPECT_EQ(r.exit_code, 2) << describe(r);
        EXPECT_TRUE(contains(r.err, c.message)) << r.err;
        EXPECT_TRUE(contains(r.err, "buffers[0].uri")) << r.err;
        EXPECT_TRUE(contains(r.err, scene.string())) << r.err;
        EXPECT_FALSE(fs::exists(out));
    }
    // Inside the folder it bakes; with the flag, "../" does too, an absolute path never.
    const ProcessResult ok = run({"bake", write_scene("ok", "tri.bin").string(), "-o",
                                  out.string(), "--eps", "0.5", "--quiet"});
    EXPECT_EQ(ok.exit_code, 0) << describe(ok);
    // URIs are judged as tinygltf opens them ('+' a space, %XY a byte): "my+scene.bin" is the
    // file "my scene.bin", which is there.
    fs::copy_file(scene_dir / "tri.bin", scene_dir / "my scene.bin");
    const ProcessResult plus = run({"bake", write_scene("plus", "my+scene.bin").string(), "-o",
                                    out.string(), "--eps", "0.5", "--quiet"});
    EXPECT_EQ(plus.exit_code, 0) << describe(plus);
    const ProcessResult allowed = run({"bake", write_scene("up", "../outside.bin").string(), "-o",
                                       out.string(), "--eps", "0.5", "--quiet",
                                       "--allow-external-uris"});
    EXPECT_EQ(allowed.exit_code, 0) << describe(allowed);
    const ProcessResult still = run({"bake", write_scene("absolute", "/etc/passwd").string(), "-o",
                                     out.string(), "--eps", "0.5", "--allow-external-uris"});
    EXPECT_EQ(still.exit_code, 2) << describe(still);
}

// A scene beyond the scales the engine computes correctly (scene.h: kMinSceneExtent,
// kMaxSceneExtent, kMaxSceneCoordinate) is bad input that names its extent and the range;
// before, 1e18 aborted in Embree, 1e19 baked 67% too bright and 1e20 hung.
TEST_F(CliBake, ExtremeScalesAreBadInputNamingTheExtent) {
    struct Case {
        const char* name;
        double scale, offset;
        const char* message;  // empty: bakes
    };
    const Case cases[] = {
        {"tiny", 1e-12, 0.0, "extent (bounding-box diagonal) is 1.41e-12"},
        {"huge", 1e12, 0.0, "extent (bounding-box diagonal) is 1.41e+12"},
        {"embree", 1e18, 0.0, "extent"},
        {"overflow", 1e20, 0.0, "extent"},
        {"far", 1.0, 1e13, "coordinate of 1e+13"},
        {"small", 1e-8, 0.0, ""},
        {"large", 1e10, 0.0, ""},
        {"offset", 1.0, 1e6, ""},
    };
    const fs::path out = path("out.glb");
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const fs::path scene = write_triangle_scene(dir_, c.name, [&](json& doc) {
            doc["nodes"][0]["scale"] = {c.scale, c.scale, c.scale};
            doc["nodes"][0]["translation"] = {c.offset, 0.0, 0.0};
        });
        const ProcessResult r = run({"bake", scene.string(), "-o", out.string(), "--eps", "0.5",
                                     "--vertex-values", "fit", "--quiet"});
        if (*c.message == '\0') {
            EXPECT_EQ(r.exit_code, 0) << describe(r);
            continue;
        }
        EXPECT_EQ(r.exit_code, 2) << describe(r);
        EXPECT_TRUE(contains(r.err, c.message)) << r.err;
        EXPECT_TRUE(contains(r.err, "supported range")) << r.err;
        EXPECT_TRUE(contains(r.err, scene.string())) << r.err;
    }
}

// Missing files and colour factors no float holds are bad input (exit 2) naming the scene and
// the glTF field; factors outside glTF's [0, 1] bake, with a located warning in the report.
TEST_F(CliBake, BadFilesAndFactorsNameTheSceneAndTheField) {
    struct Case {
        const char* name;
        std::function<void(json&)> edit;
        std::vector<const char*> message;
    };
    const Case refused[] = {
        {"no bin", [](json& d) { d["buffers"][0]["uri"] = "missing.bin"; },
         {"buffers[0].uri", "\"missing.bin\" not found"}},
        {"no image",
         [](json& d) {
             d["images"] = {{{"uri", "missing.png"}}};
             d["textures"] = {{{"source", 0}}};
             d["materials"][0]["pbrMetallicRoughness"] = {{"baseColorTexture", {{"index", 0}}}};
         },
         {"images[0].uri", "\"missing.png\" cannot be read"}},
        {"huge emission", [](json& d) { d["materials"][0]["emissiveFactor"] = {1e39, 1, 1}; },
         {"materials[0].emissiveFactor[0]", "does not fit a float"}},
    };
    const fs::path out = path("out.glb");
    for (const Case& c : refused) {
        SCOPED_TRACE(c.name);
        const fs::path scene = write_triangle_scene(dir_, c.name, c.edit);
        const ProcessResult r = run({"bake", scene.string(), "-o", out.string()});
        EXPECT_EQ(r.exit_code, 2) << describe(r);
        EXPECT_TRUE(contains(r.err, scene.string())) << r.err;
        for (const char* part : c.message) EXPECT_TRUE(contains(r.err, part)) << r.err;
        EXPECT_FALSE(fs::exists(out));
    }
    const fs::path bright = write_triangle_scene(dir_, "bright", [](json& d) {
        d["materials"][0]["pbrMetallicRoughness"] = {{"baseColorFactor", {5, 1, 1, 1}}};
        d["materials"][0]["emissiveFactor"] = {1, -1, 1};
    });
    const fs::path report = path("report.json");
    const ProcessResult r = run({"bake", bright.string(), "-o", out.string(), "--report",
                                 report.string(), "--vertex-values", "fit", "--quiet"});
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    const std::string warnings = load_json(report)["warnings"].dump();
    EXPECT_TRUE(contains(warnings, "materials[0].pbrMetallicRoughness.baseColorFactor")) << warnings;
    EXPECT_TRUE(contains(warnings, "materials[0].emissiveFactor")) << warnings;
}

// --max-seconds bounds the bake to within 10% plus the export, which the report states (before,
// the furnished room overran 2 s, 5 s and 10 s limits by 1.3-1.6x).
TEST_F(CliBake, MaxSecondsIsKeptWithinTenPercentPlusTheExport) {
#ifdef CLUSTERBAKE_SANITIZED
    // The sanitizers slow the sweeps more than the link evaluation, whose ratio the first round
    // cut short projects from: a 3 s limit ended at 4.3 s here. BakeApi's anytime test checks the
    // mechanism under the sanitizers with a limit of 20 s.
    GTEST_SKIP() << "a timing contract of the release build";
#endif
    const fs::path scene = path("room.glb");
    const ProcessResult sampled = run({"sample", "furnished_room", scene.string()});
    ASSERT_EQ(sampled.exit_code, 0) << describe(sampled);
    constexpr double kMaxSeconds = 3.0;  // the default eps takes tens of seconds here
    const fs::path report_file = path("report.json");
    const auto start = std::chrono::steady_clock::now();
    const ProcessResult r = run({"bake", scene.string(), "-o", path("out.glb").string(),
                                 "--max-seconds", "3", "--report", report_file.string(),
                                 "--quiet"});
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    const json report = load_json(report_file);
    EXPECT_TRUE(report.value("cut_short", false)) << "the limit did not bind";
    const json* exported = find_stage(report, "export");
    ASSERT_NE(exported, nullptr);
    const double export_seconds = exported->value("seconds", -1.0);
    const double bound = 1.1 * kMaxSeconds + export_seconds;
    EXPECT_LT(report.value("seconds", 1e9), bound) << report["stages"].dump();
    // The process also reads the scene and builds its hierarchy (0.1 s here) before the bake.
    EXPECT_LT(wall, bound + 1.0);
}

TEST_F(CliBake, NoLightIsBadInputBeforeAnyWork) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const fs::path out = path("dark.glb");
    const fs::path report_file = path("dark.json");
    const fs::path cache = path("cache");
    const ProcessResult r =
        run({"bake", scene.string(), "-o", out.string(), "--emission-scale", "0,0,0",
             "--report", report_file.string(), "--cache-dir", cache.string()});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_TRUE(contains(r.err, "no light")) << r.err;
    EXPECT_TRUE(contains(r.err, "--emission NAME=R,G,B")) << "does not say how to add light:\n"
                                                          << r.err;
    EXPECT_FALSE(fs::exists(out)) << "an output was written for a scene without light";
    EXPECT_FALSE(fs::exists(report_file));
    EXPECT_FALSE(fs::exists(cache)) << "a hierarchy was built for a scene without light";
}

TEST_F(CliBake, UnknownEmissionMaterialIsNamed) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const fs::path out = path("out.glb");
    const ProcessResult r =
        run({"bake", scene.string(), "-o", out.string(), "--emission", "NoSuchLamp=1,2,3"});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_TRUE(contains(r.err, "NoSuchLamp")) << r.err;
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(CliBake, UsageErrors) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const std::string out = path("out.glb").string();
    struct Case {
        std::vector<std::string> args;
        const char* in_stderr;  // besides "usage:"
    };
    const Case cases[] = {
        {{"bake"}, "SCENE"},
        {{"bake", scene.string()}, "-o"},
        {{"bake", scene.string(), "-o"}, "-o"},
        {{"bake", scene.string(), "-o", out, "--oracle", "fast"}, "--oracle"},
        {{"bake", scene.string(), "-o", out, "--mesh", "smooth"}, "--mesh"},
        {{"bake", scene.string(), "-o", out, "--sky", "1,1"}, "--sky"},
        {{"bake", scene.string(), "-o", out, "--sky", "1,-1,1"}, "--sky"},
        {{"bake", scene.string(), "-o", out, "--max-seconds", "0"}, "--max-seconds"},
        {{"bake", scene.string(), "-o", out, "--max-seconds", "x"}, "--max-seconds"},
        {{"bake", scene.string(), "-o", out, "--frobnicate"}, "--frobnicate"},
        {{"bake", scene.string(), "-o", out, "--probes", "p.json"}, "--probes"},
        {{"bake", scene.string(), "-o", out, "--eps", "0"}, "--eps"},
        {{"bake", scene.string(), "-o", out, "--eps", "1.5"}, "--eps"},
        {{"bake", scene.string(), "-o", out, "--eps", "nan"}, "--eps"},
        {{"bake", scene.string(), "-o", out, "--exposure", "0"}, "--exposure"},
        {{"bake", scene.string(), "-o", out, "--output", "colour"}, "--output"},
        {{"bake", scene.string(), "-o", out, "--threads", "-2"}, "--threads"},
        {{"bake", scene.string(), "-o", out, "--emission", "Light"}, "--emission"},
        {{"bake", scene.string(), "-o", out, "--emission", "Light=1,2"}, "--emission"},
        {{"bake", scene.string(), "-o", out, "--emission", "Light=1,-2,3"}, "--emission"},
        {{"bake", scene.string(), "-o", out, "--emission-scale", "1,1"}, "--emission-scale"},
        {{"bake", scene.string(), "-o", out, "--emission-scale", "1,1,1,1"}, "--emission-scale"},
    };
    for (const Case& c : cases) {
        expect_usage_error(c.args, "usage: clusterbake bake", c.in_stderr);
        EXPECT_FALSE(fs::exists(out));
    }
    const ProcessResult help = run({"bake", "--help"});
    EXPECT_EQ(help.exit_code, 0) << describe(help);
    EXPECT_TRUE(contains(help.out, "usage: clusterbake bake")) << help.out;
    const ProcessResult top = run({"--help"});
    EXPECT_TRUE(contains(top.out, "bake")) << top.out;
}

TEST_F(CliBake, MissingSceneIsNamed) {
    const fs::path scene = path("no such scene.glb");
    const fs::path out = path("out.glb");
    const ProcessResult r = run({"bake", scene.string(), "-o", out.string()});
    EXPECT_EQ(r.exit_code, 2) << describe(r);  // bad input, as every other kind
    EXPECT_TRUE(contains(r.err, scene.string())) << r.err;
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(CliBake, CtrlCExits130AndLeavesNoOutput) {
    // The furnished room's solve takes seconds; the SIGINT is sent once the progress shows the
    // refinement running, so it lands in the solve however fast the machine.
    const fs::path scene = path("room.glb");
    const ProcessResult sampled = run({"sample", "furnished_room", scene.string()});
    ASSERT_EQ(sampled.exit_code, 0) << describe(sampled);
    const fs::path out = path("room out.glb");
    const fs::path report_file = path("room report.json");
    // The solver polls for cancellation between Gauss-Seidel sweeps, not inside a refinement
    // pass, so the exit may come only at the end of the current pass (most of the bake here);
    // the CLI also checks after every stage. kTimeout only catches a hang.
    const ProcessResult r =
        run_process({cli_.string(), "bake", scene.string(), "-o", out.string(), "--report",
                     report_file.string()},
                    kTimeout, {.err_contains = "solve/refine"});
    ASSERT_FALSE(r.timed_out) << "clusterbake did not stop after SIGINT";
    const std::string& err = r.err;
    ASSERT_EQ(r.signal, 0) << "killed by a signal, not a clean exit:\n" << err;
    EXPECT_EQ(r.exit_code, 130) << err;
    EXPECT_TRUE(contains(err, "interrupted")) << err;
    EXPECT_FALSE(fs::exists(out)) << "output left behind by an interrupted bake";
    EXPECT_FALSE(fs::exists(report_file));
}

// ---- the shared Cornell box -----------------------------------------------------------------

using CliBakeSharedScene = CliBakeTest;

TEST_F(CliBakeSharedScene, CornellBoxFloorIsLit) {
    const fs::path scene =
        fs::path(CLUSTERBAKE_SHARED_SCENES) / "cornell_box_mcguire" / "CornellBox-Original.gltf";
    if (!fs::is_regular_file(scene)) GTEST_SKIP() << "shared scene missing: " << scene;
    const fs::path out = path("mcguire box.glb");
    const ProcessResult r =
        run({"bake", scene.string(), "-o", out.string(), "--emission", "Light=17,12,4", "--eps",
             "0.05"});  // a coarse eps: the default's bake is CornellReference's business
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    tinygltf::Model model;
    ASSERT_NO_FATAL_FAILURE(load_glb(out, model));
    ASSERT_NO_FATAL_FAILURE(check_baked_attributes(model));

    int floor = -1;
    for (size_t i = 0; i < model.materials.size(); ++i)
        if (model.materials[i].name == "floor") floor = int(i);
    ASSERT_GE(floor, 0) << "no material named floor in the output";
    size_t floor_primitives = 0;
    for (const tinygltf::Mesh& mesh : model.meshes)
        for (const tinygltf::Primitive& prim : mesh.primitives) {
            if (prim.material != floor) continue;
            ++floor_primitives;
            const std::vector<Vec3f> h = read_float_vec3(model, attribute(prim, "_IRRADIANCE"));
            ASSERT_FALSE(h.empty());
            double sum = 0.0;
            for (const Vec3f& v : h) sum += (double(v.x) + v.y + v.z) / 3.0;
            const double mean = sum / double(h.size());
            EXPECT_TRUE(std::isfinite(mean)) << mean;
            EXPECT_GT(mean, 0.0) << "the floor is dark";
        }
    EXPECT_EQ(floor_primitives, 1u);
}

// ---- the preview ----------------------------------------------------------------------------

std::string file_head(const fs::path& file, size_t n) {
    std::ifstream in(file, std::ios::binary);
    std::string head(n, '\0');
    in.read(head.data(), std::streamsize(n));
    head.resize(size_t(in.gcount()));
    return head;
}

TEST_F(CliBake, PreviewWritesPngAndExrAndReportsTheStage) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const fs::path out = path("out.glb");
    const fs::path png = path("pre view.png");
    const fs::path exr = path("pre view.exr");
    const fs::path report_file = path("report.json");
    // A coarse eps: this tests the preview's plumbing, not the solve.
    const ProcessResult r = run({"bake", scene.string(), "-o", out.string(), "--eps", "0.05",
                                 "--preview", png.string(), "--preview-exr", exr.string(),
                                 "--report", report_file.string(), "--quiet"});
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    EXPECT_EQ(file_head(png, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << png;
    EXPECT_EQ(file_head(exr, 4), std::string("\x76\x2f\x31\x01", 4)) << exr << " is no EXR";
    EXPECT_GT(fs::file_size(png), 1000u);
    EXPECT_GT(fs::file_size(exr), 1000u);
    const json report = load_json(report_file);
    ASSERT_TRUE(report.is_object());
    const json* stage = find_stage(report, "preview");
    ASSERT_NE(stage, nullptr) << report.dump();
    EXPECT_TRUE((*stage)["ran"].get<bool>()) << stage->dump();
    EXPECT_TRUE(contains((*stage)["why"].get<std::string>(), png.string())) << stage->dump();
    EXPECT_TRUE(contains((*stage)["why"].get<std::string>(), exr.string())) << stage->dump();

    // Not asked: the stage is listed as skipped.
    const ProcessResult again =
        run({"bake", scene.string(), "-o", out.string(), "--eps", "0.05", "--report",
             report_file.string(), "--quiet"});
    ASSERT_EQ(again.exit_code, 0) << describe(again);
    const json second = load_json(report_file);
    const json* skipped = find_stage(second, "preview");
    ASSERT_NE(skipped, nullptr) << second.dump();
    EXPECT_FALSE((*skipped)["ran"].get<bool>()) << skipped->dump();
}

}  // namespace
}  // namespace clusterbake
