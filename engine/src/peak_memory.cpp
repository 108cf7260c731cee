#include "clusterbake/peak_memory.h"

#include <sys/resource.h>

namespace clusterbake {

double peak_rss_mb() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return double(usage.ru_maxrss) / 1024.0;
}

}  // namespace clusterbake
