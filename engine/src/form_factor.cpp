#include "clusterbake/form_factor.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "clusterbake/check.h"
#include "fast_atan2.h"

namespace clusterbake {
namespace {

constexpr double kPi = std::numbers::pi;

// Relative tolerance for the degenerate cases of Lambert's formula: a point within 1e-12 of the
// configuration's size from the polygon's plane is on it, a vector that short is zero, an edge
// with sin(angle) below it is collinear with the point. Far above double rounding (1e-16), far
// below what float input can resolve (6e-8), and relative, so results are scale invariant.
constexpr double kDegenerate = 1e-12;

// What float input can resolve, relative to the largest coordinate: a point that float rounding
// put this close to the polygon's plane is on it. Float rounds a coordinate by up to
// FLT_EPSILON / 2 of its magnitude, and a plane through three rounded corners moves by a few
// times that (1.1e-7 of the magnitude, measured on the Cornell box of ../shared); 8 FLT_EPSILON
// (9.5e-7) leaves a margin. It matters for coincident surfaces of opposite orientation, such as
// a double-sided wall and its twin (two_sided.h) subdivided into different elements: a point of
// one, a rounding error in front of the other, sees it at distance ~0 all around, F = 1, where
// the exact answer is 0 (coplanar). Far from the origin the band is wide (1 m at 1e6 m), but
// there float coordinates are already 6 cm apart.
constexpr double kFloatResolution = 8.0 * std::numeric_limits<float>::epsilon();

// A point on the polygon's plane whose own plane is within this sine of it is coplanar with the
// polygon (F = 0). Float normals of small or thin elements are off by up to ~1e-4; below 1e-3 the
// exact limit value is either (1 + cos psi) / 2 < 2.5e-7 (a nearly flat fold) or the case the
// tolerance is for, coincident surfaces facing each other (twins, a fold shut), which exchange
// nothing.
constexpr double kCoplanarSine = 1e-3;

// The angle between two non-zero vectors, accurate near 0 and pi (unlike acos of the dot).
double angle_between(Vec3d a, Vec3d b) { return fast_atan2(length(cross(a, b)), dot(a, b)); }

// Lambert's contour sum  sum_i gamma_i (n . m_i)  for the polygon with vertices p + r[0, count)
// seen from p, with m_i = (r_i x r_i+1) / |r_i x r_i+1|; length[i] = |r_i|. Its absolute value
// divided by 2 pi is the form factor when the whole polygon is in front of p (cos_x >= 0
// everywhere).
//
// When p lies on the polygon's plane, the terms of edges collinear with p and of vertices at p are
// undefined; they take their limit as the eye moves from p along `approach` (a unit vector off
// the plane, orthogonal to n, so that the receiver's tangent plane and hence the clipped polygon
// stay the same). With the eye at e = p + eps t:
//   - a vertex at p: R = -eps t, so -t replaces it (the angle and the plane's normal only depend
//     on directions);
//   - p inside an edge (a, b) (R_a, R_b opposite): (R_a - eps t) x (R_b - eps t)
//     = eps t x (R_a - R_b), so gamma = pi and m = unit(t x (R_a - R_b));
//   - p on the edge's line outside the edge: gamma -> 0, the term vanishes.
double lambert_sum(Vec3d n, const Vec3d* r, const double* length_of, int count, Vec3d approach,
                   double scale) {
    const double zero_length = kDegenerate * scale;
    double sum = 0.0;
    for (int i = 0; i < count; ++i) {
        const int j = i + 1 == count ? 0 : i + 1;
        Vec3d ra = r[i], rb = r[j];
        double la = length_of[i], lb = length_of[j];
        const bool a_at_p = la <= zero_length, b_at_p = lb <= zero_length;
        if (a_at_p && b_at_p) continue;  // an edge of length ~0 through p: no angle
        if (a_at_p) ra = -approach, la = 1.0;
        if (b_at_p) rb = -approach, lb = 1.0;
        const Vec3d c = cross(ra, rb);
        const double s = length(c), d = dot(ra, rb);
        if (s > kDegenerate * la * lb) {
            sum += fast_atan2(s, d) * dot(n, c) / s;
            continue;
        }
        if (d >= 0.0) continue;  // p on the edge's line, outside the edge: gamma = 0
        const Vec3d m = cross(approach, ra - rb);
        const double lm = length(m);
        if (lm > 0.0) sum += kPi * dot(n, m) / lm;
    }
    return sum;
}

// A sender polygon with what does not depend on the receiving point computed once: a link
// evaluates the same sender at 4 to 16 points.
struct PreparedPolygon {
    const Vec3d* v = nullptr;  // count vertices, counter-clockwise about pn
    int count = 0;
    Vec3d pn{};                // unit front normal (zero: degenerate)
    double magnitude = 0.0;    // the largest |coordinate| of the vertices
};

PreparedPolygon prepare_polygon(const Vec3d* v, int count, Vec3d plane_normal) {
    PreparedPolygon out{v, count, normalize(plane_normal), 0.0};
    for (int i = 0; i < count; ++i)
        out.magnitude =
            std::max({out.magnitude, std::abs(v[i].x), std::abs(v[i].y), std::abs(v[i].z)});
    return out;
}

// The form factor from (p, n) to the prepared polygon (n unit length or zero). `scratch` and
// `lengths` must hold count + 1 entries.
double polygon_form_factor(Vec3d p, Vec3d n, const PreparedPolygon& polygon, Sidedness sides,
                           Vec3d* scratch, double* lengths) {
    const Vec3d* v = polygon.v;
    const int count = polygon.count;
    const Vec3d pn = polygon.pn;
    if (count < 3 || dot(n, n) == 0.0 || dot(pn, pn) == 0.0) return 0.0;

    double scale2 = 0.0;
    const double magnitude =
        std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z), polygon.magnitude});
    for (int i = 0; i < count; ++i) scale2 = std::max(scale2, dot(v[i] - p, v[i] - p));
    if (scale2 == 0.0) return 0.0;
    const double scale = std::sqrt(scale2);

    // Which side of the polygon's plane the point is on.
    const double height = dot(pn, p - v[0]);
    const bool on_plane = std::abs(height) <= kDegenerate * scale + kFloatResolution * magnitude;
    if (sides == Sidedness::kOneSided && height < 0.0 && !on_plane) return 0.0;

    // The usual case: off the polygon's plane, and every vertex strictly in front of the
    // receiver's tangent plane. Nothing is clipped and no term of Lambert's sum is degenerate,
    // so it is summed directly, with the arithmetic of the general path below (the same value),
    // without its clipping and vertex lengths. In the solver's links and the final gather
    // nearly every pair is of this kind.
    if (!on_plane) {
        bool in_front = true;
        for (int i = 0; i < count && in_front; ++i)
            in_front = dot(n, v[i] - p) > kDegenerate * scale;
        if (in_front) {
            double sum = 0.0;
            bool regular = true;
            for (int i = 0; i < count && regular; ++i) {
                const Vec3d ra = v[i] - p, rb = v[i + 1 == count ? 0 : i + 1] - p;
                const Vec3d c = cross(ra, rb);
                const double sine = length(c), d = dot(ra, rb);
                // lambert_sum's test sine > kDegenerate |ra| |rb|, squared.
                regular = sine * sine > kDegenerate * kDegenerate * dot(ra, ra) * dot(rb, rb);
                if (regular) sum += fast_atan2(sine, d) * dot(n, c) / sine;
            }
            if (regular) return std::clamp(std::abs(sum) / (2.0 * kPi), 0.0, 1.0);
        }
    }

    // The approach direction for degenerate terms: the receiver's tangent direction steepest
    // toward the side of the polygon the point is on (the front when on the plane). Zero when the
    // receiver is parallel to the polygon: on the plane that means coplanar, which exchanges
    // nothing; off the plane it is never used (no term is degenerate there).
    const Vec3d side = (height < 0.0 && !on_plane) ? -pn : pn;
    const Vec3d tangent = side - n * dot(n, side);
    const double tangent_length = length(tangent);
    if (on_plane && tangent_length <= kCoplanarSine) return 0.0;
    const Vec3d approach = tangent_length > 0.0 ? tangent * (1.0 / tangent_length) : Vec3d{};

    // Sutherland-Hodgman clip against the receiver's front half-space n . (y - p) >= 0, in
    // coordinates relative to p. Signed distances within the degenerate tolerance count as on
    // the plane (kept).
    int clipped = 0;
    bool any_front = false;
    for (int i = 0; i < count; ++i) {
        const Vec3d a = v[i] - p, b = v[i + 1 == count ? 0 : i + 1] - p;
        double sa = dot(n, a), sb = dot(n, b);
        if (std::abs(sa) <= kDegenerate * scale) sa = 0.0;
        if (std::abs(sb) <= kDegenerate * scale) sb = 0.0;
        any_front = any_front || sa > 0.0;
        if (sa >= 0.0) scratch[clipped++] = a;
        if ((sa > 0.0 && sb < 0.0) || (sa < 0.0 && sb > 0.0))
            scratch[clipped++] = a + (b - a) * (sa / (sa - sb));
    }
    // Nothing strictly in front: the polygon is behind the tangent plane or lies in it.
    if (!any_front || clipped < 3) return 0.0;

    for (int i = 0; i < clipped; ++i) lengths[i] = length(scratch[i]);
    const double f = std::abs(lambert_sum(n, scratch, lengths, clipped, approach, scale)) / (2.0 * kPi);
    return std::clamp(f, 0.0, 1.0);
}

// What FarSenders::kFarQuadrature needs of a triangle besides its corners and normal.
struct FarShape {
    double area = 0.0;
    double radius2 = 0.0;  // the largest squared centroid-to-corner distance
};

FarShape far_shape(const Vec3d* v) {
    FarShape shape;
    shape.area = 0.5 * length(cross(v[1] - v[0], v[2] - v[0]));
    const Vec3d centroid = (v[0] + v[1] + v[2]) * (1.0 / 3.0);
    for (int i = 0; i < 3; ++i)
        shape.radius2 = std::max(shape.radius2, dot(v[i] - centroid, v[i] - centroid));
    return shape;
}

// FarSenders::kFarQuadrature's rule (form_factor.h): true and `out` set where it applies.
// v: the corners, pn the unit front normal, n the receiver's unit normal (both non-zero).
bool far_form_factor(Vec3d x, Vec3d n, const Vec3d* v, Vec3d pn, double area, double radius2,
                     Sidedness sides, double& out) {
    const Vec3d centroid = (v[0] + v[1] + v[2]) * (1.0 / 3.0);
    const Vec3d to_centroid = centroid - x;
    if (dot(to_centroid, to_centroid) < kFarSenderRadii * kFarSenderRadii * radius2) return false;
    const double height = dot(pn, x - v[0]);
    if (sides == Sidedness::kOneSided && height <= 0.0) {
        out = 0.0;  // behind a one-sided sender (never on its plane: the sender is far)
        return true;
    }
    for (int i = 0; i < 3; ++i)
        if (!(dot(n, v[i] - x) > 0.0)) return false;  // cut by the tangent plane: clip exactly
    double sum = 0.0;
    for (int i = 0; i < 3; ++i) {
        // Strang and Fix: (2/3, 1/6, 1/6) and its permutations, weights 1/3.
        const Vec3d y = (v[i] * 4.0 + v[(i + 1) % 3] + v[(i + 2) % 3]) * (1.0 / 6.0);
        const Vec3d d = y - x;
        const double r2 = dot(d, d);
        sum += dot(n, d) / (r2 * r2);
    }
    out = std::clamp(area * std::abs(height) * sum / (3.0 * kPi), 0.0, 1.0);
    return true;
}

double triangle_form_factor(Vec3d p, Vec3d n, Vec3d a, Vec3d b, Vec3d c, Sidedness sides) {
    const Vec3d v[3] = {a, b, c};
    Vec3d scratch[4];
    double lengths[4];
    return polygon_form_factor(p, normalize(n), prepare_polygon(v, 3, cross(b - a, c - a)), sides,
                               scratch, lengths);
}

}  // namespace

double point_to_triangle_form_factor(Vec3f point, Vec3f normal, Vec3f a, Vec3f b, Vec3f c,
                                     Sidedness sender) {
    return triangle_form_factor(to_double(point), to_double(normal), to_double(a), to_double(b),
                                to_double(c), sender);
}

PreparedTriangle prepare_triangle(Vec3f a, Vec3f b, Vec3f c) {
    PreparedTriangle t;
    t.corners = {to_double(a), to_double(b), to_double(c)};
    const std::array<Vec3d, 3>& v = t.corners;
    const PreparedPolygon p = prepare_polygon(v.data(), 3, cross(v[1] - v[0], v[2] - v[0]));
    t.normal = p.pn;
    t.magnitude = p.magnitude;
    const FarShape shape = far_shape(v.data());
    t.area = shape.area;
    t.radius2 = shape.radius2;
    return t;
}

double point_to_triangle_form_factor(Vec3d point, Vec3d unit_normal,
                                     const PreparedTriangle& sender_triangle, Sidedness sender,
                                     FarSenders far) {
    double value = 0.0;
    if (far == FarSenders::kFarQuadrature &&
        dot(sender_triangle.normal, sender_triangle.normal) > 0.0 &&
        dot(unit_normal, unit_normal) > 0.0 &&
        far_form_factor(point, unit_normal, sender_triangle.corners.data(), sender_triangle.normal,
                        sender_triangle.area, sender_triangle.radius2, sender, value))
        return value;
    const PreparedPolygon polygon{sender_triangle.corners.data(), 3, sender_triangle.normal,
                                  sender_triangle.magnitude};
    Vec3d scratch[4];
    double lengths[4];
    return polygon_form_factor(point, unit_normal, polygon, sender, scratch, lengths);
}

double point_to_polygon_form_factor(Vec3f point, Vec3f normal, std::span<const Vec3f> polygon,
                                    Sidedness sender) {
    const int count = int(polygon.size());
    if (count < 3) return 0.0;
    std::vector<Vec3d> vertices, scratch(polygon.size() + 1);
    std::vector<double> lengths(polygon.size() + 1);
    vertices.reserve(polygon.size());
    for (Vec3f p : polygon) vertices.push_back(to_double(p));
    // Newell's normal: exact for planar polygons, robust to collinear leading vertices.
    Vec3d newell{};
    for (size_t i = 0; i < vertices.size(); ++i)
        newell = newell + cross(vertices[i], vertices[(i + 1) % vertices.size()]);
    return polygon_form_factor(to_double(point), normalize(to_double(normal)),
                               prepare_polygon(vertices.data(), count, newell), sender,
                               scratch.data(), lengths.data());
}

void point_to_triangle_form_factors(std::span<const Vec3f> points, Vec3f normal, Vec3f a, Vec3f b,
                                    Vec3f c, Sidedness sender, std::span<double> out,
                                    FarSenders far) {
    CB_CHECK(out.size() == points.size());
    const Vec3d v[3] = {to_double(a), to_double(b), to_double(c)};
    const PreparedPolygon polygon = prepare_polygon(v, 3, cross(v[1] - v[0], v[2] - v[0]));
    const Vec3d n = normalize(to_double(normal));
    Vec3d scratch[4];
    double lengths[4];
    const bool quadrature =
        far == FarSenders::kFarQuadrature && dot(polygon.pn, polygon.pn) > 0.0 && dot(n, n) > 0.0;
    const FarShape shape = quadrature ? far_shape(v) : FarShape{};
    for (size_t i = 0; i < points.size(); ++i) {
        const Vec3d x = to_double(points[i]);
        if (quadrature &&
            far_form_factor(x, n, v, polygon.pn, shape.area, shape.radius2, sender, out[i]))
            continue;
        out[i] = polygon_form_factor(x, n, polygon, sender, scratch, lengths);
    }
}

double element_form_factor(const Triangle& receiver, const Triangle& sender,
                           std::span<const TriangleSample> pattern, Sidedness sender_sides) {
    const Vec3d ra = to_double(receiver.a), rb = to_double(receiver.b), rc = to_double(receiver.c);
    const Vec3d n = cross(rb - ra, rc - ra);
    if (dot(n, n) == 0.0) return 0.0;
    const Vec3d sa = to_double(sender.a), sb = to_double(sender.b), sc = to_double(sender.c);
    // Sample points in double, so that they are exactly where the pattern puts them (no float
    // rounding toward a touching sender).
    double sum = 0.0;
    for (const TriangleSample& s : pattern) {
        const Vec3d x = ra * s.w0 + rb * s.w1 + rc * s.w2;
        sum += s.weight * triangle_form_factor(x, n, sa, sb, sc, sender_sides);
    }
    return std::clamp(sum, 0.0, 1.0);
}

double element_form_factor(const Triangle& receiver, const Triangle& sender, int sample_count,
                           Sidedness sender_sides) {
    CB_DCHECK(is_valid_triangle_sample_count(sample_count));
    const std::vector<TriangleSample> pattern = triangle_samples(sample_count);
    return element_form_factor(receiver, sender, pattern, sender_sides);
}

// ---------------------------------------------------------------------------------------------
// Bounds

namespace {

// Outward rounding of every bound, so that double rounding in the bound and in the quantity
// bounded never puts the quantity outside.
constexpr double kBoundSlack = 1e-12;
// Cones are stored in float: an axis or a triangle normal rounded to float is off by ~1e-7 rad,
// so every angular spread is widened by 1e-6 rad (cosines change by at most 1e-6).
constexpr double kAngularSlack = 1e-6;

// The Minkowski difference to - from: every y - x with x in `from`, y in `to`.
struct DifferenceBox {
    Vec3d lower, upper;
};

DifferenceBox difference_box(const Bounds3f& from, const Bounds3f& to) {
    return {to_double(to.lower) - to_double(from.upper),
            to_double(to.upper) - to_double(from.lower)};
}

std::array<Vec3d, 8> corners(const DifferenceBox& d) {
    std::array<Vec3d, 8> out;
    for (int k = 0; k < 8; ++k)
        out[size_t(k)] = {(k & 1) ? d.upper.x : d.lower.x, (k & 2) ? d.upper.y : d.lower.y,
                          (k & 4) ? d.upper.z : d.lower.z};
    return out;
}

// Distance from the origin to the box (0 when it contains the origin).
double distance_to_origin(const DifferenceBox& d) {
    auto gap = [](double lo, double hi) { return lo > 0.0 ? lo : (hi < 0.0 ? -hi : 0.0); };
    const double gx = gap(d.lower.x, d.upper.x), gy = gap(d.lower.y, d.upper.y),
                 gz = gap(d.lower.z, d.upper.z);
    return std::sqrt(gx * gx + gy * gy + gz * gz);
}

// Farthest point of the box from the origin: a corner, taken per axis.
double farthest_from_origin(const DifferenceBox& d) {
    auto far = [](double lo, double hi) { return std::max(lo * lo, hi * hi); };
    return std::sqrt(far(d.lower.x, d.upper.x) + far(d.lower.y, d.upper.y) +
                     far(d.lower.z, d.upper.z));
}

struct Cone {
    Vec3d axis;          // unit
    double half_angle;   // radians, in [0, pi]
};

constexpr Cone kFullCone{{0, 0, 1}, kPi};

Cone to_cone(const NormalCone& c) {
    const Vec3d axis = normalize(to_double(c.axis));
    if (c.is_full() || dot(axis, axis) == 0.0) return kFullCone;
    return {axis, std::acos(std::clamp(double(c.cos_half_angle), -1.0, 1.0))};
}

Cone directions(const DifferenceBox& d) {
    if (distance_to_origin(d) <= 0.0) return kFullCone;
    const Vec3d axis = normalize((d.lower + d.upper) * 0.5);
    if (dot(axis, axis) == 0.0) return kFullCone;
    // Within 90 degrees of the axis the set of directions at most theta away is a convex cone, so
    // a cone holding the box's 8 corners holds the whole box.
    double half_angle = 0.0;
    for (const Vec3d& corner : corners(d)) {
        if (dot(corner, axis) <= 0.0) return kFullCone;
        half_angle = std::max(half_angle, angle_between(axis, corner));
    }
    return {axis, std::min(kPi, half_angle + kBoundSlack)};
}

// Bounds on the clamped (one-sided) or absolute (double-sided) cosine between a normal in
// `normals` and a direction in `dirs`.
void cosine_bounds(const Cone& normals, const Cone& dirs, Sidedness sides, double& lower,
                   double& upper) {
    const double phi = angle_between(normals.axis, dirs.axis);
    const double spread = normals.half_angle + dirs.half_angle + kAngularSlack;
    const double cos_max = std::cos(std::max(0.0, phi - spread));   // smallest angle
    const double cos_min = std::cos(std::min(kPi, phi + spread));   // largest angle
    if (sides == Sidedness::kOneSided) {
        lower = std::max(0.0, cos_min);
        upper = std::max(0.0, cos_max);
    } else if (cos_min >= 0.0) {
        lower = cos_min;
        upper = cos_max;
    } else if (cos_max <= 0.0) {
        lower = -cos_max;
        upper = -cos_min;
    } else {
        lower = 0.0;
        upper = std::max(cos_max, -cos_min);
    }
    // Outward rounding; an upper bound of exactly 0 (a one-sided cone turned away by more than
    // the angular slack) stays 0, so that such links are recognised as carrying nothing.
    lower = std::max(0.0, lower - kBoundSlack);
    upper = upper > 0.0 ? std::min(1.0, upper + kBoundSlack) : 0.0;
}

}  // namespace

NormalCone direction_cone(const Bounds3f& from, const Bounds3f& to) {
    CB_DCHECK(!from.empty() && !to.empty());
    const Cone c = directions(difference_box(from, to));
    if (c.half_angle >= kPi) return {{0, 0, 1}, -1.0f};
    // Round the float cosine down (wider cone), so the returned cone stays conservative.
    const float cos_half = std::nextafter(float(std::cos(c.half_angle)), -2.0f);
    return {Vec3f(float(c.axis.x), float(c.axis.y), float(c.axis.z)), std::max(-1.0f, cos_half)};
}

double LinkGeometryBounds::kernel_lower() const {
    if (distance_upper <= 0.0) return 0.0;
    return receiver_cos_lower * sender_cos_lower / (kPi * distance_upper * distance_upper);
}

double LinkGeometryBounds::kernel_upper() const {
    const double cosines = receiver_cos_upper * sender_cos_upper;
    if (cosines <= 0.0) return 0.0;
    if (distance_lower <= 0.0) return std::numeric_limits<double>::infinity();
    return cosines / (kPi * distance_lower * distance_lower);
}

LinkGeometryBounds link_geometry_bounds(const Bounds3f& receiver,
                                        const NormalCone& receiver_normals,
                                        const Bounds3f& sender, const NormalCone& sender_normals,
                                        Sidedness receiver_sides, Sidedness sender_sides) {
    CB_DCHECK(!receiver.empty() && !sender.empty());
    const DifferenceBox d = difference_box(receiver, sender);  // y - x, receiver to sender
    LinkGeometryBounds g;
    g.distance_lower = std::max(0.0, distance_to_origin(d) * (1.0 - kBoundSlack));
    g.distance_upper = farthest_from_origin(d) * (1.0 + kBoundSlack);

    const Cone to_sender = directions(d);
    // The sender's cosine is taken against x - y: the opposite directions.
    const Cone to_receiver{-to_sender.axis, to_sender.half_angle};
    cosine_bounds(to_cone(receiver_normals), to_sender, receiver_sides, g.receiver_cos_lower,
                  g.receiver_cos_upper);
    cosine_bounds(to_cone(sender_normals), to_receiver, sender_sides, g.sender_cos_lower,
                  g.sender_cos_upper);
    return g;
}

FormFactorBounds form_factor_bounds(const LinkGeometryBounds& geometry, double sender_area) {
    FormFactorBounds f;
    const double k_upper = geometry.kernel_upper();
    f.upper = k_upper > 0.0 ? std::min(1.0, sender_area * k_upper) : 0.0;
    f.lower = std::min(f.upper, sender_area * geometry.kernel_lower());
    return f;
}

FormFactorBounds form_factor_bounds(const Bounds3f& receiver, const NormalCone& receiver_normals,
                                    const Bounds3f& sender, const NormalCone& sender_normals,
                                    double sender_area, Sidedness receiver_sides,
                                    Sidedness sender_sides) {
    return form_factor_bounds(link_geometry_bounds(receiver, receiver_normals, sender,
                                                   sender_normals, receiver_sides, sender_sides),
                              sender_area);
}

FormFactorBounds form_factor_bounds(const Triangle& receiver, const Bounds3f& sender,
                                    const NormalCone& sender_normals, double sender_area,
                                    Sidedness receiver_sides, Sidedness sender_sides) {
    return form_factor_bounds(receiver.bounds(), triangle_cone(receiver), sender, sender_normals,
                              sender_area, receiver_sides, sender_sides);
}

NormalCone triangle_cone(const Triangle& t) {
    const Vec3d a = to_double(t.a);
    const Vec3d n = normalize(cross(to_double(t.b) - a, to_double(t.c) - a));
    return {Vec3f(float(n.x), float(n.y), float(n.z)), 1.0f};
}

TransportBounds transport_bounds(const FormFactorBounds& form_factor, double visibility_lower,
                                 double visibility_upper, double radiosity_lower,
                                 double radiosity_upper) {
    return {form_factor.lower * visibility_lower * radiosity_lower,
            form_factor.upper * visibility_upper * radiosity_upper};
}

}  // namespace clusterbake
