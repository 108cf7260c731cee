// The peak resident memory of this process so far, for reports and benchmarks.
#pragma once

namespace clusterbake {

// MiB (getrusage's ru_maxrss; Linux reports kilobytes).
double peak_rss_mb();

}  // namespace clusterbake
