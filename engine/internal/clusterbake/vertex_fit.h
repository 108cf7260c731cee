// The L2 fit of element values onto the vertex basis: the per-vertex values of both mesh modes,
// the original mode's on the primitive's own vertices (gltf_export.h) and the refined mode's on
// the refined mesh's (refined_mesh.h, step 5).
//
// Given a field f over a primitive's triangles, linear inside each triangle (three corner
// values) or constant (three equal corner values), finds the piecewise-linear function
// g = sum_i x_i phi_i (phi_i the hat function of vertex i) closest to f in L2 over the surface:
// M x = b with the consistent mass matrix M_ij = integral phi_i phi_j, assembled per triangle as
// area/12 * [[2,1,1],[1,2,1],[1,1,2]], and b_i = integral phi_i f = area/12 * (2 f_i + f_j +
// f_k) per triangle for a linear f. M is symmetric positive definite on the vertices that some
// triangle uses, so conjugate gradients (Jacobi preconditioned, double precision, one solve per
// colour channel) converge; vertices that no triangle uses get 0.
//
// Why not the naive per-vertex average of the adjacent elements' values: g is the best L2
// approximation of f in the space of vertex colours, so a field the vertex basis can represent
// (e.g. a linear gradient) is reproduced exactly and the error elsewhere is the smallest
// possible. Averaging weights a large and a tiny triangle alike, which biases a vertex toward
// whichever side has more (small) triangles, and it smears a constant region into its
// neighbours; on a strip half lit, half dark the averaged vertex values carry a wrong total
// energy (integral of g != integral of f), the L2 fit keeps it (the basis sums to 1).
// The price: g may overshoot (or go slightly negative) beside a discontinuity, Gibbs-like;
// COLOR_0 clamps, _IRRADIANCE keeps the raw fit.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "clusterbake/vec.h"

namespace clusterbake {

struct Scene;  // scene.h

// How the solve went (the worst of the three channels), for reports and tests.
struct FitStats {
    int iterations = 0;          // the largest CG iteration count over the three channels
    double relative_residual = 0;  // the largest final |r| / |b| over the channels
};

// triangles: vertex indices (< vertex_count); triangle_areas: m^2 (any positive scale works,
// the fit does not depend on it); corner_values: f at the three corners, in the triangle's
// corner order. Triangles with an area <= 0 or non-finite values, or an index out of range, are
// a caller bug (CHECK). Converges to a relative residual of 1e-7 or stops after
// min(2 * vertex_count + 10, 100000) iterations.
std::vector<Vec3f> fit_vertex_values(size_t vertex_count,
                                     std::span<const std::array<uint32_t, 3>> triangles,
                                     std::span<const float> triangle_areas,
                                     std::span<const std::array<Vec3f, 3>> corner_values,
                                     FitStats* stats = nullptr);

// The same for one Scene object: its triangles are Scene::source_vertices and Scene::area over
// [first_triangle, first_triangle + triangle_count); corner_values holds that many entries, in
// the order of the Scene's (possibly re-wound) corners p0, p1, p2.
std::vector<Vec3f> fit_object_vertex_values(const Scene& scene, size_t object,
                                            size_t vertex_count,
                                            std::span<const std::array<Vec3f, 3>> corner_values,
                                            FitStats* stats = nullptr);

}  // namespace clusterbake
