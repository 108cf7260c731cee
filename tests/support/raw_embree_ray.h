// A shadow segment as a raw Embree ray, for the benchmarks that time rtcOccluded directly
// against EmbreeVisibility: the segment's ends offset by 1e-4 of its length, no scene-scale
// offsets (those are the wrapper's business, and part of what is measured).
#pragma once

#include <embree3/rtcore.h>

#include "clusterbake/visibility.h"

namespace clusterbake::testing {

inline void fill_raw_ray(RTCRay& ray, const ShadowSegment& s) {
    ray.org_x = s.origin.x;
    ray.org_y = s.origin.y;
    ray.org_z = s.origin.z;
    ray.dir_x = s.target.x - s.origin.x;
    ray.dir_y = s.target.y - s.origin.y;
    ray.dir_z = s.target.z - s.origin.z;
    ray.tnear = 1e-4f;
    ray.tfar = 1.0f - 1e-4f;
    ray.time = 0.0f;
    ray.mask = 0xFFFFFFFFu;
    ray.id = 0;
    ray.flags = 0;
}

}  // namespace clusterbake::testing
