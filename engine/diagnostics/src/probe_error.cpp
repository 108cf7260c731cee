#include "clusterbake/probe_error.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace clusterbake {
ProbeErrorStats probe_errors(std::span<const Vec3f> values,
                             std::span<const ReferenceValue> reference) {
    double mean = 0.0;
    size_t counted = 0;
    for (const ReferenceValue& r : reference) {
        if (r.excluded) continue;
        mean += channel_sum(r.irradiance);
        ++counted;
    }
    mean = counted ? mean / double(counted) : 0.0;
    const double dark_below = kDarkProbeFraction * mean;

    ProbeErrorStats out;
    double squared = 0.0, noise = 0.0, worst = 0.0;
    std::vector<double> magnitudes;
    const size_t n = std::min(values.size(), reference.size());
    for (size_t i = 0; i < n; ++i) {
        const ReferenceValue& r = reference[i];
        const Vec3f h = values[i];
        if (r.excluded || !std::isfinite(h.x) || !std::isfinite(h.y) || !std::isfinite(h.z))
            continue;
        const double ref = channel_sum(r.irradiance);
        if (!(ref > dark_below) || !(ref > 0.0)) {
            ++out.dark;
            continue;
        }
        const double e = (channel_sum(h) - ref) / ref;
        const double se = channel_sum_standard_error(r.standard_error) / ref;
        squared += e * e;
        noise += se * se;
        worst = std::max(worst, std::fabs(e));
        magnitudes.push_back(std::fabs(e));
        ++out.scored;
    }
    if (out.scored > 0) {
        const double count = double(out.scored);
        out.rms = std::sqrt(squared / count);
        out.noise = std::sqrt(noise / count);
        out.net_rms = std::sqrt(std::max(0.0, squared / count - noise / count));
        out.max = worst;
        const size_t mid = magnitudes.size() / 2;
        std::nth_element(magnitudes.begin(), magnitudes.begin() + mid, magnitudes.end());
        out.median = magnitudes[mid];
        if (magnitudes.size() % 2 == 0)
            out.median = 0.5 * (out.median + *std::max_element(magnitudes.begin(),
                                                                magnitudes.begin() + mid));
    }
    return out;
}

}  // namespace clusterbake
