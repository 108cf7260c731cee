// `clusterbake bake` as a real subprocess (run_process.h):
//   (a) determinism: the bundled samples (cornell_box, furnished_room) baked twice with the same
//       options give byte-identical GLB files, with --threads 1 and --threads 2 (each twice);
//   (b) every scene under CLUSTERBAKE_SHARED_SCENES (../shared/scenes; skipped when absent)
//       bakes: exit 0, and every _IRRADIANCE value of the output is finite and >= 0, every
//       COLOR_0 value in [0, 1]. Each scene's bake time is printed.
// The binary comes from $CLUSTERBAKE_CLI, else from beside the test binary; the tests skip when
// neither exists. Every test works in its own temporary directory whose name contains a space.
#include <gtest/gtest.h>

#include <tiny_gltf.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "cli_fixture.h"
#include "parse_glb.h"
#include "run_process.h"

namespace clusterbake {
namespace {

namespace fs = std::filesystem;
using testing::ProcessResult;
using testing::describe;
using testing::read_text;

// Far above what any bake here needs (the slowest shared scene takes seconds in a release
// build); only a hang trips it.
constexpr std::chrono::seconds kTimeout{600};

std::vector<uint8_t> read_bytes(const fs::path& file) {
    const std::string text = read_text(file);
    return {text.begin(), text.end()};
}

class CliBakeDeterminism : public testing::CliFixture {
protected:
    CliBakeDeterminism() : CliFixture("bake determinism", kTimeout) {}

    fs::path sample(const std::string& name) const {
        const fs::path out = path(name + " sample.glb");
        const ProcessResult r = run({"sample", name, out.string()});
        EXPECT_EQ(r.exit_code, 0) << describe(r);
        return out;
    }

    // Bakes `scene` with `extra` options into `out` and returns the output's bytes (empty on
    // failure, recorded).
    std::vector<uint8_t> bake(const fs::path& scene, const std::string& out,
                              std::vector<std::string> extra) const {
        std::vector<std::string> args{"bake", scene.string(), "-o", path(out).string(),
                                      "--quiet"};
        args.insert(args.end(), extra.begin(), extra.end());
        const ProcessResult r = run(args);
        EXPECT_EQ(r.exit_code, 0) << describe(r);
        if (r.exit_code != 0) return {};
        return read_bytes(path(out));
    }

    // Same options twice, byte-identical; returns the first run's bytes.
    std::vector<uint8_t> bake_twice(const fs::path& scene, const std::string& tag,
                                    const std::vector<std::string>& extra) const {
        SCOPED_TRACE(scene.filename().string() + " " + tag);
        const std::vector<uint8_t> first = bake(scene, tag + " first.glb", extra);
        const std::vector<uint8_t> second = bake(scene, tag + " second.glb", extra);
        EXPECT_FALSE(first.empty());
        EXPECT_EQ(first.size(), second.size());
        EXPECT_TRUE(first == second) << "two bakes with the same options differ";
        return first;
    }

    void check_sample(const std::string& name, const std::vector<std::string>& options = {},
                      const std::string& eps = "0.1") {
        const fs::path scene = sample(name);
        ASSERT_TRUE(fs::is_regular_file(scene));
        // A coarse eps keeps the four bakes short; determinism does not depend on it.
        auto with = [&](std::vector<std::string> args) {
            args.insert(args.end(), options.begin(), options.end());
            return args;
        };
        const std::vector<uint8_t> one =
            bake_twice(scene, "threads 1", with({"--threads", "1", "--eps", eps}));
        const std::vector<uint8_t> two =
            bake_twice(scene, "threads 2", with({"--threads", "2", "--eps", eps}));
        // --threads 1 against --threads 2: refinement evaluates links in parallel batches but
        // decides in order, each link's value depending only on its pair (link_evaluator.h);
        // Gauss-Seidel is single-threaded, the direct light is TBB-parallel with per-element
        // results and the cluster build does not depend on the thread count (cluster_build.h),
        // so these match too (measured: byte-identical for both samples).
        EXPECT_TRUE(one == two) << name << ": --threads 1 and --threads 2 differ";
    }
};

TEST_F(CliBakeDeterminism, CornellBoxSampleBakesByteIdentically) { check_sample("cornell_box"); }

// The default (sharp changes resolved) decides its extra splits on the refinement's serial path
// (radiosity.h); --no-sharp has none, and its own normalisation.
TEST_F(CliBakeDeterminism, CornellBoxSampleBakesByteIdenticallyWithoutSharp) {
    check_sample("cornell_box", {"--no-sharp"});
}

TEST_F(CliBakeDeterminism, FurnishedRoomSampleBakesByteIdentically) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "whole-scene bakes run in the release build only (10x slower here)";
#endif
    // Its vertex gathers took 94 s of the four bakes at eps 0.3 (111 s at 0.1): the solve's
    // determinism here, the gathers' in the Cornell box's.
    check_sample("furnished_room", {"--vertex-values", "fit"}, "0.3");
}

// FLOAT accessor values, flattened (any VEC type); empty for other component types.
std::vector<float> read_floats(const tinygltf::Model& m, int index, int& components) {
    const tinygltf::Accessor& a = m.accessors[size_t(index)];
    components = tinygltf::GetNumComponentsInType(uint32_t(a.type));
    if (a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || a.bufferView < 0 || a.count == 0 ||
        components <= 0)
        return {};
    const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
    const size_t element = 4 * size_t(components);
    const size_t stride = v.byteStride ? v.byteStride : element;
    const std::vector<unsigned char>& data = m.buffers[size_t(v.buffer)].data;
    const size_t end = v.byteOffset + a.byteOffset + stride * (a.count - 1) + element;
    EXPECT_LE(end, data.size());
    if (end > data.size()) return {};
    std::vector<float> out(a.count * size_t(components));
    for (size_t i = 0; i < a.count; ++i)
        std::memcpy(&out[i * size_t(components)],
                    data.data() + v.byteOffset + a.byteOffset + i * stride, element);
    return out;
}

std::vector<fs::path> shared_scenes(const fs::path& root) {
    std::vector<fs::path> scenes;
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(root, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
        const std::string ext = it->path().extension().string();
        if (it->is_regular_file() && (ext == ".gltf" || ext == ".glb"))
            scenes.push_back(it->path());
    }
    std::sort(scenes.begin(), scenes.end());
    return scenes;
}

// Every shared scene bakes (sky 1,1,1; the Cornell box with its light instead), eps 0.05, to
// finite, non-negative values of a plausible mean. COARSER EPS: at eps 0.05 the gas station and
// the tea set took far more than 60 s in a release build (minutes, on a loaded 2-core machine),
// so they bake at eps 0.2; the two largest (the gas station, 99k triangles, and the subpass
// opaque scene, 19k, both sky-lit) at eps 0.5 as anytime bakes of 15 s. Times are printed per
// scene.
TEST_F(CliBakeDeterminism, EverySharedSceneBakesFiniteNonNegative) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "whole-scene bakes run in the release build only (10x slower here)";
#endif
    const fs::path root = CLUSTERBAKE_SHARED_SCENES;
    if (!fs::is_directory(root)) GTEST_SKIP() << "shared scenes folder missing: " << root;
    const std::vector<fs::path> scenes = shared_scenes(root);
    if (scenes.empty()) GTEST_SKIP() << "no .gltf/.glb under " << root;
    int index = 0;
    for (const fs::path& scene : scenes) {
        SCOPED_TRACE(scene.string());
        const std::string out = "shared " + std::to_string(index++) + ".glb";
        const std::string file = scene.filename().string();
        const bool coarse = file.find("GasStation") != std::string::npos ||
                            file.find("tea_set") != std::string::npos ||
                            file.find("subpass_scene_opaque") != std::string::npos;
        // Two big scenes take minutes even at eps 0.2 (the subpass opaque scene: 70 s at eps
        // 0.3, before refinement ran in parallel); cut short at 15 s, they still show that an
        // anytime bake of a real scene is sound. The tea set (touching and nested objects)
        // bakes at eps 0.2 in 44 s (release build, 2 cores).
        const bool slow = coarse && file.find("tea_set") == std::string::npos;
        std::vector<std::string> args{"bake", scene.string(), "-o", path(out).string(), "--eps",
                                      slow ? "0.5" : coarse ? "0.2" : "0.05", "--quiet"};
        if (slow) args.insert(args.end(), {"--max-seconds", "15"});
        // The tea set's vertex gathers under the sky took 126 s of its 130 (its fit 44 s in
        // all): the big scenes check the solve and the export with fitted values.
        if (coarse) args.insert(args.end(), {"--vertex-values", "fit"});
        const bool cornell = scene.filename().string().find("CornellBox") != std::string::npos;
        if (cornell) {
            args.insert(args.end(), {"--emission", "Light=17,12,4"});
        } else {
            args.insert(args.end(), {"--sky", "1,1,1"});
        }
        const auto start = std::chrono::steady_clock::now();
        const ProcessResult r = run(args);
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("[  scene   ] %s: exit %d, %.2f s\n",
                    fs::relative(scene, root).string().c_str(), r.exit_code, seconds);
        std::fflush(stdout);
        EXPECT_EQ(r.exit_code, 0) << describe(r);
        if (r.exit_code != 0) continue;

        const tinygltf::Model model = testing::parse_glb(read_bytes(path(out)));
        size_t irradiance_values = 0, bad_irradiance = 0, bad_color = 0;
        double irradiance_sum = 0.0;
        for (const tinygltf::Mesh& mesh : model.meshes) {
            for (const tinygltf::Primitive& p : mesh.primitives) {
                const auto irr = p.attributes.find("_IRRADIANCE");
                EXPECT_NE(irr, p.attributes.end()) << "a primitive of mesh '" << mesh.name
                                                   << "' has no _IRRADIANCE";
                if (irr != p.attributes.end()) {
                    int components = 0;
                    const std::vector<float> values = read_floats(model, irr->second, components);
                    EXPECT_FALSE(values.empty()) << "_IRRADIANCE of mesh '" << mesh.name << "'";
                    irradiance_values += values.size();
                    for (float v : values) {
                        bad_irradiance += !(std::isfinite(v) && v >= 0.0f);
                        irradiance_sum += v;
                    }
                }
                const auto color = p.attributes.find("COLOR_0");
                if (color != p.attributes.end()) {
                    int components = 0;
                    // Normalized integer colours are in [0, 1] by construction.
                    for (float v : read_floats(model, color->second, components))
                        bad_color += !(std::isfinite(v) && v >= 0.0f && v <= 1.0f);
                }
            }
        }
        EXPECT_GT(irradiance_values, 0u);
        EXPECT_EQ(bad_irradiance, 0u) << "non-finite or negative _IRRADIANCE values";
        // A sky of radiance 1 gives an open surface facing up H = pi; interreflection may add to
        // it, but not double it on average, and no sky-lit scene here is nearly dark (measured
        // means 0.5-0.8, gas station and subpass). The Cornell lamp (Le 17 at most) bounds
        // its box likewise.
        const double mean = irradiance_sum / double(std::max<size_t>(irradiance_values, 1));
        const double brightest = cornell ? 17.0 : 1.0;
        EXPECT_GT(mean, 0.05 * brightest) << "mean _IRRADIANCE channel";
        EXPECT_LT(mean, 2.0 * std::numbers::pi * brightest) << "mean _IRRADIANCE channel";
        EXPECT_EQ(bad_color, 0u) << "COLOR_0 values outside [0, 1]";
    }
}

}  // namespace
}  // namespace clusterbake
