// A final gather (Lischinski et al. 1993; Christensen et al. 1996): the irradiance at a single
// surface point, gathered from the solved radiosity of every leaf element, instead of the
// solution's piecewise-constant value of the leaf that holds the point.
//
// Why: a leaf's H is an average over its area. Where H varies fast over a leaf (a corner, the
// ceiling beside a lamp hanging 1 cm below it, a contact shadow) the point value differs from
// it by far more than the error of B itself. Gathering smooths: an error in one sender's B
// spreads over everything it lights, and the geometry is exact at the point.
//
//   H(x) = sum over leaf elements q of F(x -> q) V(x, q) B_q  +  direct light at x,
//
// F the exact point-to-triangle form factor (form_factor.h; q one-sided, as in the solver),
// V the visible fraction of q seen from x, and the direct light (punctual lights, sky) from
// direct_light.h at the point. Visibility is estimated with a budget of shadow rays spread in
// proportion to each element's unoccluded share F * B by systematic sampling (final_gather.cpp
// says how), and each element's visible fraction is weighted by the form-factor kernel at its
// rays' points, so that the near part of a half-hidden element counts more than the far part.
// Everything is seeded by (seed, point index), so a value depends on nothing but its inputs and
// is the same on any thread.
//
// Cost: the unoccluded pass is linear in the leaf count (boxes behind the point's tangent
// plane and unlit clusters are skipped), the rays are the budget. Meant for probes (hundreds
// to thousands of points), not for every vertex of a large scene.
#pragma once

#include <atomic>
#include <cstdint>

#include "clusterbake/direct_light.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/visibility.h"

namespace clusterbake {

struct FinalGatherSettings {
    // Shadow-ray budget per point, clamped to [1, 1e6]. On the Cornell box of ../shared 4096
    // rays gave a relative RMS of 0.0528 against a 16k-path reference, 32768 rays 0.0526: the
    // gather's own noise is small beside the solver's error.
    int rays = 4096;
    int sky_samples = 256;   // sky directions per point (DirectLight); clamped to [1, 4096]
    uint64_t seed = 1;
};

class FinalGather {
public:
    // All references must outlive this object. `solution` is the solve over `scene` (its
    // element hierarchy refers to it). visibility may be null (nothing blocks anything); sky
    // may be null (no sky).
    FinalGather(const Scene& scene, const RadiositySolution& solution, const Visibility* visibility,
                const Sky* sky, const FinalGatherSettings& settings = {});

    // H at point x on scene triangle `triangle` (on its front side, normal = its front normal).
    // `index` decorrelates points (a probe's number).
    Vec3f irradiance(Vec3f x, uint32_t triangle, uint64_t index) const;

    // Shadow rays traced so far (all threads).
    size_t rays() const;

private:
    const Scene& scene_;
    const RadiositySolution& solution_;
    const Visibility* visibility_;
    DirectLight direct_;
    FinalGatherSettings settings_;
    mutable std::atomic<size_t> rays_{0};
};

}  // namespace clusterbake
