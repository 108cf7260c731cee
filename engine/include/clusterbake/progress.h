// Progress reporting and cooperative cancellation, passed into every long-running engine call.
#pragma once

#include <atomic>
#include <functional>
#include <mutex>
#include <string_view>

namespace clusterbake {

class Progress {
public:
    // Called with a stage name ("import", "build", ...) and a fraction in [0, 1] of that stage.
    // Never on two threads at once: report() serialises the calls, so a callback may keep
    // state (a progress bar's last stage) without a lock of its own.
    using Callback = std::function<void(std::string_view stage, double fraction)>;

    Progress() = default;
    explicit Progress(Callback callback) : callback_(std::move(callback)) {}

    // Any thread may report (the parallel cluster build does, from its workers).
    void report(std::string_view stage, double fraction) const {
        if (!callback_) return;
        const std::lock_guard<std::mutex> lock(mutex_);
        callback_(stage, fraction);
    }

    // Any thread may request cancellation; engine loops poll cancelled() and return kCancelled.
    void cancel() { cancelled_.store(true, std::memory_order_relaxed); }
    bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }

private:
    Callback callback_;
    mutable std::mutex mutex_;  // serialises report()
    std::atomic<bool> cancelled_{false};
};

}  // namespace clusterbake
