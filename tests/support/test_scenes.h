// Small procedural scenes for unit tests (the product's scene generators live in the engine).
#pragma once

#include <array>
#include <vector>

#include "clusterbake/scene.h"

namespace clusterbake::testing {

// nx x ny unit cubes on a floor grid with spacing 3, each cube tessellated `subdivisions`
// times per edge and each its own object. Triangles: 12 * subdivisions^2 * nx * ny.
Scene make_box_grid(int nx, int ny, int subdivisions);

// A triangle's corners as 9 floats (p0, p1, p2).
using TriangleCorners = std::array<float, 9>;

// Every triangle of the scene, sorted: compares two scenes' geometry whatever their order.
std::vector<TriangleCorners> sorted_triangle_corners(const Scene& scene);

// Appends a square grid of cells x cells quads (2 triangles each) from `origin` along u and v,
// front side u x v, with the given material and object indices.
void add_grid(Scene& scene, Vec3f origin, Vec3f u, Vec3f v, int cells, uint32_t material = 0,
              uint32_t object = 0);

// The same as one object of its own (appended to scene.objects, its triangle range set) with
// shared, indexed vertices (Scene::source_vertices), as an imported mesh has them.
void add_indexed_grid(Scene& scene, Vec3f origin, Vec3f u, Vec3f v, int cells, uint32_t material);

// Three such objects: a black 4 x 4 m floor of cells x cells quads (y = 0, facing up), a
// unit-square emitter (Le = 1, black) facing down at height 1 over its middle and, optionally,
// a black 2 x 2 m blocker at height 0.5 (facing up), which hides the emitter from every floor
// point with |x|, |z| <= 1.5.
Scene floor_under_emitter(int cells, bool blocker);

// Appends an axis-aligned box (outward normals) as one object.
void add_box(Scene& scene, Bounds3f box, int subdivisions, uint32_t material);

}  // namespace clusterbake::testing
