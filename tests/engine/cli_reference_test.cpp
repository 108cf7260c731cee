// `clusterbake reference`, run as a real subprocess (cli_fixture.h): usage errors, the "no
// light" error, a small written scene end to end against Howell's closed form (with an
// excluded probe), determinism over --threads and --seed, Ctrl-C, and the shared Cornell box
// with its light set by --emission. Every test works in its own temporary directory whose name
// contains a space.
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_fixture.h"
#include "clusterbake/gltf_scene_writer.h"
#include "clusterbake/scene.h"
#include "form_factor_closed_forms.h"
#include "run_process.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

namespace fs = std::filesystem;
using testing::ProcessResult;
using testing::contains;
using testing::describe;
using testing::read_text;
using testing::run_process;

// Every run here takes well under a second; only a hang trips this.
constexpr std::chrono::seconds kTimeout{60};
constexpr std::string_view kUsage = "usage: clusterbake reference";

using Row = std::array<double, 6>;

// OUT.csv rows: six numbers each ("nan" parses as NaN).
std::vector<Row> parse_rows(const std::string& text) {
    std::vector<Row> rows;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {
        Row row{};
        size_t start = 0;
        for (int k = 0; k < 6; ++k) {
            const size_t comma = k < 5 ? line.find(',', start) : line.size();
            EXPECT_NE(comma, std::string::npos) << line;
            if (comma == std::string::npos) return rows;
            row[size_t(k)] = std::strtod(line.substr(start, comma - start).c_str(), nullptr);
            start = comma + 1;
        }
        rows.push_back(row);
    }
    return rows;
}

// Howell's corner form factor, superposed with signs: a point facing a parallel rectangle
// [x0, x1] x [z0, z1] at distance c, its foot point at (px, pz).
double rectangle_form_factor(double px, double pz, double c, double x0, double x1, double z0,
                             double z1) {
    auto corner = [&](double a, double b) {
        const double sign = (a < 0) == (b < 0) ? 1.0 : -1.0;
        return sign * closed_forms::point_parallel_rectangle_corner(std::fabs(a), std::fabs(b), c);
    };
    return corner(x1 - px, z1 - pz) - corner(x0 - px, z1 - pz) - corner(x1 - px, z0 - pz) +
           corner(x0 - px, z0 - pz);
}

class CliReferenceTest : public testing::CliFixture {
protected:
    CliReferenceTest() : CliFixture("reference", kTimeout) {}

    // A one-sided floor [-2, 2]^2 facing up, a one-sided "Lamp" [-0.5, 0.5]^2 at y = 1 facing
    // down (Le = lamp), and a closed unit box standing on the floor at x, z in [1, 1.5].
    void small_scene(fs::path& out, Vec3f lamp) const {
        Scene scene;
        Material floor;
        floor.name = "Floor";
        floor.reflectance = Vec3f(0.5f);
        Material light;
        light.name = "Lamp";
        light.reflectance = Vec3f(0.0f);
        light.emission = lamp;
        scene.materials = {floor, light};
        scene.objects.push_back(SceneObject{});
        scene.objects[0].name = "floor";
        auto quad_y = [&](float y, float lo, float hi, bool up, uint32_t m) {
            const Vec3f a{lo, y, lo}, b{lo, y, hi}, c{hi, y, hi}, d{hi, y, lo};
            if (up) {
                scene.add_triangle(a, b, c, m, 0);
                scene.add_triangle(a, c, d, m, 0);
            } else {
                scene.add_triangle(a, c, b, m, 0);
                scene.add_triangle(a, d, c, m, 0);
            }
        };
        quad_y(0.0f, -2.0f, 2.0f, true, 0);
        quad_y(1.0f, -0.5f, 0.5f, false, 1);
        scene.objects[0].triangle_count = uint32_t(scene.triangle_count());
        testing::add_box(scene, {{1.0f, 0.0f, 1.0f}, {1.5f, 0.5f, 1.5f}}, 1, 0);
        out = path("small scene.glb");
        ASSERT_TRUE(write_scene_glb(scene, out.string()).is_ok());
    }

    fs::path write_probes(const std::string& name, const std::string& text) const {
        const fs::path file = path(name);
        std::ofstream(file) << text;
        return file;
    }
};

using CliReference = CliReferenceTest;

TEST_F(CliReference, UsageErrors) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(small_scene(scene, Vec3f(1.0f)));
    const std::string probes = write_probes("p.csv", "0,0,0,0,1,0\n").string();
    const std::string out = path("out.csv").string();
    const std::string s = scene.string();
    struct Case {
        std::vector<std::string> args;
        const char* in_stderr;  // besides the usage
    };
    const Case cases[] = {
        {{"reference"}, "SCENE"},
        {{"reference", s, "--probes-out", out}, "--probes"},
        {{"reference", s, "--probes", probes}, "--probes-out"},
        {{"reference", s, "--probes", probes, "--probes-out"}, "--probes-out"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--spp", "1"}, "--spp"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--spp", "0"}, "--spp"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--spp", "many"}, "--spp"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--spp", "1e3"}, "--spp"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--seed", "-1"}, "--seed"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--threads", "-2"},
         "--threads"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--sky", "1,1"}, "--sky"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--emission", "Lamp"},
         "--emission"},
        {{"reference", s, "--probes", probes, "--probes-out", out, "--frobnicate"},
         "--frobnicate"},
        {{"reference", s, s, "--probes", probes, "--probes-out", out}, "more than one SCENE"},
    };
    for (const Case& c : cases) {
        expect_usage_error(c.args, std::string(kUsage), c.in_stderr);
        EXPECT_FALSE(fs::exists(out));
    }
    const ProcessResult help = run({"reference", "--help"});
    EXPECT_EQ(help.exit_code, 0) << describe(help);
    EXPECT_TRUE(contains(help.out, std::string(kUsage))) << help.out;
    EXPECT_TRUE(contains(help.out, "--sky-exr")) << "no scene options in the usage:\n" << help.out;
    const ProcessResult top = run({"--help"});
    EXPECT_TRUE(contains(top.out, "reference")) << top.out;
}

TEST_F(CliReference, NoLightAndBadFilesAreNamed) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(small_scene(scene, Vec3f(0.0f)));
    const std::string probes = write_probes("p.csv", "0,0,0,0,1,0\n").string();
    const fs::path out = path("out.csv");
    ProcessResult r = run({"reference", scene.string(), "--probes", probes, "--probes-out",
                           out.string()});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_TRUE(contains(r.err, "no light")) << r.err;
    EXPECT_TRUE(contains(r.err, "--emission NAME=R,G,B")) << r.err;
    EXPECT_FALSE(fs::exists(out));

    r = run({"reference", scene.string(), "--probes", probes, "--probes-out", out.string(),
             "--emission", "NoSuchLamp=1,1,1"});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_TRUE(contains(r.err, "NoSuchLamp")) << r.err;

    const std::string bad_probes = write_probes("bad probes.csv", "0,0,0,0,1\n").string();
    r = run({"reference", scene.string(), "--probes", bad_probes, "--probes-out", out.string(),
             "--sky", "1,1,1"});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_TRUE(contains(r.err, "bad probes.csv:1")) << r.err;

    const std::string missing = path("no probes.csv").string();
    r = run({"reference", scene.string(), "--probes", missing, "--probes-out", out.string(),
             "--sky", "1,1,1"});
    EXPECT_EQ(r.exit_code, 1) << describe(r);  // an I/O failure
    EXPECT_TRUE(contains(r.err, missing)) << r.err;

    const std::string no_scene = path("no scene.glb").string();
    r = run({"reference", no_scene, "--probes", probes, "--probes-out", out.string()});
    EXPECT_NE(r.exit_code, 0) << describe(r);
    EXPECT_LT(r.exit_code, 128) << describe(r);
    EXPECT_TRUE(contains(r.err, no_scene)) << r.err;
    EXPECT_FALSE(fs::exists(out));
}

// Floor probes under the lamp against Howell's closed form, H = F pi Le (the lamp reflects
// nothing, and a floor point sees no floor), a probe under the box excluded.
TEST_F(CliReference, SmallSceneEndToEnd) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(small_scene(scene, Vec3f(1.0f)));
    std::string probe_text = "# x,y,z,nx,ny,nz\n";
    std::vector<double> form_factors;
    for (int i = 0; i < 8; ++i) {
        const double x = -0.9 + 0.25 * i, z = 0.1 * i - 0.3;
        char line[96];
        std::snprintf(line, sizeof line, "%.9g,0,%.9g,0,1,0\n", x, z);
        probe_text += line;
        form_factors.push_back(rectangle_form_factor(x, z, 1.0, -0.5, 0.5, -0.5, 0.5));
    }
    probe_text += "1.25,0,1.25,0,1,0\n";  // under the box standing on the floor
    const fs::path probes = write_probes("probes in.csv", probe_text);
    const fs::path out = path("probes out.csv");
    const std::vector<std::string> args{"reference", scene.string(), "--probes", probes.string(),
                                        "--probes-out", out.string(), "--spp", "1024",
                                        "--emission", "Lamp=1,2,3"};
    const ProcessResult r = run(args);
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    EXPECT_EQ(r.out, "") << "reference prints nothing on stdout";
    EXPECT_TRUE(contains(r.err, "9 probes (1 excluded) x 1024 spp")) << r.err;
    EXPECT_TRUE(contains(r.err, "1 of 9 probe(s)")) << "no warning for the excluded probe:\n"
                                                   << r.err;
    EXPECT_TRUE(contains(r.err, out.string())) << r.err;
    const std::string text = read_text(out);
    const std::vector<Row> rows = parse_rows(text);
    ASSERT_EQ(rows.size(), 9u) << text;
    for (size_t i = 0; i < form_factors.size(); ++i) {
        for (int c = 0; c < 3; ++c) {
            const double exact = form_factors[i] * 3.14159265358979 * (c + 1);
            const double h = rows[i][size_t(c)], se = rows[i][size_t(c) + 3];
            EXPECT_GT(se, 0.0) << "probe " << i;
            // 4.5 standard errors (a 1-in-150,000 two-sided miss for each of these 24).
            EXPECT_NEAR(h, exact, 4.5 * se) << "probe " << i << " channel " << c;
        }
    }
    EXPECT_TRUE(text.ends_with("\nnan,nan,nan,nan,nan,nan\n")) << text;

    // The same seed gives the same bytes for any --threads; another seed other numbers.
    const fs::path one = path("one.csv"), two = path("two.csv"), other = path("other.csv");
    std::vector<std::string> a = args;
    a[5] = one.string();
    a.insert(a.end(), {"--threads", "1", "--quiet"});
    ASSERT_EQ(run(a).exit_code, 0);
    a[5] = two.string();
    a[a.size() - 2] = "2";
    const ProcessResult quiet = run(a);
    ASSERT_EQ(quiet.exit_code, 0) << describe(quiet);
    EXPECT_EQ(quiet.err, "") << "--quiet printed";
    EXPECT_EQ(read_text(one), text);
    EXPECT_EQ(read_text(two), text);
    a[5] = other.string();
    a.insert(a.end(), {"--seed", "2"});
    ASSERT_EQ(run(a).exit_code, 0);
    EXPECT_NE(read_text(other), text);
}

TEST_F(CliReference, CtrlCExits130AndLeavesNoOutput) {
    // 2^30 paths at one probe take minutes; a SIGINT once the tracing's progress shows lands
    // in it, which polls for cancellation every 64 paths.
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(small_scene(scene, Vec3f(1.0f)));
    const fs::path probes = write_probes("p.csv", "0,0,0,0,1,0\n");
    const fs::path out = path("interrupted.csv");
    const ProcessResult r =
        run_process({cli_.string(), "reference", scene.string(), "--probes", probes.string(),
                     "--probes-out", out.string(), "--spp", "1073741824"},
                    kTimeout, {.err_contains = "reference: "});
    ASSERT_FALSE(r.timed_out) << "clusterbake did not stop after SIGINT";
    const std::string& err = r.err;
    ASSERT_EQ(r.signal, 0) << "killed by a signal, not a clean exit:\n" << err;
    EXPECT_EQ(r.exit_code, 130) << err;
    EXPECT_TRUE(contains(err, "interrupted")) << err;
    EXPECT_FALSE(fs::exists(out)) << "output left behind by an interrupted run";
}

// The shared Cornell box (McGuire's; Y up after the root node's rotation: floor y = 0,
// ceiling y = 1.99, back wall z = -1.04, open at +z), lit by --emission Light=17,12,4. The
// light is double-sided, 1 cm under the ceiling, so the ceiling above it is lit from 1 cm away
// and leaks light sideways through the gap: a hard case for a path tracer (the per-path
// relative spread is about 2 on the floor).
TEST_F(CliReference, SharedCornellBox) {
    const fs::path scene =
        fs::path(CLUSTERBAKE_SHARED_SCENES) / "cornell_box_mcguire" / "CornellBox-Original.gltf";
    if (!fs::is_regular_file(scene)) GTEST_SKIP() << "shared scene missing: " << scene;
    const fs::path probes = write_probes("cornell probes.csv",
                                         "0.5,0,-0.5,0,1,0\n"        // floor, beside the boxes
                                         "0.325,0.6,0.375,0,1,0\n"   // top of the short box
                                         "0.6,1.99,0.5,0,-1,0\n"     // ceiling, beside the light
                                         "-0.9,1,0,1,0,0\n"          // in the air, facing red
                                         "0,1,-1.04,0,0,1\n");       // back wall
    // This command's own values at 2,000,000 paths per probe (seed 1), H and standard error.
    const double reference[5][6] = {
        {0.986409009, 0.757677555, 0.207940787, 0.00168792892, 0.00113901217, 0.000316540914},
        {1.53932977, 1.09526241, 0.33328563, 0.00211010058, 0.00139682635, 0.000398331234},
        {0.321101606, 0.257015586, 0.0513776131, 0.000974813476, 0.000714923837, 0.000162809403},
        {1.23309922, 0.747549891, 0.237879112, 0.00190880068, 0.00120951072, 0.000352443836},
        {1.17440534, 0.817380846, 0.238287672, 0.00201073103, 0.00131498964, 0.000374153577}};
    const fs::path out = path("cornell out.csv");
    const ProcessResult r = run({"reference", scene.string(), "--probes", probes.string(),
                                 "--probes-out", out.string(), "--spp", "16384", "--seed", "5",
                                 "--emission", "Light=17,12,4"});
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    const size_t summary = r.err.rfind("clusterbake: reference:");
    ASSERT_NE(summary, std::string::npos) << r.err;
    std::printf("[ reference ] %s", r.err.substr(summary).c_str());
    const std::vector<Row> rows = parse_rows(read_text(out));
    ASSERT_EQ(rows.size(), 5u);
    for (size_t i = 0; i < rows.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const double h = rows[i][size_t(c)], se = rows[i][size_t(c) + 3];
            EXPECT_TRUE(std::isfinite(h) && h > 0.0) << "probe " << i << ": " << h;
            EXPECT_LT(se, 0.05 * h) << "probe " << i << ": error above 5%";
            // Another seed agrees within 4.5 combined standard errors.
            const double combined = std::hypot(se, reference[i][c + 3]);
            EXPECT_NEAR(h, reference[i][c], 4.5 * combined) << "probe " << i << " channel " << c;
        }
    // The light is orange (17, 12, 4) and the floor white: more red than blue arrives.
    EXPECT_GT(rows[0][0], 2.0 * rows[0][2]);
    // The box top is nearer the light than the floor.
    EXPECT_GT(rows[1][0], rows[0][0]);
}

}  // namespace
}  // namespace clusterbake
