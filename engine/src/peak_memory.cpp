#include "clusterbake/peak_memory.h"

#include <sys/resource.h>

namespace clusterbake {

double peak_rss_mb() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return double(usage.ru_maxrss) / 1024.0;
}

StageReport with_peak_memory(StageReport stage) {
    if (stage.ran && stage.peak_rss_mb == 0.0) stage.peak_rss_mb = peak_rss_mb();
    return stage;
}

}  // namespace clusterbake
