// How a bake's irradiance at probes is scored against the reference path tracer (path_tracer.h):
// the error issue's rms_rel_error and max_rel_error, shared by `clusterbake report` and the
// accuracy tests so that both measure the same thing.
//
// Per probe the error is relative, of H summed over the RGB channels: e = (h - ref) / ref. The
// probes are uniform by area, so an equal-weight RMS over them is the area-weighted RMS.
//
// Dark probes are left out of both the RMS and the maximum: those whose reference H is at most
// kDarkProbeFraction of the mean reference H. At such a probe a relative error says nothing of
// the bake: on the floor under a box of the shared Cornell box the reference found H = 1.6e-7,
// 1e-6 of the mean, with 90% standard error, and a bake's 0.002 there (1.5% of the mean) made
// the RMS over 300 probes 817 instead of 0.041. Probes the reference excluded (touching another
// surface) and values that are not finite (a probe no bake surface faces) are skipped too.
//
// The reference's own noise adds to every measured error: for an unbiased reference,
// E[e^2] = e_true^2 + (se / ref)^2. `net_rms` removes it in quadrature (floored at 0), which
// is the estimate of the bake's error against the exact answer; `rms` keeps it.
#pragma once

#include <cmath>
#include <cstddef>
#include <span>

#include "clusterbake/path_tracer.h"
#include "clusterbake/vec.h"

namespace clusterbake {

inline constexpr double kDarkProbeFraction = 0.01;

// The scalar a probe is scored by: H summed over the channels; and its standard error from
// independent per-channel standard errors (summed in quadrature).
inline double channel_sum(Vec3f h) { return double(h.x) + h.y + h.z; }
inline double channel_sum_standard_error(Vec3f se) {
    return std::sqrt(double(se.x) * se.x + double(se.y) * se.y + double(se.z) * se.z);
}

struct ProbeErrorStats {
    double rms = NAN;      // relative RMS over the scored probes, the reference's noise included
    double net_rms = NAN;  // the same with the reference's noise removed in quadrature
    double max = NAN;      // the largest |relative error| over the scored probes
    double median = NAN;   // the median |relative error| over them: the typical probe, where a
                           // few probes at a sharp feature can dominate the RMS
    double noise = NAN;    // RMS of the reference's relative standard error over them
    size_t scored = 0;     // probes in the statistics
    size_t dark = 0;       // probes left out as dark (finite values only)
};

// values[i] is the bake's H at probe i; pairs beyond the shorter span are ignored. NaN
// statistics when no probe is scored.
ProbeErrorStats probe_errors(std::span<const Vec3f> values,
                             std::span<const ReferenceValue> reference);

}  // namespace clusterbake
