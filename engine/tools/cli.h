// Shared pieces of the clusterbake command-line tool: argument access, exit codes, progress.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "clusterbake/clusterbake.h"
#include "clusterbake/progress.h"
#include "clusterbake/status.h"

namespace clusterbake::cli {

// Exit codes: 0 success, 1 failure of the machine (I/O, internal), 2 bad input or usage.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitCancelled = 130;  // 128 + SIGINT, as a shell reports it

// Ctrl-C cancels `progress` (the engine polls it and returns kCancelled); a second Ctrl-C kills
// the process the default way. One command per process, so one target.
void install_sigint_handler(BakeProgress& progress);

int exit_code_for(const Status& status);
// Prints "clusterbake: <message>" on stderr and returns the matching exit code.
int fail(const Status& status);
int usage_error(const std::string& message, std::string_view usage);
// Prints a command's usage on stdout (for --help) and returns kExitOk.
int print_usage(std::string_view usage);

// A cursor over argv with typed accessors; errors name the flag.
class Args {
public:
    Args(int argc, char** argv, int first) : args_(argv + first, argv + argc) {}

    bool done() const { return at_ >= args_.size(); }
    bool contains(std::string_view arg) const {
        for (const std::string& a : args_)
            if (a == arg) return true;
        return false;
    }
    std::string_view peek() const { return args_[at_]; }
    std::string next() { return args_[at_++]; }
    // The value after a flag; kInvalidInput when missing.
    Expected<std::string> value_of(std::string_view flag);

private:
    std::vector<std::string> args_;
    size_t at_ = 0;
};

// A command's one positional argument, SCENE: an argument starting with '-' that no option took
// is an unknown option; a second positional one is an error too.
Status accept_scene_argument(const std::string& arg, std::string& scene);

// --threads N: worker threads, 0 = all hardware threads.
Expected<unsigned> parse_threads(std::string_view text);

Expected<long long> parse_integer(std::string_view text, std::string_view what, long long lo,
                                  long long hi);
// The items of a comma-separated list, empty ones included ("a,,b" has three; "" has one), for
// each list option's parser to judge.
std::vector<std::string_view> split_commas(std::string_view text);
Expected<std::vector<int>> parse_int_list(std::string_view text, std::string_view what, int lo,
                                          int hi);

// The largest --seed any command takes.
inline constexpr long long kMaxSeed = 1ll << 62;

// Stores a parsed option value in `out` (converted to its type), or returns the parser's error,
// so that each flag of an option loop is one line:
//     if (arg == "--spp") parsed = assign(parse_integer(*v, "--spp", 2, 1 << 30), o.spp);
template <typename T, typename U>
Status assign(Expected<T> parsed, U& out) {
    if (!parsed) return parsed.status();
    out = U(*parsed);
    return Status::ok();
}

// A progress bar on stderr: redrawn in place on a terminal, a line per quarter otherwise.
class ProgressBar {
public:
    explicit ProgressBar(bool enabled);
    ~ProgressBar();
    // For the bake API (stages, ETA, cancellation).
    BakeProgress& bake_progress() { return progress_; }
    // For engine calls outside a bake (the reference, the report's furnaces).
    Progress& progress() { return progress_.engine(); }
    void finish();

private:
    void draw(const ProgressSnapshot& snapshot);

    bool enabled_;
    bool tty_;
    std::string stage_;
    int last_step_ = -1;
    BakeProgress progress_;
};

}  // namespace clusterbake::cli
