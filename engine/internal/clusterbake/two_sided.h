// Double-sided surfaces (glTF doubleSided, DESIGN.md 3) for the solver, which is one-sided:
// every triangle of a double-sided material gets a twin with the opposite winding, so each side
// gathers, reflects and emits on its own, and light on one side of a wall never shows on the
// other. Shadow rays are unaffected: a twin coincides with its triangle, and segment ends ignore
// coincident geometry (visibility.h).
//
// A back side that faces into a closed solid (enclosed_sides.h) gets no twin when make_two_sided_
// scene is given them: no light reaches it and nothing outside sees it.
//
// The output shows both sides (refined_mesh.h: a back side is a second, oppositely wound copy
// of the surface with its own values, and the material single-sided), unless the bake is asked
// for one side per input triangle (BakeSettings::double_sided "brighter", and the original
// mesh, whose topology is kept): then each input triangle takes the side that receives more
// light (the larger area-averaged irradiance, summed over the channels), for a room seen from
// inside the inside, for a thin leaf lit from above the top, and a viewer shows it on both.
#pragma once

#include <cstdint>
#include <vector>

#include "clusterbake/scene.h"

namespace clusterbake {

struct TwoSidedScene {
    // The input's triangles [0, n) in their order, then the twins. Materials, lights, camera and
    // objects are the input's; objects cover only [0, n), so code that walks objects (export,
    // preview) sees the input triangles alone.
    Scene scene;
    std::vector<uint32_t> source_triangle;  // per triangle of `scene`: the input triangle
    std::vector<uint32_t> twin;             // per input triangle: its twin, or UINT32_MAX
    size_t enclosed_left_out = 0;           // double-sided triangles given no twin (enclosed)
    size_t twins() const { return scene.triangle_count() - twin.size(); }
};

// `enclosed`, when given (one entry per input triangle), marks the back sides to leave out.
TwoSidedScene make_two_sided_scene(const Scene& input,
                                   const std::vector<uint8_t>* enclosed = nullptr);

// Per input triangle, the triangle of the two-sided scene whose side is output: the triangle
// itself, or its twin where the twin receives more (irradiance per triangle of `two_sided`).
std::vector<uint32_t> output_sides(const TwoSidedScene& two_sided,
                                   const std::vector<Vec3f>& triangle_irradiance);

// Per triangle of `two_sided.scene`, the other side of the same surface: an input triangle's
// twin, a twin's input triangle, or UINT32_MAX.
std::vector<uint32_t> other_sides(const TwoSidedScene& two_sided);

}  // namespace clusterbake
