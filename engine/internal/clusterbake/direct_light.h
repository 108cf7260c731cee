// Direct light that does not come from a surface: KHR_lights_punctual lights and the sky
// (issue "solver", section 3). The solver adds it to each leaf element's gathered irradiance, so
// it bounces like any other light, and subdivides elements across which it changes (shadow
// edges of the sun, the rim of a spot).
//
// Conventions (shared with the Monte Carlo reference, which implements them independently):
//   point, spot   color * intensity is the intensity in W/sr (the extension's candela, taken in
//                 our radiometric units, like emission in nits): H = I cos / d^2, times the range
//                 window clamp(1 - (d / range)^4, 0, 1)^2 when range > 0; a spot also times
//                 t^2, t = clamp((cos a - cos outer) / max(1e-3, cos inner - cos outer), 0, 1),
//                 a the angle between the spot's direction and the direction to the point.
//   directional   color * intensity in W/m^2 on a surface facing the light: H = E cos.
//   sky           H = integral of L(w) V(w) cos dw over the hemisphere (sky.h), estimated with
//                 cosine-weighted stratified directions, each a segment out of the scene.
// Those same sky directions tell whether an element is enclosed (no direction escapes): the
// solver's energy normalisation (radiosity.h) relies on it, so they are traced even without a
// sky.
#pragma once

#include <cstdint>
#include <vector>

#include "clusterbake/scene.h"
#include "clusterbake/sky.h"
#include "clusterbake/visibility.h"

namespace clusterbake {

// The unoccluded irradiance at x (unit normal n) from one punctual light, and the point the
// shadow segment must reach (far along the light's direction for a directional light).
Vec3f punctual_irradiance(const PunctualLight& light, Vec3f x, Vec3f n, float far_distance,
                          Vec3f& shadow_target);

struct DirectLightSample {
    Vec3f irradiance;       // the mean over the element
    // Punctual light: largest minus smallest (max channel) over the sample points, which the
    // solver uses to subdivide across shadow edges. The sky's own variation is not estimated
    // (a Monte Carlo estimate per point would be too noisy to judge by); sky light is smooth
    // except in contact shadows, which the links' refinement resolves for the bounced light.
    float spread = 0.0f;
    // The fraction of the escape directions that leave the scene. Without a sky only whether
    // any does matters (the solver's enclosed leaves): tracing then stops at the first group of
    // a quarter of the directions with one that escapes, and this is the fraction of those
    // traced.
    float escaped = 0.0f;
    size_t rays = 0;
};

class DirectLight {
public:
    // visibility may be null (nothing blocks anything; then nothing is enclosed either).
    DirectLight(const Scene& scene, const Sky* sky, const Visibility* visibility, int sky_samples);

    // Whether anything but surfaces emits.
    bool has_lights() const { return !lights_.empty(); }
    bool has_sky() const { return sky_ != nullptr; }

    // The direct light over the triangle `corners` (front normal n, scene triangle `triangle`),
    // at `points` barycentric sample points for the punctual lights and sky_samples directions
    // spread over the triangle. `seed` decorrelates elements; the result depends on nothing
    // else, so it is the same on any thread.
    DirectLightSample evaluate(const std::array<Vec3f, 3>& corners, Vec3f n, uint32_t triangle,
                               uint64_t seed) const;

private:
    std::vector<PunctualLight> lights_;  // the ones that emit
    const Sky* sky_;                     // null when it does not emit
    const Visibility* visibility_;
    int sky_samples_;
    float far_;  // beyond the scene: 4 x its diagonal
};

}  // namespace clusterbake
