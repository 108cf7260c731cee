// BakeProgress (clusterbake.h): the engine's sub-stage reports mapped onto the bake's stages,
// an overall fraction from each stage's usual share of a bake, and an ETA from the rate so far.
#include <algorithm>

#include "clusterbake/clusterbake.h"

namespace clusterbake {
namespace {

struct StageShare {
    std::string_view name;
    double share;  // of a whole bake with gathered vertex values, measured on mid-size scenes
};
// The furnished room at the default eps (the main job): solve 33 s, vertex gathers with output
// refinement 39 s, the rest under 1 s. A bake with fitted values skips the gathers' share.
constexpr StageShare kStages[] = {
    {"import", 0.02}, {"hierarchy", 0.03}, {"visibility", 0.03}, {"solve", 0.45},
    {"gather", 0.40}, {"export", 0.04},    {"probes", 0.02},     {"preview", 0.01},
};

}  // namespace

BakeProgress::BakeProgress(Callback callback)
    : callback_(std::move(callback)),
      start_(std::chrono::steady_clock::now()),
      engine_([this](std::string_view detail, double fraction) { update(detail, fraction); }) {
    state_.stage = "queued";
}

void BakeProgress::begin_stage(std::string_view stage) {
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        double before = 0.0;
        stage_weight_ = 0.0;
        for (const StageShare& s : kStages) {
            if (s.name == stage) {
                stage_weight_ = s.share;
                break;
            }
            before += s.share;
        }
        if (stage == "done") before = 1.0;
        // Stages a bake leaves out are skipped, so the fraction only ever grows.
        stage_start_fraction_ = std::max(before, state_.fraction);
        state_.stage = std::string(stage);
        state_.detail.clear();
        state_.stage_fraction = stage == "done" ? 1.0 : 0.0;
        state_.fraction = stage_start_fraction_;
    }
    notify();
}

void BakeProgress::notify() {
    if (!callback_) return;
    const ProgressSnapshot now = snapshot();
    const std::lock_guard<std::mutex> lock(callback_mutex_);
    callback_(now);
}

void BakeProgress::restart() {
    const std::lock_guard<std::mutex> lock(mutex_);
    start_ = std::chrono::steady_clock::now();
    state_ = ProgressSnapshot{};
    state_.stage = "queued";
    stage_start_fraction_ = stage_weight_ = 0.0;
}

void BakeProgress::update(std::string_view detail, double fraction) {
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        state_.detail = std::string(detail);
        state_.stage_fraction = std::clamp(fraction, 0.0, 1.0);
        state_.fraction = std::max(state_.fraction,
                                   std::min(1.0, stage_start_fraction_ +
                                                     stage_weight_ * state_.stage_fraction));
    }
    notify();
}

ProgressSnapshot BakeProgress::snapshot() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    ProgressSnapshot out = state_;
    out.elapsed_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    // The rate so far, once there is enough of it to extrapolate.
    out.eta_seconds = out.fraction >= 1.0    ? 0.0
                      : out.fraction > 0.02 ? out.elapsed_seconds * (1.0 - out.fraction) /
                                                  out.fraction
                                            : -1.0;
    out.cancelled = engine_.cancelled();
    return out;
}

}  // namespace clusterbake
