// `clusterbake bake --probes IN.csv --probes-out OUT.csv`, run as a real subprocess
// (run_process.h) on the generated Cornell box: one finite, non-negative `Hr,Hg,Hb` line per
// probe, the floor under the light brighter than a dark corner, the "probes" stage of the report,
// and the usage and CSV errors (exit 2, the CSV's line named). The binary comes from
// $CLUSTERBAKE_CLI (set by CMake for every ctest test), else from beside the test binary; the
// tests skip when neither exists.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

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

void write_text(const fs::path& file, const std::string& text) {
    std::ofstream(file, std::ios::binary) << text;
}

const json* find_stage(const json& report, const std::string& name) {
    for (const json& s : report["stages"])
        if (s.is_object() && s.value("name", "") == name) return &s;
    return nullptr;
}

// Probes on the Cornell box (metres; make_cornell_box), 1 mm to 1 cm off their surfaces.
constexpr const char* kProbes =
    "# x,y,z,nx,ny,nz\n"
    "0.300,0.001,0.240,0,1,0\n"     // 0: floor, under the light, clear of the blocks' shadows
    "0.020,0.540,0.020,0,-1,0\n"    // 1: ceiling, front corner (no direct light)
    "\n"
    "0.278,0.270,0.550,0,0,-1\n"    // 2: back wall
    "0.550,0.270,0.280,-1,0,0\n"    // 3: red wall (x = 0.556)
    "0.005,0.270,0.280,1,0,0\n";    // 4: green wall (x = 0)
constexpr size_t kProbeCount = 5;

class CliProbes : public testing::CliFixture {
protected:
    CliProbes() : CliFixture("probes", kTimeout) {}

    void SetUp() override {
        CliFixture::SetUp();
        if (IsSkipped() || HasFatalFailure()) return;
        scene_ = path("cornell box.glb");
        const ProcessResult r = run({"sample", "cornell_box", scene_.string()});
        ASSERT_EQ(r.exit_code, 0) << describe(r);
    }

    fs::path scene_;
};

TEST_F(CliProbes, CornellBoxProbes) {
    const fs::path probes = path("probes in.csv"), values = path("probes out.csv");
    const fs::path report_file = path("report.json");
    write_text(probes, kProbes);
    const ProcessResult r = run({"bake", scene_.string(), "-o", path("out.glb").string(),
                                 "--eps", "0.05", "--probes", probes.string(), "--probes-out",
                                 values.string(), "--report", report_file.string(), "--quiet"});
    ASSERT_EQ(r.exit_code, 0) << describe(r);

    std::istringstream lines(read_text(values));
    std::vector<std::array<double, 3>> h;
    for (std::string line; std::getline(lines, line);) {
        std::array<double, 3> v{};
        char extra = 0;
        ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &extra), 3)
            << "line " << h.size() + 1 << ": '" << line << "'";
        for (double c : v) {
            EXPECT_TRUE(std::isfinite(c)) << line;
            EXPECT_GE(c, 0.0) << line;
        }
        h.push_back(v);
    }
    ASSERT_EQ(h.size(), kProbeCount) << read_text(values);
    const double floor = h[0][0] + h[0][1] + h[0][2], corner = h[1][0] + h[1][1] + h[1][2];
    EXPECT_GT(floor, 2.0 * corner) << "floor under the light " << floor << ", corner " << corner;
    // The walls all see the light directly.
    for (size_t i = 2; i < kProbeCount; ++i) EXPECT_GT(h[i][0], 0.0) << "probe " << i;

    const json report = json::parse(read_text(report_file), nullptr, false);
    ASSERT_TRUE(report.is_object()) << read_text(report_file);
    const json* stage = find_stage(report, "probes");
    ASSERT_NE(stage, nullptr) << report.dump();
    EXPECT_TRUE((*stage)["ran"].get<bool>()) << stage->dump();
}

TEST_F(CliProbes, StageDoesNotRunUnlessAsked) {
    const fs::path report_file = path("report.json");
    const ProcessResult r = run({"bake", scene_.string(), "-o", path("out.glb").string(),
                                 "--eps", "0.05", "--report", report_file.string(), "--quiet"});
    ASSERT_EQ(r.exit_code, 0) << describe(r);
    const json report = json::parse(read_text(report_file), nullptr, false);
    const json* stage = find_stage(report, "probes");
    ASSERT_NE(stage, nullptr) << report.dump();
    EXPECT_FALSE((*stage)["ran"].get<bool>()) << stage->dump();
}

TEST_F(CliProbes, FlagsGoTogether) {
    const fs::path probes = path("probes.csv");
    write_text(probes, kProbes);
    for (const std::string flag : {"--probes", "--probes-out"}) {
        const ProcessResult r =
            run({"bake", scene_.string(), "-o", path("out.glb").string(), flag, probes.string()});
        EXPECT_EQ(r.exit_code, 2) << flag << "\n" << describe(r);
        EXPECT_NE(r.err.find("--probes and --probes-out go together"), std::string::npos)
            << r.err;
    }
    EXPECT_FALSE(fs::exists(path("out.glb")));
}

TEST_F(CliProbes, BadCsvNamesTheLine) {
    const fs::path probes = path("probes.csv"), values = path("values.csv");
    write_text(probes, "# header\n0,0,0,0,1,0\n0.1,0.2,0.3,0,1\n");
    const ProcessResult r = run({"bake", scene_.string(), "-o", path("out.glb").string(),
                                 "--probes", probes.string(), "--probes-out", values.string()});
    EXPECT_EQ(r.exit_code, 2) << describe(r);
    EXPECT_NE(r.err.find(probes.string() + ":3: expected 6 numbers, got 5"), std::string::npos)
        << r.err;
    // Checked before the bake: nothing is written.
    EXPECT_FALSE(fs::exists(path("out.glb")));
    EXPECT_FALSE(fs::exists(values));
}

}  // namespace
}  // namespace clusterbake
