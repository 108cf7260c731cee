// `clusterbake report`, run as a real subprocess (run_process.h): usage errors, and a small run on
// the generated Cornell box (its Light material emits) checking the CSV's header and rows, the
// plot PNG and report.md.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "cli_fixture.h"
#include "run_process.h"
#include "stb_image_static.h"

namespace clusterbake {
namespace {

namespace fs = std::filesystem;
using testing::ProcessResult;
using testing::contains;
using testing::describe;
using testing::read_text;

// The small run takes a few seconds (about 70 under ASan); only a hang trips this.
constexpr std::chrono::seconds kTimeout{300};

std::vector<std::string> split(const std::string& text, char separator) {
    std::vector<std::string> out;
    std::string item;
    std::istringstream in(text);
    while (std::getline(in, item, separator)) out.push_back(item);
    if (!text.empty() && text.back() == separator) out.push_back("");
    return out;
}

bool finite_number(const std::string& text) {
    if (text.empty()) return false;
    char* end = nullptr;
    const double x = std::strtod(text.c_str(), &end);
    return end == text.c_str() + text.size() && std::isfinite(x);
}

class CliReportTest : public testing::CliFixture {
protected:
    CliReportTest() : CliFixture("report", kTimeout) {}

    void cornell_box(fs::path& out) const {
        out = path("cornell box.glb");
        const ProcessResult r = run({"sample", "cornell_box", out.string()});
        ASSERT_EQ(r.exit_code, 0) << describe(r);
    }
};

constexpr const char* kUsage = "usage: clusterbake report";

TEST_F(CliReportTest, UsageErrors) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const std::string out = path("out dir").string();
    expect_usage_error({"report"}, kUsage, "no SCENE given");
    expect_usage_error({"report", scene.string()}, kUsage, "no --out DIR given");
    expect_usage_error({"report", scene.string(), "--out"}, kUsage, "--out");
    expect_usage_error({"report", scene.string(), "--out", out, "--eps-list", "0.1,0"}, kUsage,
                       "--eps-list");
    expect_usage_error({"report", scene.string(), "--out", out, "--eps-list", "0.1,,0.2"}, kUsage,
                       "--eps-list");
    expect_usage_error({"report", scene.string(), "--out", out, "--eps-list", "2"}, kUsage,
                       "--eps-list");
    expect_usage_error({"report", scene.string(), "--out", out, "--probes", "0"}, kUsage,
                       "--probes");
    expect_usage_error({"report", scene.string(), "--out", out, "--reference-spp", "1"}, kUsage,
                       "--reference-spp");
    expect_usage_error({"report", scene.string(), "--out", out, "--seed", "x"}, kUsage, "--seed");
    expect_usage_error({"report", scene.string(), "--out", out, "--bogus"}, kUsage, "--bogus");
    expect_usage_error({"report", scene.string(), "--out", out, "--methods", "error,fast"}, kUsage,
                       "unknown method 'fast'");
    expect_usage_error({"report", scene.string(), "--out", out, "--emission", "Nope"}, kUsage,
                       "--emission");
    expect_usage_error({"report", scene.string(), "--out", out, "--timing-rounds", "0"}, kUsage,
                       "--timing-rounds");
    EXPECT_FALSE(fs::exists(out));

    const ProcessResult help = run({"report", "--help"});
    EXPECT_EQ(help.exit_code, 0) << describe(help);
    EXPECT_TRUE(contains(help.out, kUsage)) << help.out;
}

TEST_F(CliReportTest, MissingSceneIsALocatedFailure) {
    const std::string missing = path("no such.glb").string();
    const ProcessResult r = run({"report", missing, "--out", path("out").string(), "--quiet"});
    EXPECT_NE(r.exit_code, 0) << describe(r);
    EXPECT_TRUE(contains(r.err, missing)) << r.err;
}

TEST_F(CliReportTest, CornellBoxSmallRun) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "19 bakes and a reference as a subprocess: 62 s under the sanitizers; the release build runs it";
#endif
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const fs::path out = path("report out");
    const ProcessResult r = run({"report", scene.string(), "--eps-list", "0.3,0.1", "--probes",
                                 "40", "--reference-spp", "64", "--out", out.string()});
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    EXPECT_EQ(r.out, "");

    // The CSV: the header, 6 methods x 2 eps, the product's bakes read off the baked mesh
    // (error_baked), the two output-only methods' (fit_baked, no_output_refinement_baked), then the reference curve at no more than a quarter of 64 spp (16 only).
    const std::vector<std::string> lines = split(read_text(out / "error_vs_time.csv"), '\n');
    ASSERT_GE(lines.size(), 2u);
    EXPECT_EQ(lines[0],
              "method,eps,seconds,rms_rel_error,max_rel_error,links,elements,rays,peak_mb,sweeps,"
              "rms_rel_error_net,median_rel_error");
    std::map<std::string, int> per_method;
    size_t rows = 0;
    for (size_t i = 1; i < lines.size(); ++i) {
        if (lines[i].empty()) continue;
        SCOPED_TRACE(lines[i]);
        ++rows;
        const std::vector<std::string> f = split(lines[i], ',');
        ASSERT_EQ(f.size(), 12u);
        ++per_method[f[0]];
        const bool reference = f[0].rfind("reference_spp_", 0) == 0;
        for (size_t c : {2u, 3u, 4u, 7u, 8u, 10u, 11u})
            EXPECT_TRUE(finite_number(f[c])) << "column " << c;
        EXPECT_GT(std::strtod(f[3].c_str(), nullptr), 0.0);
        // The reference's noise removed can only lower the error.
        EXPECT_LE(std::strtod(f[10].c_str(), nullptr), std::strtod(f[3].c_str(), nullptr));
        // No more than the largest.
        EXPECT_LE(std::strtod(f[11].c_str(), nullptr), std::strtod(f[4].c_str(), nullptr));
        if (reference) {
            EXPECT_EQ(f[1], "");
            EXPECT_EQ(f[5], "");
            EXPECT_EQ(f[6], "");
            EXPECT_EQ(f[9], "");
        } else {
            EXPECT_TRUE(f[1] == "0.3" || f[1] == "0.1") << f[1];
            for (size_t c : {5u, 6u, 9u}) {
                EXPECT_TRUE(finite_number(f[c])) << "column " << c;
                EXPECT_GT(std::strtod(f[c].c_str(), nullptr), 0.0);
            }
            // A relative error of H against a 64-spp reference: far below 1 for any sane bake.
            EXPECT_LT(std::strtod(f[3].c_str(), nullptr), 1.0);
        }
    }
    EXPECT_EQ(rows, 21u);
    for (const char* method : {"error", "error_baked", "bf", "isotropic", "jacobi", "quadratic",
                               "no_sharp", "fit_baked", "no_output_refinement_baked",
                               "brighter_side_baked"})
        EXPECT_EQ(per_method[method], 2) << method;
    EXPECT_EQ(per_method["reference_spp_16"], 1);

    // probes.csv: a line per probe, with the reference and a column per bake and curve point.
    const std::vector<std::string> probe_lines = split(read_text(out / "probes.csv"), '\n');
    ASSERT_GE(probe_lines.size(), 41u);
    const std::vector<std::string> columns = split(probe_lines[0], ',');
    ASSERT_EQ(columns.size(), 10u + 21u);
    EXPECT_EQ(probe_lines[0].substr(0, 61),
              "probe,x,y,z,nx,ny,nz,excluded,reference_h,reference_se,error@");
    EXPECT_EQ(columns[10], "error@0.3");
    EXPECT_EQ(columns[11], "error_baked@0.3");
    EXPECT_EQ(columns.back(), "reference_spp_16");
    for (int i = 1; i <= 40; ++i) {
        const std::vector<std::string> f = split(probe_lines[i], ',');
        ASSERT_EQ(f.size(), columns.size()) << probe_lines[i];
        EXPECT_EQ(f[0], std::to_string(i - 1));
        if (f[7] != "0") continue;  // excluded by the reference
        for (size_t c = 8; c < f.size(); ++c)
            EXPECT_TRUE(finite_number(f[c])) << "probe " << i - 1 << " column " << c;
    }

    // The plot decodes, at the default size.
    int w = 0, h = 0, channels = 0;
    unsigned char* pixels =
        stbi_load((out / "error_vs_time.png").string().c_str(), &w, &h, &channels, 3);
    ASSERT_NE(pixels, nullptr) << stbi_failure_reason();
    EXPECT_EQ(w, 800);
    EXPECT_EQ(h, 600);
    // Not blank: a white background with ink on it.
    size_t dark = 0;
    for (int i = 0; i < w * h; ++i) dark += pixels[3 * i] < 100 && pixels[3 * i + 1] < 100;
    EXPECT_GT(dark, 1000u);
    stbi_image_free(pixels);

    const std::string md = read_text(out / "report.md");
    for (const char* part : {"| error |", "| bf |", "| isotropic |", "| jacobi |",
                             "| quadratic |", "reference_spp_16", "error_vs_time.png",
                             "isotropic clusters", "Jacobi iteration", "every pair of input",
                             "nproc", "--eps-list 0.3,0.1", "## Time to reach an error",
                             "| reference / error |", "| reference / error_baked |",
                             "| error_baked |", "read off the baked output",
                             "| 10% | 5% | 2% | 1% |",
                             "rms_rel_error_net", "left out as dark"})
        EXPECT_TRUE(contains(md, part)) << part << "\n" << md;
    EXPECT_FALSE(contains(md, "Not measured")) << md;  // every method ran on this small scene
    // The stability section: every furnace holds (B = E / (1 - rho) within 1% in <= 100 sweeps).
    for (const char* part : {"## Stability: closed furnaces", "| box (48 triangles) | 0.9999 |",
                             "| sphere (128 triangles) | 0.9999 |"})
        EXPECT_TRUE(contains(md, part)) << part << "\n" << md;
    EXPECT_FALSE(contains(md, "| NO |")) << md;
}

TEST_F(CliReportTest, MethodsSelectTheBakes) {
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    const fs::path out = path("methods out");
    const ProcessResult r =
        run({"report", scene.string(), "--eps-list", "0.3", "--probes", "20", "--reference-spp",
             "1024", "--methods", "jacobi,error", "--no-stability", "--quiet", "--out",
             out.string()});
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    std::map<std::string, int> per_method;
    for (const std::string& line : split(read_text(out / "error_vs_time.csv"), '\n'))
        if (!line.empty()) ++per_method[split(line, ',')[0]];
    // The header, the two methods at one eps (in the report's own order) with the product's
    // baked-mesh line, the reference curve at powers of 4 up to a quarter of 1024.
    EXPECT_EQ(per_method.size(), 7u);
    EXPECT_EQ(per_method["error"], 1);
    EXPECT_EQ(per_method["error_baked"], 1);
    EXPECT_EQ(per_method["jacobi"], 1);
    for (const char* curve : {"reference_spp_16", "reference_spp_64", "reference_spp_256"})
        EXPECT_EQ(per_method[curve], 1) << curve;
    const std::string md = read_text(out / "report.md");
    EXPECT_TRUE(contains(md, "| jacobi |")) << md;
    for (const char* absent : {"| bf |", "| isotropic |", "| quadratic |", "BF refinement"})
        EXPECT_FALSE(contains(md, absent)) << absent << "\n" << md;
}

TEST_F(CliReportTest, TimingRoundsKeepTheValuesOfTheFirst) {
    // Two rounds time every bake and curve point twice; the values (probes.csv) are those of one
    // round, byte for byte, and report.md says the seconds are the faster of the two.
    fs::path scene;
    ASSERT_NO_FATAL_FAILURE(cornell_box(scene));
    auto report = [&](const fs::path& out, const char* rounds) {
        const ProcessResult r =
            run({"report", scene.string(), "--eps-list", "0.3", "--probes", "20",
                 "--reference-spp", "256", "--methods", "error", "--no-stability", "--quiet",
                 "--timing-rounds", rounds, "--out", out.string()});
        EXPECT_EQ(r.exit_code, 0) << describe(r);
    };
    const fs::path once = path("one round"), twice = path("two rounds");
    report(once, "1");
    report(twice, "2");
    EXPECT_EQ(read_text(once / "probes.csv"), read_text(twice / "probes.csv"));
    const std::string md = read_text(twice / "report.md");
    EXPECT_TRUE(contains(md, "the fastest of 2 rounds")) << md;
    EXPECT_FALSE(contains(read_text(once / "report.md"), "rounds over every bake"));
    // Each row once, not once per round: the header, error, error_baked, the curve at 16 and
    // 64 paths, and the empty piece after the last newline.
    EXPECT_EQ(split(read_text(twice / "error_vs_time.csv"), '\n').size(), 6u);
}

}  // namespace
}  // namespace clusterbake
