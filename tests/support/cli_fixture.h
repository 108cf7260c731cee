// Test helper for GoogleTest files that run the real `clusterbake` binary as a subprocess
// (run_process.h). The binary comes from $CLUSTERBAKE_CLI (set by CMake for every ctest test),
// else from beside the test binary; a test skips when neither exists. Each test works in its own
// temporary directory whose name contains a space, so every path on a command line also checks
// that arguments reach the tool unsplit. Header only: the support library is also linked into
// benchmarks, which have no gtest.
#pragma once

#include <algorithm>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "run_process.h"

namespace clusterbake::testing {

// $CLUSTERBAKE_CLI, else "clusterbake" in the test binary's directory; empty when neither is a
// file. /proc/self/exe rather than argv[0], which gtest_main does not hand to tests.
inline std::filesystem::path find_cli() {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (const char* env = std::getenv("CLUSTERBAKE_CLI"); env && *env) {
        if (fs::is_regular_file(env, ec)) return env;
    }
    const fs::path self = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) {
        const fs::path beside = self.parent_path() / "clusterbake";
        if (fs::is_regular_file(beside, ec)) return beside;
    }
    return {};
}

// What gtest prints for a failed run: the command's streams, so a failure explains itself.
inline std::string describe(const ProcessResult& r) {
    return "exit " + std::to_string(r.exit_code) + (r.timed_out ? " (timed out)" : "") +
           "\n--- stdout ---\n" + r.out + "\n--- stderr ---\n" + r.err;
}

inline bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

inline std::string read_text(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A fixture with the binary, a fresh temporary directory, and run(). `label` names the
// directory ("clusterbake <label> XXXXXX"); `timeout` is far above what a run needs, so only a
// hang trips it.
class CliFixture : public ::testing::Test {
protected:
    CliFixture(std::string label, std::chrono::seconds timeout)
        : label_(std::move(label)), timeout_(timeout) {}

    void SetUp() override {
        cli_ = find_cli();
        if (cli_.empty()) {
            const char* env = std::getenv("CLUSTERBAKE_CLI");
            GTEST_SKIP() << "clusterbake binary not found: CLUSTERBAKE_CLI="
                         << (env ? env : "(unset)") << ", nor beside the test binary; build the "
                         << "'clusterbake' target";
        }
        std::string pattern =
            (std::filesystem::temp_directory_path() / ("clusterbake " + label_ + " XXXXXX"))
                .string();
        ASSERT_NE(::mkdtemp(pattern.data()), nullptr) << "mkdtemp " << pattern;
        dir_ = pattern;
    }

    void TearDown() override {
        std::error_code ec;
        if (!dir_.empty()) std::filesystem::remove_all(dir_, ec);
    }

    std::filesystem::path path(const std::string& name) const { return dir_ / name; }

    ProcessResult run(const std::vector<std::string>& args) const {
        std::vector<std::string> argv{cli_.string()};
        argv.insert(argv.end(), args.begin(), args.end());
#ifdef CLUSTERBAKE_SANITIZED
        // The sanitizers run a bake's vertex gathers some 20 times slower (60 s for the shared
        // Cornell box at eps 0.05): CLI bakes fit their vertex values there, and the gathers'
        // own tests (vertex_gather_test.cpp, clusterbake_test.cpp) check that code instead.
        if (!args.empty() && args[0] == "bake" &&
            std::find(args.begin(), args.end(), "--vertex-values") == args.end())
            argv.insert(argv.end(), {"--vertex-values", "fit"});
#endif
        ProcessResult r = run_process(argv, timeout_);
        EXPECT_FALSE(r.timed_out) << "clusterbake hung:\n" << describe(r);
        return r;
    }

    // A call that must be refused as bad usage: exit 2, nothing on stdout, and on stderr both
    // the command's usage text (`usage`) and what names the fault (`in_stderr`).
    void expect_usage_error(const std::vector<std::string>& args, const std::string& usage,
                            const std::string& in_stderr) const {
        std::string line = "clusterbake";
        for (const std::string& a : args) line += " " + a;
        SCOPED_TRACE(line);
        const ProcessResult r = run(args);
        EXPECT_EQ(r.exit_code, 2) << describe(r);
        EXPECT_TRUE(contains(r.err, usage)) << r.err;
        EXPECT_TRUE(contains(r.err, in_stderr)) << r.err;
        EXPECT_EQ(r.out, "");
    }

    std::filesystem::path cli_, dir_;

private:
    std::string label_;
    std::chrono::seconds timeout_;
};

}  // namespace clusterbake::testing
