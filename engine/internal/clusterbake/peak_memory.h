// The peak resident memory of this process so far, for reports and benchmarks.
#pragma once

#include <utility>
#include <vector>

#include "clusterbake/clusterbake.h"

namespace clusterbake {

// MiB (getrusage's ru_maxrss; Linux reports kilobytes).
double peak_rss_mb();

// `stage`, if it ran and has no peak yet, with its peak_rss_mb set to the peak so far: recorded
// as each stage ends, so that a report shows which stage raised it.
StageReport with_peak_memory(StageReport stage);

// A report's stages, each stamped with with_peak_memory as it is recorded (when it ends).
struct StageLog {
    std::vector<StageReport>& stages;
    void push_back(StageReport stage) { stages.push_back(with_peak_memory(std::move(stage))); }
};

}  // namespace clusterbake
