#include "cli.h"

#include <signal.h>

#include <unistd.h>

#include <charconv>
#include <cstdio>

namespace clusterbake::cli {

namespace {
// The handler only sets the cancellation flag (a lock-free atomic store, which is
// async-signal-safe). SA_RESETHAND restores the default action for a second Ctrl-C.
BakeProgress* g_cancel_target = nullptr;
extern "C" void on_sigint(int) {
    if (g_cancel_target) g_cancel_target->cancel();
}
}  // namespace

void install_sigint_handler(BakeProgress& progress) {
    g_cancel_target = &progress;
    struct sigaction action {};
    action.sa_handler = on_sigint;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESETHAND;
    sigaction(SIGINT, &action, nullptr);
}

int exit_code_for(const Status& status) {
    switch (status.code()) {
        case StatusCode::kOk: return kExitOk;
        case StatusCode::kInvalidInput:
        case StatusCode::kUnsupported:
        case StatusCode::kTooLarge:
        case StatusCode::kNothingToBake: return kExitBadInput;
        default: return kExitFailure;
    }
}

int fail(const Status& status) {
    std::fprintf(stderr, "clusterbake: %s\n", status.message().c_str());
    return exit_code_for(status);
}

int usage_error(const std::string& message, std::string_view usage) {
    std::fprintf(stderr, "clusterbake: %s\n%.*s", message.c_str(), int(usage.size()), usage.data());
    return kExitBadInput;
}

int print_usage(std::string_view usage) {
    std::fwrite(usage.data(), 1, usage.size(), stdout);
    return kExitOk;
}

Expected<std::string> Args::value_of(std::string_view flag) {
    if (done()) return Status(StatusCode::kInvalidInput, std::string(flag) + " needs a value");
    return next();
}

Status accept_scene_argument(const std::string& arg, std::string& scene) {
    if (arg.starts_with("-")) return {StatusCode::kInvalidInput, "unknown option " + arg};
    if (!scene.empty()) return {StatusCode::kInvalidInput, "more than one SCENE given: " + arg};
    scene = arg;
    return Status::ok();
}

Expected<unsigned> parse_threads(std::string_view text) {
    Expected<long long> n = parse_integer(text, "--threads", 0, 1024);
    if (!n) return n.status();
    return unsigned(*n);
}

Expected<long long> parse_integer(std::string_view text, std::string_view what, long long lo,
                                  long long hi) {
    long long value = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size() || value < lo || value > hi)
        return Status(StatusCode::kInvalidInput,
                      std::string(what) + ": expected an integer in [" + std::to_string(lo) + ", " +
                          std::to_string(hi) + "], got '" + std::string(text) + "'");
    return value;
}

std::vector<std::string_view> split_commas(std::string_view text) {
    std::vector<std::string_view> items;
    size_t start = 0;
    while (start <= text.size()) {
        const size_t comma = std::min(text.find(',', start), text.size());
        items.push_back(text.substr(start, comma - start));
        start = comma + 1;
    }
    return items;
}

Expected<std::vector<int>> parse_int_list(std::string_view text, std::string_view what, int lo,
                                          int hi) {
    std::vector<int> values;
    for (std::string_view item : split_commas(text)) {
        Expected<long long> v = parse_integer(item, what, lo, hi);
        if (!v) return v.status();
        values.push_back(int(*v));
    }
    return values;
}

ProgressBar::ProgressBar(bool enabled)
    : enabled_(enabled),
      tty_(isatty(STDERR_FILENO) != 0),
      progress_([this](const ProgressSnapshot& snapshot) { draw(snapshot); }) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::draw(const ProgressSnapshot& snapshot) {
    if (!enabled_ || snapshot.stage == "done") return;
    // A bake names its stage and the engine's step within it ("solve/refine"); the other
    // commands report engine steps alone.
    const bool bake = snapshot.stage != "queued";
    const std::string label = !bake                    ? snapshot.detail
                              : snapshot.detail.empty() ? snapshot.stage
                                                        : snapshot.stage + "/" + snapshot.detail;
    if (label.empty()) return;
    const double fraction = snapshot.stage_fraction;
    if (label != stage_) {
        if (tty_ && !stage_.empty()) std::fputc('\n', stderr);
        stage_ = label;
        last_step_ = -1;
    }
    // 40 cells on a terminal; otherwise one line at 0, 25, 50, 75 and 100 %.
    const int step = tty_ ? int(fraction * 40.0) : int(fraction * 4.0);
    if (step == last_step_) return;
    last_step_ = step;
    char eta[48] = "";
    if (bake && snapshot.eta_seconds >= 0.0 && snapshot.fraction < 1.0)
        std::snprintf(eta, sizeof eta, " (bake %d%%, about %.0f s left)",
                      int(snapshot.fraction * 100.0), snapshot.eta_seconds);
    if (tty_) {
        std::fprintf(stderr, "\r%-14s [%-40s] %3d%%%s", stage_.c_str(),
                     std::string(step, '#').c_str(), int(fraction * 100.0), eta);
    } else {
        std::fprintf(stderr, "%s: %d%%%s\n", stage_.c_str(), step * 25, eta);
    }
    std::fflush(stderr);
}

void ProgressBar::finish() {
    if (enabled_ && tty_ && !stage_.empty()) std::fputc('\n', stderr);
    stage_.clear();
}

}  // namespace clusterbake::cli
