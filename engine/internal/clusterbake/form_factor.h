// Form factors (DESIGN.md sections 3 and 5): the exact point-to-polygon form factor (Lambert's
// contour formula), element-to-element form factors averaged over receiver sample points, and
// conservative bounds on the form factor between two boxes with normal cones, for the
// error-driven refinement oracle (paper section 3.1). Pure geometry: no visibility, no radiosity.
//
// Conventions. F(x -> A) is the form factor from a differential receiving area at x, with unit
// normal n, to the area A:
//     F(x -> A) = integral over A of  cos_x cos_y / (pi r^2) dA_y,
// cos_x = n . (y - x) / r clamped at 0 (the receiver sees its front hemisphere only), cos_y the
// cosine at the sender (clamped at 0 for a one-sided sender, its absolute value for a double-sided
// one), r = |y - x|. It is dimensionless, in [0, 1], and invariant under a uniform scaling of the
// scene. The irradiance at x from a sender of uniform radiosity B (W/m^2) is H = F * V * B.
// F_ij, from element i to element j, is the area average over i of F(x -> j), so that
// A_i F_ij = A_j F_ji (reciprocity).
//
// Inputs are float (the scene's precision); everything is computed in double.
#pragma once

#include <array>
#include <span>

#include "clusterbake/bounds.h"
#include "clusterbake/cluster_tree.h"
#include "clusterbake/sampling.h"
#include "clusterbake/vec.h"

namespace clusterbake {

// Which faces of a surface take part in transport. One-sided surfaces (the DESIGN.md default)
// exchange light through their front face only: the counter-clockwise face, whose normal is
// cross(b - a, c - a). Double-sided ones through both faces.
enum class Sidedness { kOneSided, kDoubleSided };

// ---------------------------------------------------------------------------------------------
// Point to polygon (exact, unoccluded)

// The form factor F(point -> triangle abc) from a differential area at `point` with normal
// `normal` (need not be unit length; it is normalised) to the triangle, unoccluded.
//
// Exact up to rounding (relative ~1e-14), by Lambert's contour formula
//     F = 1 / (2 pi) * sum over edges i of  gamma_i * (n . m_i),
// gamma_i the angle the edge subtends at the point and m_i the unit normal of the plane through
// the point and the edge, after clipping the triangle to the point's front half-space
// n . (y - x) >= 0. The clipping matters: Lambert's formula integrates the signed cosine, so a
// part of the triangle behind the receiver's tangent plane would subtract from the part in front
// instead of counting zero. After clipping, the result is the exact form factor of the visible
// (front) part and always lies in [0, 1].
//
// `sender` = kOneSided: the triangle contributes only when its front face faces the point
// (n_abc . (point - a) > 0); otherwise 0. kDoubleSided (the default): either face, the purely
// geometric form factor.
//
// Degenerate positions give finite, meaningful values:
//   - the point on the triangle's plane (within 1e-12 of the size of the configuration, or
//     within 8 FLT_EPSILON of the largest coordinate, what float input can resolve): the
//     limit as the point approaches along its own tangent plane from the triangle's front side,
//     i.e. the value a receiving surface touching the triangle has on the line of contact. It is
//     0 for a receiver coplanar with the triangle (coplanar surfaces exchange nothing), and
//     (1 + cos psi) / 2 for a receiver meeting the triangle along an edge, psi the angle of the
//     wedge between the two surfaces (1/2 for a wall on a floor, 1 when folded shut);
//   - the point on an edge or at a vertex of the triangle: the same limit. Where the limit
//     depends on the path (a vertex, or an edge that does not lie in the receiver's tangent
//     plane, such as a room's corner), this one is a convention: finite and in [0, 1], but the
//     form factors of a closed surface seen from such a point need not sum to 1;
//   - a zero normal or a zero-area triangle: 0.
// Inputs must be finite.
double point_to_triangle_form_factor(Vec3f point, Vec3f normal, Vec3f a, Vec3f b, Vec3f c,
                                     Sidedness sender = Sidedness::kDoubleSided);

// How the point-to-triangle functions below treat a sender far from the point.
//   kExact: Lambert's formula always (point_to_triangle_form_factor's value, bit for bit).
//   kFarQuadrature: where the sender's centroid is at least kFarSenderRadii of its radii (the
//     largest centroid-to-corner distance) from the point and the whole sender is in front of
//     the point's tangent plane, the point-to-point kernel cos_x cos_y / (pi r^2) integrated
//     over the sender by the 3-point rule of degree 2 (Strang and Fix; sampling.h):
//         F = A |h| / (3 pi) * sum_k n . (y_k - x) / |y_k - x|^4,
//     h the point's height over the sender's plane; Lambert's formula elsewhere. About 3x
//     cheaper than Lambert's three angles and square roots. Over 9400 random far triangles
//     (half of them slivers, grazing receivers included) its relative error was at most
//     0.21%, the mean -0.0001% (FormFactorPoint.FarQuadratureIsWithinItsStatedError; 0.35% at
//     most with 5 radii). The solver's links and the final gather use it; the analytic cases
//     use kExact.
enum class FarSenders { kExact, kFarQuadrature };
inline constexpr double kFarSenderRadii = 6.0;

// out[i] = point_to_triangle_form_factor(points[i], normal, a, b, c, sender), bit for bit with
// kExact, with the sender's and the normal's share of the work done once (a link's receiver
// points). out.size() must equal points.size() (checked).
void point_to_triangle_form_factors(std::span<const Vec3f> points, Vec3f normal, Vec3f a, Vec3f b,
                                    Vec3f c, Sidedness sender, std::span<double> out,
                                    FarSenders far = FarSenders::kExact);

// A sender triangle with what point_to_triangle_form_factor derives from it computed once, for
// one point after another at different places (the final gather's senders).
struct PreparedTriangle {
    std::array<Vec3d, 3> corners{};
    Vec3d normal{};          // unit front normal (zero for a zero-area triangle)
    double magnitude = 0.0;  // the largest |coordinate| of the corners
    double area = 0.0;       // m^2
    double radius2 = 0.0;    // the largest squared centroid-to-corner distance, m^2
};
PreparedTriangle prepare_triangle(Vec3f a, Vec3f b, Vec3f c);

// point_to_triangle_form_factor(point, normal, a, b, c, sender), bit for bit with kExact, for
// `sender_triangle` = prepare_triangle(a, b, c) and `unit_normal` = normalize(to_double(normal)).
double point_to_triangle_form_factor(Vec3d point, Vec3d unit_normal,
                                     const PreparedTriangle& sender_triangle, Sidedness sender,
                                     FarSenders far = FarSenders::kExact);

// The same for a convex planar polygon of 3 or more vertices, counter-clockwise about its front
// normal (Newell's normal of the vertices). Used for closed forms (a square emitter) and tests.
// Non-convex or non-planar polygons give meaningless values; fewer than 3 vertices give 0.
double point_to_polygon_form_factor(Vec3f point, Vec3f normal, std::span<const Vec3f> polygon,
                                    Sidedness sender = Sidedness::kDoubleSided);

// ---------------------------------------------------------------------------------------------
// Element to element

// F_ij from receiving triangle i to sending triangle j, unoccluded: the weighted average over the
// sample points x_k of `pattern` on i (see triangle_samples() in sampling.h) of the exact
// F(x_k -> j), the receiver's normal being i's front normal. Because the inner form factor is
// exact, near and touching elements (sharing an edge or a vertex, at any angle) stay finite and
// accurate: the estimate is always in [0, 1]. The error is the quadrature error of the receiver
// average alone: where F(x -> j) is smooth over i (j entirely in front of i) it falls as h^6
// with Radon's composite rule (7 * 4^k points); where j's plane or i's tangent plane cuts the
// other element, or the elements touch, F(x -> j) has a kink and the error falls more slowly,
// about as h^2 (tests/engine/form_factor_test.cpp states measured errors). Reciprocity A_i F_ij = A_j F_ji holds to that quadrature error when
// both are one-sided (kOneSided: the kernel max(0, cos_i) max(0, cos_j) is symmetric).
//
// For the back face of a double-sided receiver, pass i with reversed winding.
// A degenerate receiver (zero area) or an empty pattern gives 0.
double element_form_factor(const Triangle& receiver, const Triangle& sender,
                           std::span<const TriangleSample> pattern,
                           Sidedness sender_sides = Sidedness::kDoubleSided);

// The same with the pattern of `sample_count` points (is_valid_triangle_sample_count(): 1, 3, 4,
// 7, 12, 16, 28, 48, ...). Builds the pattern on each call: the solver should build it once and
// use the overload above. An invalid count gives 0 (a programming error, checked in debug builds).
double element_form_factor(const Triangle& receiver, const Triangle& sender, int sample_count,
                           Sidedness sender_sides = Sidedness::kDoubleSided);

// ---------------------------------------------------------------------------------------------
// Bounds for the refinement oracle

// The cone of unit directions (y - x) / |y - x| for every x in box `from` and y in box `to`: the
// directions of the Minkowski difference box to - from. Its axis is the direction of that box's
// centre and its half-angle the largest angle to one of the box's corners (exact for this axis:
// within 90 degrees, a cone containing the 8 corners contains the box). A full cone
// (cos_half_angle = -1) when the boxes touch or overlap, or when some corner is 90 degrees or more
// from the axis. Boxes must not be empty.
NormalCone direction_cone(const Bounds3f& from, const Bounds3f& to);

// Bounds on the geometric terms of the point-to-area kernel between any receiving point x in box
// `receiver` with a unit normal n_x in cone `receiver_normals`, and any sending point y in box
// `sender` with a unit normal n_y in cone `sender_normals` (cos_half_angle = -1: any normal).
// The cosines are those of the form factor kernel:
//   receiver cosine c_x = n_x . (y - x) / r, sender cosine c_y = n_y . (x - y) / r,
// each clamped at 0 for a one-sided side and taken in absolute value for a double-sided one.
// Cosine bounds come from the angle between each normal cone and the direction cone between the
// boxes (the angle between n and u lies in [phi - alpha - delta, phi + alpha + delta], phi the
// angle between the axes, alpha and delta the half-angles). All bounds are conservative: rounded
// outward by ~1e-12, and angles widened by 1e-6 rad to cover normals and cone axes rounded to
// float. They hold simultaneously for every such (x, n_x, y, n_y).
struct LinkGeometryBounds {
    double distance_lower = 0.0;  // m; 0 when the boxes touch or overlap
    double distance_upper = 0.0;  // m
    double receiver_cos_lower = 0.0, receiver_cos_upper = 1.0;  // in [0, 1]
    double sender_cos_lower = 0.0, sender_cos_upper = 1.0;      // in [0, 1]

    // Bounds on the kernel K = c_x c_y / (pi r^2), 1/m^2. kernel_upper() is +infinity when the
    // boxes touch and both cosine upper bounds are positive.
    double kernel_lower() const;
    double kernel_upper() const;
};

LinkGeometryBounds link_geometry_bounds(const Bounds3f& receiver,
                                        const NormalCone& receiver_normals,
                                        const Bounds3f& sender, const NormalCone& sender_normals,
                                        Sidedness receiver_sides = Sidedness::kOneSided,
                                        Sidedness sender_sides = Sidedness::kOneSided);

// Bounds on the form factor F(x -> S) from any receiving point x (as above) to a sender S of
// total area `sender_area` (m^2) whose surfaces lie in the sender box with normals in the sender
// cone:
//   lower = A_S * kernel_lower, upper = min(1, A_S * kernel_upper), both in [0, 1].
// What this bounds, precisely: pointwise, lower <= min(1, A_S * K(x, y)) <= upper for every
// admissible pair, so for a single planar element (whose form factor is at most 1) the exact
// F(x -> S) = integral of K over S lies in [lower, upper], and so does F_ij, its average over a
// receiving element. For a cluster the lower bound holds for the sum over its surfaces with no
// occlusion inside the cluster (that is the visibility term's business) and the upper bound for
// the true, occluded form factor (a projected solid angle: at most 1). The lower bound is 0 when
// the boxes touch or a cone straddles the directions between the boxes; the upper bound is 1 when
// the boxes touch.
struct FormFactorBounds {
    double lower = 0.0;
    double upper = 1.0;
};

FormFactorBounds form_factor_bounds(const LinkGeometryBounds& geometry, double sender_area);
FormFactorBounds form_factor_bounds(const Bounds3f& receiver, const NormalCone& receiver_normals,
                                    const Bounds3f& sender, const NormalCone& sender_normals,
                                    double sender_area,
                                    Sidedness receiver_sides = Sidedness::kOneSided,
                                    Sidedness sender_sides = Sidedness::kOneSided);
// A surface element receiving from a cluster (or another element): the receiver's box is the
// triangle's and its cone the single direction of its front normal.
FormFactorBounds form_factor_bounds(const Triangle& receiver, const Bounds3f& sender,
                                    const NormalCone& sender_normals, double sender_area,
                                    Sidedness receiver_sides = Sidedness::kOneSided,
                                    Sidedness sender_sides = Sidedness::kOneSided);

// The cone of a single triangle: its unit front normal, half-angle 0.
NormalCone triangle_cone(const Triangle& t);

// Bounds on the transported quantity, the irradiance H = F * V * B at the receiver (W/m^2, per
// channel), from form-factor bounds, visibility bounds in [0, 1] (0 or 1 when proven, else an
// interval from samples or extinction) and the sender's radiosity bounds (W/m^2, >= 0). All
// factors are non-negative, so the bounds are the products of the lower and of the upper bounds.
struct TransportBounds {
    double lower = 0.0;
    double upper = 0.0;
    double gap() const { return upper - lower; }
};

TransportBounds transport_bounds(const FormFactorBounds& form_factor, double visibility_lower,
                                 double visibility_upper, double radiosity_lower,
                                 double radiosity_upper);

}  // namespace clusterbake
