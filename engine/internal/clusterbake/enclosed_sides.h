// Back sides of double-sided triangles that face into a closed solid (the inside of a wall, a
// block, a closed prop): no light reaches them from outside, nothing outside sees them, and a
// scene whose materials are all doubleSided has about as many of them as it has triangles (the
// gas station of ../shared: 56% of the solver's leaves). make_two_sided_scene leaves their twins
// out, so they are never linked, traced, swept or output.
//
// The test, per double-sided triangle: `rays` cosine-weighted stratified rays from its centroid
// into its back half-space; the back side is enclosed when every one of them hits a triangle
// from behind (the hit triangle's front faces away from the ray: the ray is inside the surface
// it hits). A ray that escapes, or that meets a front, means the side looks out at the scene.
// A closed solid with an opening that all rays miss (below about 1/rays of the cosine-weighted
// hemisphere) is taken as closed: the light through such an opening is lost on that side.
// Emitters inside a closed solid light only its inside, which no viewer outside sees.
//
// Deterministic: the directions depend on the triangle alone.
#pragma once

#include <cstdint>
#include <vector>

#include "clusterbake/embree_device.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"

namespace clusterbake {

// Per triangle of `scene`: 1 where it is double-sided and its back side is enclosed.
// `rays` in [1, 1024]. Errors: Embree's (device or scene creation).
Expected<std::vector<uint8_t>> enclosed_back_sides(const Scene& scene, const EmbreeDevice& device,
                                                   int rays = 32);

}  // namespace clusterbake
