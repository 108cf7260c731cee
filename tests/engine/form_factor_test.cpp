#include "clusterbake/form_factor.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numbers>
#include <sstream>
#include <vector>

#include "clusterbake/sampling.h"
#include "form_factor_closed_forms.h"

namespace clusterbake {
namespace {

constexpr double kPi = std::numbers::pi;

double relative_error(double value, double reference) {
    return std::abs(value - reference) / std::abs(reference);
}

// The two triangles of a planar quad p0 p1 p2 p3, counter-clockwise about its front normal.
std::array<Triangle, 2> quad(Vec3f p0, Vec3f p1, Vec3f p2, Vec3f p3) {
    return {Triangle{p0, p1, p2}, Triangle{p0, p2, p3}};
}

double point_to_triangles(Vec3f x, Vec3f n, std::span<const Triangle> tris, Sidedness sides) {
    double sum = 0.0;
    for (const Triangle& t : tris) sum += point_to_triangle_form_factor(x, n, t.a, t.b, t.c, sides);
    return sum;
}

// The form factor from the union of `receiver` triangles to the union of `sender` triangles:
// sum_t sum_u A_t F_tu / sum_t A_t.
double surface_form_factor(std::span<const Triangle> receiver, std::span<const Triangle> sender,
                           int samples, Sidedness sides = Sidedness::kOneSided) {
    const std::vector<TriangleSample> pattern = triangle_samples(samples);
    double sum = 0.0, area = 0.0;
    for (const Triangle& t : receiver) {
        for (const Triangle& u : sender) sum += t.area() * element_form_factor(t, u, pattern, sides);
        area += t.area();
    }
    return sum / area;
}

// The unit square [0,1]^2 at height z, front normal +z or -z.
std::array<Triangle, 2> unit_square_z(float z, bool facing_up) {
    if (facing_up) return quad({0, 0, z}, {1, 0, z}, {1, 1, z}, {0, 1, z});
    return quad({0, 0, z}, {0, 1, z}, {1, 1, z}, {1, 0, z});
}

// --------------------------------------------------------------------------------------------
// Point to polygon

TEST(FormFactorPoint, SquareOnAxisMatchesClosedForm) {
    // A unit square centred on the z axis, facing down, seen from a point on the axis facing up.
    for (double h : {0.001, 0.01, 0.1, 0.5, 1.0, 2.0, 10.0, 1000.0}) {
        const float z = float(h);
        const std::array<Vec3f, 4> square = {
            Vec3f{-0.5f, -0.5f, z}, Vec3f{-0.5f, 0.5f, z}, Vec3f{0.5f, 0.5f, z},
            Vec3f{0.5f, -0.5f, z}};
        const double expected = closed_forms::point_on_axis_of_square(1.0, double(z));
        const Vec3f x{0, 0, 0}, n{0, 0, 1};
        // Exact up to rounding: 1e-9 relative (the formula and Lambert's sum agree to ~1e-15).
        const double as_polygon = point_to_polygon_form_factor(x, n, square);
        EXPECT_LT(relative_error(as_polygon, expected), 1e-9) << "h = " << h;
        const auto tris = quad(square[0], square[1], square[2], square[3]);
        const double as_triangles = point_to_triangles(x, n, tris, Sidedness::kOneSided);
        EXPECT_LT(relative_error(as_triangles, expected), 1e-9) << "h = " << h;
    }
    // The catalogue value at h = 1/2 (A = 1): (2/pi) sqrt(2) atan(1/sqrt 2) = 0.5541...
    EXPECT_NEAR(closed_forms::point_on_axis_of_square(1.0, 0.5),
                2.0 / kPi * std::sqrt(2.0) * std::atan(1.0 / std::sqrt(2.0)), 1e-15);
}

TEST(FormFactorPoint, RectangleOverCornerMatchesClosedForm) {
    struct Case {
        float a, b, c;
    };
    for (const Case k : {Case{1, 1, 1}, Case{2, 0.5f, 0.25f}, Case{0.1f, 3, 2}, Case{5, 5, 0.01f}}) {
        // Rectangle [0,a] x [0,b] at height c, facing down; the point at the origin facing up.
        const auto tris = quad({0, 0, k.c}, {0, k.b, k.c}, {k.a, k.b, k.c}, {k.a, 0, k.c});
        const double f = point_to_triangles({0, 0, 0}, {0, 0, 1}, tris, Sidedness::kOneSided);
        const double expected = closed_forms::point_parallel_rectangle_corner(k.a, k.b, k.c);
        EXPECT_LT(relative_error(f, expected), 1e-9) << k.a << " " << k.b << " " << k.c;
    }
}

TEST(FormFactorPoint, HemisphereClippingKeepsOnlyTheFrontPart) {
    // A 2 x 2 square in the plane x = 1, facing the point (normal -x), centred on the point's
    // tangent plane z = 0: each of its two triangles lies half behind that plane. Only the upper
    // half counts: twice the perpendicular-rectangle closed form with a = b = c = 1. Lambert's
    // formula without clipping would give 0 (the lower half cancels the upper one).
    const auto tris = quad({1, -1, -1}, {1, -1, 1}, {1, 1, 1}, {1, 1, -1});
    ASSERT_LT(dot(tris[0].unit_normal(), Vec3f{1, 0, 0}), 0.0f);
    const double expected = 2.0 * closed_forms::point_perpendicular_rectangle_corner(1, 1, 1);
    for (Sidedness sides : {Sidedness::kOneSided, Sidedness::kDoubleSided}) {
        const double f = point_to_triangles({0, 0, 0}, {0, 0, 1}, tris, sides);
        EXPECT_LT(relative_error(f, expected), 1e-12);
    }
    // Each triangle alone is in [0, 1] and positive (its clipped part is visible).
    for (const Triangle& t : tris) {
        const double f = point_to_triangle_form_factor({0, 0, 0}, {0, 0, 1}, t.a, t.b, t.c);
        EXPECT_GT(f, 0.0);
        EXPECT_LE(f, 1.0);
    }
    // The catalogue value for a = b = c = 1: (1/2pi) (pi/4 - atan(1/sqrt 2) / sqrt 2) = 0.05573.
    EXPECT_NEAR(closed_forms::point_perpendicular_rectangle_corner(1, 1, 1), 0.0557341, 1e-6);
}

Vec3f random_unit(Pcg32& rng) {
    const double z = rng.uniform(-1, 1), phi = rng.uniform(0, 2 * kPi);
    const double r = std::sqrt(std::max(0.0, 1 - z * z));
    return {float(r * std::cos(phi)), float(r * std::sin(phi)), float(z)};
}

Vec3f random_point(Pcg32& rng, double extent) {
    return {float(rng.uniform(-extent, extent)), float(rng.uniform(-extent, extent)),
            float(rng.uniform(-extent, extent))};
}

// Brute-force reference: the kernel max(0, cos_x) |cos_y| / (pi r^2) integrated over the
// triangle with a fine composite quadrature (12 points on each of 4^6 sub-triangles).
double brute_force_form_factor(Vec3f x, Vec3f n, const Triangle& t,
                               const std::vector<TriangleSample>& pattern) {
    const Vec3f tn = t.unit_normal();
    double sum = 0.0;
    for (const TriangleSample& s : pattern) {
        const double yx = s.w0 * t.a.x + s.w1 * t.b.x + s.w2 * t.c.x - x.x;
        const double yy = s.w0 * t.a.y + s.w1 * t.b.y + s.w2 * t.c.y - x.y;
        const double yz = s.w0 * t.a.z + s.w1 * t.b.z + s.w2 * t.c.z - x.z;
        const double r2 = yx * yx + yy * yy + yz * yz, r = std::sqrt(r2);
        const double cx = std::max(0.0, (n.x * yx + n.y * yy + n.z * yz) / r);
        const double cy = std::abs(tn.x * yx + tn.y * yy + tn.z * yz) / r;
        sum += s.weight * cx * cy / (kPi * r2);
    }
    return sum * t.area();
}

TEST(FormFactorPoint, RandomTrianglesMatchBruteForceIntegration) {
    // Random triangles at distances comparable to their size, many straddling the receiver's
    // tangent plane. The reference integrates the clamped kernel directly, so it checks Lambert's
    // formula and the clipping independently. Its own error comes from the kink of max(0, cos_x)
    // along the tangent plane: tolerance 2e-4 relative with an absolute floor of 1e-6.
    const std::vector<TriangleSample> fine = triangle_samples(12 * 4096);
    Pcg32 rng(0xf0f0, 1);
    int straddling = 0;
    for (int k = 0; k < 40; ++k) {
        const Vec3f x{0, 0, 0}, n = random_unit(rng);
        Triangle t{random_point(rng, 1), random_point(rng, 1), random_point(rng, 1)};
        // Keep the triangle at least 0.3 away from the point (the reference is not accurate
        // next to the singularity) and not too thin.
        const Vec3f centroid = (t.a + t.b + t.c) / 3.0f;
        if (length(centroid) < 0.3f) t = {t.a + n, t.b + n, t.c + n};
        if (t.area() < 0.05) continue;
        const float sa = dot(n, t.a), sb = dot(n, t.b), sc = dot(n, t.c);
        const bool straddles = std::min({sa, sb, sc}) < 0 && std::max({sa, sb, sc}) > 0;
        straddling += straddles;
        const double f = point_to_triangle_form_factor(x, n, t.a, t.b, t.c);
        const double reference = brute_force_form_factor(x, n, t, fine);
        EXPECT_NEAR(f, reference, 2e-4 * reference + 1e-6)
            << "case " << k << (straddles ? " (straddling)" : "");
    }
    EXPECT_GE(straddling, 5);  // the clipping was exercised
}

TEST(FormFactorPoint, OneSidedBackFacingIsZero) {
    const auto down = unit_square_z(1.0f, /*facing_up=*/false);  // faces the origin
    const auto up = unit_square_z(1.0f, /*facing_up=*/true);     // shows its back to the origin
    const Vec3f x{0.3f, 0.6f, 0}, n{0, 0, 1};
    const double front = point_to_triangles(x, n, down, Sidedness::kOneSided);
    EXPECT_GT(front, 0.1);
    EXPECT_EQ(point_to_triangles(x, n, up, Sidedness::kOneSided), 0.0);
    // Double-sided: the back face counts, with the same value as the front.
    EXPECT_NEAR(point_to_triangles(x, n, up, Sidedness::kDoubleSided), front, 1e-15);
    EXPECT_NEAR(point_to_triangles(x, n, down, Sidedness::kDoubleSided), front, 1e-15);
    // A triangle entirely behind the receiver's tangent plane: 0 either way.
    const auto below = unit_square_z(-1.0f, /*facing_up=*/true);
    EXPECT_EQ(point_to_triangles(x, n, below, Sidedness::kOneSided), 0.0);
    EXPECT_EQ(point_to_triangles(x, n, below, Sidedness::kDoubleSided), 0.0);
}

// The 12 triangles of the cube [0,1]^3, front faces inward.
std::vector<Triangle> inward_cube() {
    const std::array<std::array<Vec3f, 4>, 6> faces = {{
        {Vec3f{0, 0, 0}, Vec3f{1, 0, 0}, Vec3f{1, 1, 0}, Vec3f{0, 1, 0}},  // z = 0, +z
        {Vec3f{0, 0, 1}, Vec3f{0, 1, 1}, Vec3f{1, 1, 1}, Vec3f{1, 0, 1}},  // z = 1, -z
        {Vec3f{0, 0, 0}, Vec3f{0, 0, 1}, Vec3f{1, 0, 1}, Vec3f{1, 0, 0}},  // y = 0, +y
        {Vec3f{0, 1, 0}, Vec3f{1, 1, 0}, Vec3f{1, 1, 1}, Vec3f{0, 1, 1}},  // y = 1, -y
        {Vec3f{0, 0, 0}, Vec3f{0, 1, 0}, Vec3f{0, 1, 1}, Vec3f{0, 0, 1}},  // x = 0, +x
        {Vec3f{1, 0, 0}, Vec3f{1, 0, 1}, Vec3f{1, 1, 1}, Vec3f{1, 1, 0}},  // x = 1, -x
    }};
    std::vector<Triangle> out;
    for (const auto& f : faces)
        for (const Triangle& t : quad(f[0], f[1], f[2], f[3])) out.push_back(t);
    return out;
}

TEST(FormFactorPoint, ClosedCubeSumsToOne) {
    const std::vector<Triangle> cube = inward_cube();
    for (const Triangle& t : cube)
        ASSERT_GT(dot(t.unit_normal(), Vec3f(0.5f) - t.a), 0.0f) << "cube faces inward";

    // The form factors from any point inside a closed surface to it sum to 1 (the hemisphere is
    // covered exactly once). Most triangles straddle the tangent plane, so this checks the
    // clipping; tolerance 1e-9 (rounding is ~1e-15).
    Pcg32 rng(42, 7);
    for (int k = 0; k < 500; ++k) {
        const Vec3f x{float(rng.uniform(0.01, 0.99)), float(rng.uniform(0.01, 0.99)),
                      float(rng.uniform(0.01, 0.99))};
        const Vec3f n = random_unit(rng);
        EXPECT_NEAR(point_to_triangles(x, n, cube, Sidedness::kOneSided), 1.0, 1e-9)
            << x << " " << n;
        EXPECT_NEAR(point_to_triangles(x, n, cube, Sidedness::kDoubleSided), 1.0, 1e-9);
    }
    // Points on the cube itself, where some triangles lie in the point's plane (limits):
    // on a face (also on the diagonal between its two triangles), with any inward normal;
    // on an edge, with an inward normal orthogonal to the edge.
    struct OnCube {
        Vec3f x, n;
    };
    std::vector<OnCube> cases = {
        {{0.3f, 0.6f, 0}, {0, 0, 1}},          {{0.5f, 0.5f, 0}, {0, 0, 1}},
        {{0.25f, 0.25f, 0}, {0.3f, -0.2f, 1}}, {{0.7f, 0.1f, 0}, {-0.9f, 0.4f, 0.2f}},
        {{0.5f, 0, 0}, {0, 1, 1}},             {{0.5f, 0, 0}, {0, 0.2f, 1}},
        {{0.5f, 0, 0}, {0, 1, 0.01f}},         {{0, 0.3f, 1}, {1, 0, -0.5f}},
    };
    for (const OnCube& c : cases) {
        EXPECT_NEAR(point_to_triangles(c.x, normalize(c.n), cube, Sidedness::kOneSided), 1.0,
                    1e-9)
            << c.x << " " << c.n;
    }
    // At a corner the touching limit depends on the path (documented): finite and each term in
    // [0, 1], but not a partition of unity (0.85 for the diagonal normal).
    for (Vec3f n : {Vec3f{1, 1, 1}, Vec3f{1, 2, 3}}) {
        double sum = 0.0;
        for (const Triangle& t : cube) {
            const double f = point_to_triangle_form_factor({0, 0, 0}, normalize(n), t.a, t.b, t.c,
                                                           Sidedness::kOneSided);
            EXPECT_GE(f, 0.0);
            EXPECT_LE(f, 1.0);
            sum += f;
        }
        EXPECT_GT(sum, 0.5);
        EXPECT_LE(sum, 1.0 + 1e-9);
    }
}

TEST(FormFactorPoint, ReceiverOnTheEmitterEdgeTakesTheTouchingLimit) {
    // Emitter: the unit square in z = 0, front +z. Receivers on its edge x = 0.
    const auto floor_square = unit_square_z(0.0f, /*facing_up=*/true);
    const Vec3f on_edge{0, 0.5f, 0};
    // A wall standing on the edge (normal +x): 1/2, exactly (the emitter fills a quarter-sphere).
    const double wall = point_to_triangles(on_edge, {1, 0, 0}, floor_square, Sidedness::kOneSided);
    EXPECT_NEAR(wall, 0.5, 1e-12);
    // ... and it is the limit from points of the wall just above the edge (error O(h)).
    for (float h : {1e-3f, 1e-5f}) {
        const double above =
            point_to_triangles({0, 0.5f, h}, {1, 0, 0}, floor_square, Sidedness::kOneSided);
        EXPECT_NEAR(above, wall, 5.0 * h) << h;
    }
    // Receivers meeting the emitter along the edge at wedge angle psi: (1 + cos psi) / 2.
    for (double psi_deg : {5.0, 30.0, 60.0, 90.0, 120.0, 150.0, 175.0}) {
        const double psi = psi_deg * kPi / 180;
        const Vec3f n{float(std::sin(psi)), 0, float(-std::cos(psi))};  // into the wedge
        const double f = point_to_triangles(on_edge, n, floor_square, Sidedness::kOneSided);
        // Tolerance: the normal is rounded to float (1e-7).
        EXPECT_NEAR(f, closed_forms::touching_half_planes(psi), 1e-6) << psi_deg;
    }
    // At the corner the emitter fills half of that quarter-sphere: 1/4.
    const double corner =
        point_to_triangles({0, 0, 0}, {1, 0, 0}, floor_square, Sidedness::kOneSided);
    EXPECT_NEAR(corner, 0.25, 1e-12);
    EXPECT_NEAR(point_to_triangles({0, 0, 1e-5f}, {1, 0, 0}, floor_square, Sidedness::kOneSided),
                corner, 1e-4);
    // Coplanar receivers, on the edge, inside or outside the emitter: nothing.
    for (Vec3f x : {on_edge, Vec3f{0.5f, 0.5f, 0}, Vec3f{-1, 0.5f, 0}, Vec3f{0, 0, 0}}) {
        EXPECT_EQ(point_to_triangles(x, {0, 0, 1}, floor_square, Sidedness::kOneSided), 0.0) << x;
        EXPECT_EQ(point_to_triangles(x, {0, 0, -1}, floor_square, Sidedness::kDoubleSided), 0.0);
    }
    // On the plane, the limit is taken from the emitter's front side: a one-sided emitter facing
    // down gives its edge the value of a wall hanging below it (1/2), while points of a wall
    // standing on it, just above, see its back (0).
    const auto ceiling_square = unit_square_z(0.0f, /*facing_up=*/false);
    EXPECT_NEAR(point_to_triangles(on_edge, {1, 0, 0}, ceiling_square, Sidedness::kOneSided), 0.5,
                1e-12);
    EXPECT_NEAR(point_to_triangles({0, 0.5f, -1e-5f}, {1, 0, 0}, ceiling_square,
                                   Sidedness::kOneSided),
                0.5, 1e-4);
    EXPECT_EQ(point_to_triangles({0, 0.5f, 1e-5f}, {1, 0, 0}, ceiling_square,
                                 Sidedness::kOneSided),
              0.0);
}

TEST(FormFactorPoint, DegenerateInputsGiveZero) {
    const Vec3f a{0, 0, 1}, b{1, 0, 1}, c{0, 1, 1};
    EXPECT_EQ(point_to_triangle_form_factor({0, 0, 0}, {0, 0, 0}, a, b, c), 0.0);
    EXPECT_EQ(point_to_triangle_form_factor({0, 0, 0}, {0, 0, 1}, a, b, a), 0.0);
    EXPECT_EQ(point_to_triangle_form_factor({0, 0, 0}, {0, 0, 1}, a, a, a), 0.0);
    // The point at a vertex of the triangle, facing it edge-on: finite, 0.
    EXPECT_EQ(point_to_triangle_form_factor(a, {0, 0, 1}, a, b, c), 0.0);
    const std::array<Vec3f, 2> two = {a, b};
    EXPECT_EQ(point_to_polygon_form_factor({0, 0, 0}, {0, 0, 1}, two), 0.0);
    // A non-unit normal is normalised.
    EXPECT_DOUBLE_EQ(point_to_triangle_form_factor({0, 0, 0}, {0, 0, 5}, a, c, b),
                     point_to_triangle_form_factor({0, 0, 0}, {0, 0, 1}, a, c, b));
}

TEST(FormFactorPoint, BatchedAndPreparedMatchOneByOneBitForBit) {
    // point_to_triangle_form_factors prepares the sender and the normal once; every value must
    // be the one-by-one value exactly, including the degenerate cases: points on the sender's
    // plane, on its edges and corners, behind it, a non-unit and a zero normal, a zero-area
    // sender, both sidednesses.
    const Vec3f a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
    const std::vector<Vec3f> points = {{0.2f, 0.2f, 1}, {0.2f, 0.2f, 0},      {0.5f, 0, 0},
                                       {0, 0, 0},       {1, 1, 0},            {0.3f, 0.3f, -1},
                                       {2, 2, 1e-7f},   {-0.5f, 0.25f, 0.3f}, {5, -3, 2},
                                       {0.1f, 0.1f, 1e-9f}, {0.2f, 0.2f, 8},  {-6, 1, 3}};
    const std::vector<Vec3f> normals = {{0, 0, -1}, {0, 0, 3}, {1, 0, 0},  {0.3f, -0.2f, -0.9f},
                                        {0, 0, 0},  {0, 1, 0}, {0, 0, 1}};
    const std::array<std::array<Vec3f, 3>, 3> senders = {{{a, b, c}, {a, c, b}, {a, b, b}}};
    for (const auto& t : senders)
        for (Vec3f n : normals)
            for (Sidedness sides : {Sidedness::kOneSided, Sidedness::kDoubleSided}) {
                std::vector<double> batched(points.size()), far_batched(points.size());
                point_to_triangle_form_factors(points, n, t[0], t[1], t[2], sides, batched);
                point_to_triangle_form_factors(points, n, t[0], t[1], t[2], sides, far_batched,
                                               FarSenders::kFarQuadrature);
                // And the prepared sender (the final gather's), point by point.
                const PreparedTriangle prepared = prepare_triangle(t[0], t[1], t[2]);
                const Vec3d unit_normal = normalize(to_double(n));
                for (size_t i = 0; i < points.size(); ++i) {
                    const double one = point_to_triangle_form_factor(points[i], n, t[0], t[1],
                                                                     t[2], sides);
                    EXPECT_EQ(std::memcmp(&one, &batched[i], sizeof one), 0)
                        << "point " << i << ": " << one << " one by one, " << batched[i]
                        << " batched";
                    const double from_prepared = point_to_triangle_form_factor(
                        to_double(points[i]), unit_normal, prepared, sides);
                    EXPECT_EQ(std::memcmp(&one, &from_prepared, sizeof one), 0)
                        << "point " << i << ": " << one << " one by one, " << from_prepared
                        << " prepared";
                    // With the far quadrature the batched and the prepared paths agree too.
                    const double far_prepared =
                        point_to_triangle_form_factor(to_double(points[i]), unit_normal, prepared,
                                                      sides, FarSenders::kFarQuadrature);
                    EXPECT_EQ(std::memcmp(&far_batched[i], &far_prepared, sizeof one), 0)
                        << "point " << i << ": " << far_batched[i] << " batched, "
                        << far_prepared << " prepared (far quadrature)";
                }
            }
}

// Random far senders for FarSenders::kFarQuadrature: a triangle about the origin (half of them
// slivers, flattened 100x), the point kFarSenderRadii to twice that of its radii away in a
// random direction, a random receiver normal with the whole triangle in front, the triangle
// facing the point. Returns false for a draw that does not qualify.
bool far_configuration(Pcg32& rng, std::array<Vec3f, 3>& corners, Vec3f& point, Vec3f& normal) {
    auto gaussian = [&] {  // Box-Muller
        const double u = 1.0 - rng.next_double(), v = rng.next_double();
        return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * kPi * v);
    };
    auto direction = [&] {
        const Vec3d d{gaussian(), gaussian(), gaussian()};
        return normalize(d);
    };
    const bool sliver = rng.next_double() < 0.5;
    Vec3d v[3];
    for (Vec3d& x : v) x = {gaussian(), gaussian(), gaussian() * (sliver ? 0.01 : 1.0)};
    const Vec3d centroid = (v[0] + v[1] + v[2]) * (1.0 / 3.0);
    double radius2 = 0.0;
    for (Vec3d& x : v) {
        x = x - centroid;
        radius2 = std::max(radius2, dot(x, x));
    }
    const double distance = kFarSenderRadii * std::sqrt(radius2) * (1.0 + rng.next_double());
    const Vec3d x = direction() * -distance;
    const Vec3d n = direction();
    for (const Vec3d& corner : v)
        if (!(dot(n, corner - x) > 0.0)) return false;
    if (dot(cross(v[1] - v[0], v[2] - v[0]), x - v[0]) < 0.0) std::swap(v[1], v[2]);
    for (int i = 0; i < 3; ++i) corners[i] = {float(v[i].x), float(v[i].y), float(v[i].z)};
    point = {float(x.x), float(x.y), float(x.z)};
    normal = {float(n.x), float(n.y), float(n.z)};
    // The float rounding must leave it far and in front.
    const Vec3d c =
        (to_double(corners[0]) + to_double(corners[1]) + to_double(corners[2])) * (1.0 / 3.0);
    double r2 = 0.0;
    for (Vec3f corner : corners) {
        r2 = std::max(r2, dot(to_double(corner) - c, to_double(corner) - c));
        if (!(dot(to_double(normal), to_double(corner) - to_double(point)) > 0.0)) return false;
    }
    const Vec3d to_centroid = c - to_double(point);
    return dot(to_centroid, to_centroid) >= 1.01 * kFarSenderRadii * kFarSenderRadii * r2;
}

TEST(FormFactorPoint, FarQuadratureIsWithinItsStatedError) {
    // form_factor.h states: relative error at most 0.21% (bound here 0.3%), mean -0.0001%
    // (bound 0.005%). The prepared path agrees (bit for bit on fixed inputs:
    // BatchedAndPreparedMatchOneByOneBitForBit), and the quadrature is taken (values differ
    // from Lambert's in their last bits at least).
    Pcg32 rng(4242);
    double sum = 0.0, worst = 0.0;
    int count = 0, differ = 0;
    for (int draw = 0; draw < 20000; ++draw) {
        std::array<Vec3f, 3> t;
        Vec3f x, n;
        if (!far_configuration(rng, t, x, n)) continue;
        const double exact = point_to_triangle_form_factor(x, n, t[0], t[1], t[2],
                                                           Sidedness::kOneSided);
        ASSERT_GT(exact, 0.0);
        double batched = 0.0;
        point_to_triangle_form_factors(std::span<const Vec3f>(&x, 1), n, t[0], t[1], t[2],
                                       Sidedness::kOneSided, std::span<double>(&batched, 1),
                                       FarSenders::kFarQuadrature);
        const double prepared =
            point_to_triangle_form_factor(to_double(x), normalize(to_double(n)),
                                          prepare_triangle(t[0], t[1], t[2]), Sidedness::kOneSided,
                                          FarSenders::kFarQuadrature);
        EXPECT_NEAR(prepared, batched, 1e-6 * batched);
        const double e = (batched - exact) / exact;
        sum += e;
        worst = std::max(worst, std::abs(e));
        differ += batched != exact;
        ++count;
    }
    ASSERT_GT(count, 5000);
    std::printf("  %d far senders: relative error at most %.3g%%, mean %+.2g%%\n", count,
                100.0 * worst, 100.0 * sum / count);
    EXPECT_LT(worst, 3e-3);
    EXPECT_LT(std::abs(sum / count), 5e-5);
    EXPECT_GT(differ, count * 9 / 10);
}

TEST(FormFactorPoint, FarQuadratureLeavesNearAndCutSendersExact) {
    // Nearer than kFarSenderRadii, or cut by the receiver's tangent plane, the value is
    // Lambert's, bit for bit; far behind a one-sided sender it is 0.
    const Vec3f a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};  // radius sqrt(5) / 3 about (1/3, 1/3, 0)
    // Nearer than 6 radii (sqrt(5) / 3 each), at any normal; or far, with a tangent plane
    // through the triangle (normal along x from above its middle).
    const std::vector<Vec3f> points = {{0.3f, 0.3f, 1.0f}, {0.3f, 0.3f, 3.0f}, {-1, 0.5f, 0.2f}};
    const std::vector<Vec3f> normals = {{0, 0, -1}, {1, 0, -1}, {-1, -1, 0}};
    for (Vec3f n : normals)
        for (Vec3f x : points) {
            const double exact = point_to_triangle_form_factor(x, n, a, b, c, Sidedness::kOneSided);
            double fast = 0.0;
            point_to_triangle_form_factors(std::span<const Vec3f>(&x, 1), n, a, b, c,
                                           Sidedness::kOneSided, std::span<double>(&fast, 1),
                                           FarSenders::kFarQuadrature);
            EXPECT_EQ(std::memcmp(&exact, &fast, sizeof exact), 0)
                << "point (" << x.x << ", " << x.y << ", " << x.z << "): " << exact << " exact, "
                << fast << " with kFarQuadrature";
        }
    for (Vec3f n : {Vec3f{1, 0, 0}, Vec3f{0, 1, 0}}) {
        const Vec3f x{0.3f, 0.3f, 10};
        const double exact = point_to_triangle_form_factor(x, n, a, b, c, Sidedness::kOneSided);
        double fast = 0.0;
        point_to_triangle_form_factors(std::span<const Vec3f>(&x, 1), n, a, b, c,
                                       Sidedness::kOneSided, std::span<double>(&fast, 1),
                                       FarSenders::kFarQuadrature);
        EXPECT_GT(exact, 0.0);  // the part in front of the tangent plane
        EXPECT_EQ(std::memcmp(&exact, &fast, sizeof exact), 0) << exact << " exact, " << fast;
    }
    // Far and behind (below the one-sided triangle, which faces +z), or far and in front.
    const Vec3f below{0.3f, 0.3f, -10}, above{0.3f, 0.3f, 10};
    double value = -1.0;
    point_to_triangle_form_factors(std::span<const Vec3f>(&below, 1), Vec3f{0, 0, 1}, a, b, c,
                                   Sidedness::kOneSided, std::span<double>(&value, 1),
                                   FarSenders::kFarQuadrature);
    EXPECT_EQ(value, 0.0);
    point_to_triangle_form_factors(std::span<const Vec3f>(&above, 1), Vec3f{0, 0, -1}, a, b, c,
                                   Sidedness::kOneSided, std::span<double>(&value, 1),
                                   FarSenders::kFarQuadrature);
    EXPECT_NEAR(value, point_to_triangle_form_factor(above, {0, 0, -1}, a, b, c), 1e-3 * value);
}

// --------------------------------------------------------------------------------------------
// Element to element

TEST(FormFactorElement, ParallelSquaresMatchClosedForm) {
    // Two directly opposed unit squares, each two triangles. The receiver average of the exact
    // point-to-triangle form factor converges fast with the degree-6 pattern (12 points on each
    // of 4^k sub-triangles). Measured relative errors with 768 points per triangle: 1e-6 at
    // d = 0.1, 2e-11 at d = 0.5, 4e-13 at 1, 1e-14 at 2, 9e-13 at 10 (the closed form's own
    // cancellation); with 3072 points, 5e-9 at d = 0.1 (the integrand varies fast within d of
    // the edges). Tolerances: 1e-7 at d = 0.1 (3072 points), 1e-9 elsewhere (768 points).
    struct Case {
        float d;
        int samples;
        double tolerance;  // relative
    };
    for (const Case c : {Case{0.1f, 12 * 256, 1e-7}, Case{0.5f, 12 * 64, 1e-9},
                         Case{1.0f, 12 * 64, 1e-9}, Case{2.0f, 12 * 64, 1e-9},
                         Case{10.0f, 12 * 64, 1e-9}}) {
        const auto lower = unit_square_z(0.0f, /*facing_up=*/true);
        const auto upper = unit_square_z(c.d, /*facing_up=*/false);
        const double expected = closed_forms::parallel_opposed_rectangles(1, 1, double(c.d));
        const double f = surface_form_factor(lower, upper, c.samples);
        EXPECT_LT(relative_error(f, expected), c.tolerance) << "d = " << c.d;
        const double back = surface_form_factor(upper, lower, c.samples);
        EXPECT_LT(relative_error(back, expected), c.tolerance) << "d = " << c.d;
    }
    // Few samples: 28 points (Radon's rule on 4 sub-triangles) are within 1e-3 at every d.
    for (float d : {0.1f, 0.5f, 1.0f, 2.0f, 10.0f}) {
        const double f = surface_form_factor(unit_square_z(0.0f, true), unit_square_z(d, false), 28);
        EXPECT_LT(relative_error(f, closed_forms::parallel_opposed_rectangles(1, 1, d)), 1e-3)
            << "d = " << d;
    }
    // The catalogue value at d = 1: 0.19982.
    EXPECT_NEAR(closed_forms::parallel_opposed_rectangles(1, 1, 1), 0.19982, 1e-5);
}

TEST(FormFactorElement, PerpendicularSquaresMatchClosedForm) {
    // Unit squares sharing an edge at 90 degrees: F = 0.20004. The receiver integrand stays
    // finite (it tends to 1/2 at the shared edge) but is not smooth there. Measured absolute
    // errors: 6e-3 with 1 point per triangle, 1e-5 with 7, 2e-7 with 28, 2e-9 with 112, 2e-14
    // with 768 (the symmetric case H = W cancels the leading error term; see below otherwise).
    const auto floor_square = unit_square_z(0.0f, /*facing_up=*/true);  // z = 0
    const auto wall = quad({0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1});  // x = 0, facing +x
    ASSERT_GT(dot(wall[0].unit_normal(), Vec3f{1, 0, 0}), 0.99f);
    const double expected = closed_forms::perpendicular_rectangles_common_edge(1, 1, 1);
    EXPECT_NEAR(expected, 0.20004, 1e-5);  // the catalogue's value
    EXPECT_NEAR(surface_form_factor(floor_square, wall, 12 * 64), expected, 1e-12);
    EXPECT_NEAR(surface_form_factor(wall, floor_square, 12 * 64), expected, 1e-12);
    EXPECT_NEAR(surface_form_factor(floor_square, wall, 7), 0.20004, 1e-4);
    EXPECT_NEAR(surface_form_factor(floor_square, wall, 28), 0.20004, 1e-5);
    // Even a single sample per triangle stays finite and in range.
    const double coarse = surface_form_factor(floor_square, wall, 1);
    EXPECT_GT(coarse, 0.0);
    EXPECT_LT(coarse, 1.0);
    // Non-square rectangles: 2 x 1 floor, 0.5 high wall along the common edge of length 1,
    // F = 0.07865. Here the error falls as h^2 (the kink at the shared edge): measured -4e-2
    // with 1 point, -6e-4 with 7, -7e-5 with 112, -6e-6 with 768, -1.6e-6 with 3072; and the
    // other direction (F21 = 0.3146) within the same relative error.
    const auto floor2 = quad({0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {0, 1, 0});
    const auto wall2 = quad({0, 0, 0}, {0, 1, 0}, {0, 1, 0.5f}, {0, 0, 0.5f});
    EXPECT_NEAR(surface_form_factor(floor2, wall2, 12 * 256),
                closed_forms::perpendicular_rectangles_common_edge(2, 0.5, 1), 4e-6);
    EXPECT_NEAR(surface_form_factor(wall2, floor2, 12 * 256),
                closed_forms::perpendicular_rectangles_common_edge(0.5, 2, 1), 1.6e-5);
    EXPECT_NEAR(surface_form_factor(floor2, wall2, 7),
                closed_forms::perpendicular_rectangles_common_edge(2, 0.5, 1), 1e-3);
}

TEST(FormFactorElement, TouchingTrianglesAreFiniteAndConverge) {
    // Sharing an edge at 90 degrees, sharing a vertex only, and coplanar neighbours.
    const Triangle floor_tri{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    const Triangle wall_tri{{0, 0, 0}, {0, 1, 0}, {0, 0, 1}};    // x = 0, normal +x
    const Triangle corner_tri{{0, 0, 0}, {0, -1, 1}, {-1, 0, 1}}; // meets floor_tri at the origin
    const Triangle neighbour{{1, 0, 0}, {1, 1, 0}, {0, 1, 0}};   // coplanar, shares an edge
    ASSERT_GT(dot(wall_tri.unit_normal(), Vec3f{1, 0, 0}), 0.99f);
    for (const Triangle& other : {wall_tri, corner_tri}) {
        double previous = -1.0;
        for (int samples : {1, 3, 4, 7, 12, 48, 192, 768, 3072, 12288}) {
            const double f = element_form_factor(floor_tri, other, samples, Sidedness::kDoubleSided);
            ASSERT_TRUE(std::isfinite(f)) << samples;
            EXPECT_GE(f, 0.0);
            EXPECT_LE(f, 1.0);
            if (samples >= 3072) {
                EXPECT_NEAR(f, previous, 1e-4) << samples;  // converged
            }
            previous = f;
        }
        EXPECT_GT(previous, 0.01);
    }
    EXPECT_EQ(element_form_factor(floor_tri, neighbour, 7, Sidedness::kDoubleSided), 0.0);
    EXPECT_EQ(element_form_factor(floor_tri, floor_tri, 7, Sidedness::kDoubleSided), 0.0);
}

Triangle random_triangle(Pcg32& rng, Vec3f centre, double size) {
    return {centre + random_point(rng, size), centre + random_point(rng, size),
            centre + random_point(rng, size)};
}

// Whether every corner of q is strictly in front of p's plane.
bool in_front(const Triangle& p, const Triangle& q) {
    const Vec3f n = p.unit_normal();
    return dot(n, q.a - p.a) > 0 && dot(n, q.b - p.a) > 0 && dot(n, q.c - p.a) > 0;
}

// Relative reciprocity errors |A_i F_ij - A_j F_ji| / (A_i F_ij) of random one-sided triangle
// pairs (size ~1, centres `min_distance` to 3 apart) for each sample count: the worst and the
// sum over `pairs` pairs. The exact values are equal; each side's estimate carries its own
// quadrature error.
struct ReciprocityErrors {
    std::vector<double> worst, total;
};

ReciprocityErrors reciprocity_errors(const std::vector<int>& counts, double min_distance,
                                     bool mutually_facing, int pairs, uint64_t seed) {
    Pcg32 rng(seed);
    ReciprocityErrors out{std::vector<double>(counts.size(), 0.0),
                          std::vector<double>(counts.size(), 0.0)};
    for (int used = 0; used < pairs;) {
        const Triangle i = random_triangle(rng, {0, 0, 0}, 0.5);
        const Vec3f centre = random_unit(rng) * float(rng.uniform(min_distance, 3));
        const Triangle j = random_triangle(rng, centre, 0.5);
        if (i.area() < 0.05 || j.area() < 0.05) continue;
        if (mutually_facing && !(in_front(i, j) && in_front(j, i))) continue;
        const double reference =
            i.area() * element_form_factor(i, j, 12 * 1024, Sidedness::kOneSided);
        if (reference < 1e-3 * i.area()) continue;  // (nearly) not facing each other
        ++used;
        for (size_t k = 0; k < counts.size(); ++k) {
            const double ij = i.area() * element_form_factor(i, j, counts[k], Sidedness::kOneSided);
            const double ji = j.area() * element_form_factor(j, i, counts[k], Sidedness::kOneSided);
            const double err = std::abs(ij - ji) / reference;
            out.worst[k] = std::max(out.worst[k], err);
            out.total[k] += err;
        }
    }
    return out;
}

TEST(FormFactorElement, ReciprocityHoldsAndImprovesWithSamples) {
    // Reciprocity A_i F_ij = A_j F_ji is exact for one-sided elements (the kernel
    // max(0, cos_i) max(0, cos_j) / (pi r^2) is symmetric); the estimates agree to their
    // quadrature errors, which fall with the sample count.
    const std::vector<int> counts = {1, 7, 28, 112, 448, 1792};
    // Triangles entirely in front of each other (0.5 to 3 apart): F(x -> j) is smooth over i and
    // Radon's composite rule converges as h^6. Measured worst errors over 100 pairs, for 1, 7,
    // 28, 112, 448, 1792 samples: 0.46, 6e-2, 3e-3, 7e-5, 1e-7, 3e-9; tolerances ~3 times those.
    const ReciprocityErrors facing = reciprocity_errors(counts, 0.5, true, 100, 1999);
    EXPECT_LT(facing.worst[0], 1.0);
    EXPECT_LT(facing.worst[2], 1e-2);
    EXPECT_LT(facing.worst[3], 3e-4);
    EXPECT_LT(facing.worst[4], 1e-6);
    EXPECT_LT(facing.worst[5], 3e-8);
    // Any orientation, 1.8 to 3 apart (so never intersecting): a plane of one triangle may cut
    // the other, where F(x -> j) has a kink (one-sided cut-off and hemisphere clipping), and the
    // convergence is slower. Measured worst: 0.4, 1e-2, 3e-3, 6e-4, 7e-5, 1e-5.
    const ReciprocityErrors any = reciprocity_errors(counts, 1.8, false, 100, 2001);
    EXPECT_LT(any.worst[0], 1.0);
    EXPECT_LT(any.worst[4], 3e-4);
    EXPECT_LT(any.worst[5], 5e-5);
    for (size_t k = 1; k < counts.size(); ++k) {
        EXPECT_LT(facing.total[k], facing.total[k - 1]) << counts[k];
        EXPECT_LT(any.total[k], any.total[k - 1]) << counts[k];
    }
}

TEST(FormFactorElement, ScaleInvariance) {
    // Form factors are dimensionless: scaling the scene leaves them unchanged. With a power of
    // two the float corners scale exactly and so does every step in double: 1e-12 relative.
    // With 1e5 the corners below are still exact in float (multiples of 1/4 times 1e5 are
    // integers below 2^24): 1e-12 (measured: bit-identical). With 1e-4 the corners are rounded
    // to float (relative 6e-8), which moves these form factors by up to 3e-9 (point) and 1.5e-8
    // (element, measured): the geometry itself changed, so the tolerance there is 5e-8.
    struct Config {
        Vec3f x, n;
        Triangle t;
    };
    const std::vector<Config> points = {
        {{0, 0, 0}, {0, 0, 1}, {{-0.5f, -0.5f, 1}, {-0.5f, 0.5f, 1}, {0.5f, 0.5f, 1}}},
        {{0, 0, 0}, {0, 0, 1}, {{1, -1, -1}, {1, -1, 1}, {1, 1, 1}}},  // straddles
        {{0.25f, 0.5f, 0}, {0, 0.25f, 1}, {{0, 0, 0.25f}, {2, 0.25f, 1}, {0.5f, 3, 0.75f}}},
        {{0, 0.5f, 0}, {1, 0, 0}, {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}},  // on the edge
    };
    const Triangle floor_tri{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    const Triangle wall_tri{{0, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const Triangle far_tri{{0.25f, 0.25f, 2}, {0.25f, 1.5f, 2.5f}, {1.5f, 0.25f, 2}};
    struct Scale {
        float s;
        double tolerance;
    };
    for (const Scale scale : {Scale{1.0f / 8192, 1e-12}, Scale{131072.0f, 1e-12},
                              Scale{1e5f, 1e-12}, Scale{1e-4f, 5e-8}}) {
        const float s = scale.s;
        auto scaled = [s](const Triangle& t) { return Triangle{t.a * s, t.b * s, t.c * s}; };
        for (const Config& c : points) {
            const double f = point_to_triangle_form_factor(c.x, c.n, c.t.a, c.t.b, c.t.c);
            const Triangle t = scaled(c.t);
            const double g = point_to_triangle_form_factor(c.x * s, c.n, t.a, t.b, t.c);
            ASSERT_GT(f, 0.0);
            EXPECT_LT(relative_error(g, f), scale.tolerance) << "scale " << s;
        }
        for (const Triangle& other : {wall_tri, far_tri}) {
            const double f = element_form_factor(floor_tri, other, 28);
            const double g = element_form_factor(scaled(floor_tri), scaled(other), 28);
            ASSERT_GT(f, 0.0);
            EXPECT_LT(relative_error(g, f), scale.tolerance) << "scale " << s;
        }
    }
}

// --------------------------------------------------------------------------------------------
// Bounds

// A direction uniformly distributed in the cone (axis, cos_half_angle), in double.
struct Dir {
    double x, y, z;
};

Dir random_in_cone(Pcg32& rng, const NormalCone& cone, bool on_boundary) {
    double ax = cone.axis.x, ay = cone.axis.y, az = cone.axis.z;
    const double len = std::sqrt(ax * ax + ay * ay + az * az);
    ax /= len, ay /= len, az /= len;
    const double c = std::clamp(double(cone.cos_half_angle), -1.0, 1.0);
    const double cos_theta = on_boundary ? c : rng.uniform(c, 1.0);
    const double sin_theta = std::sqrt(std::max(0.0, 1 - cos_theta * cos_theta));
    const double phi = rng.uniform(0, 2 * kPi);
    // An orthonormal basis (u, v, axis) (Duff et al. 2017).
    const double sign = std::copysign(1.0, az);
    const double a = -1.0 / (sign + az), b = ax * ay * a;
    const Dir u{1 + sign * ax * ax * a, sign * b, -sign * ax};
    const Dir v{b, sign + ay * ay * a, -ay};
    const double cu = sin_theta * std::cos(phi), cv = sin_theta * std::sin(phi);
    return {cu * u.x + cv * v.x + cos_theta * ax, cu * u.y + cv * v.y + cos_theta * ay,
            cu * u.z + cv * v.z + cos_theta * az};
}

// A point in the box, uniform, or a corner of it.
Dir random_in_box(Pcg32& rng, const Bounds3f& b, bool corner) {
    auto coord = [&](float lo, float hi) {
        return corner ? (rng.next_u32() & 1 ? double(hi) : double(lo)) : rng.uniform(lo, hi);
    };
    return {coord(b.lower.x, b.upper.x), coord(b.lower.y, b.upper.y), coord(b.lower.z, b.upper.z)};
}

Bounds3f random_box(Pcg32& rng, Vec3f centre) {
    const double size = std::pow(10.0, rng.uniform(-3, 0.3));
    Vec3f half{float(rng.uniform(0, size)), float(rng.uniform(0, size)),
               float(rng.uniform(0, size))};
    if (rng.next_u32() % 4 == 0) half[int(rng.next_u32() % 3)] = 0;  // a flat box
    return {centre - half, centre + half};
}

NormalCone random_cone(Pcg32& rng) {
    const Vec3f axis = random_unit(rng);
    switch (rng.next_u32() % 4) {
        case 0: return {axis, 1.0f};                                  // one direction
        case 1: return {axis, float(rng.uniform(0.8, 1.0))};          // narrow
        case 2: return {axis, float(rng.uniform(-1.0, 1.0))};         // anything
        default: return {axis, -1.0f};                                // full
    }
}

TEST(FormFactorBounds, ConservativeForRandomConfigurations) {
    // Thousands of random box pairs (separated, close, touching, overlapping, flat) with random
    // normal cones and sidedness; for each, random points in the boxes (and their corners) with
    // random normals in the cones (and on the cones' boundaries). Every sampled quantity must lie
    // within its bound. No tolerance: the bounds are rounded outward themselves.
    Pcg32 rng(31337, 5);
    int failures = 0, finite_upper = 0, positive_lower = 0;
    std::ostringstream first_failure;
    for (int config = 0; config < 4000; ++config) {
        const Bounds3f r_box = random_box(rng, {0, 0, 0});
        Vec3f offset = random_unit(rng) * float(std::pow(10.0, rng.uniform(-2, 1)));
        if (config % 7 == 0) offset = offset * 0.01f;  // overlapping or nearly
        const Bounds3f s_box = random_box(rng, offset);
        const NormalCone r_cone = random_cone(rng), s_cone = random_cone(rng);
        const Sidedness r_sides = rng.next_u32() & 1 ? Sidedness::kOneSided : Sidedness::kDoubleSided;
        const Sidedness s_sides = rng.next_u32() & 1 ? Sidedness::kOneSided : Sidedness::kDoubleSided;
        const double area = std::pow(10.0, rng.uniform(-4, 0.5));
        const LinkGeometryBounds g =
            link_geometry_bounds(r_box, r_cone, s_box, s_cone, r_sides, s_sides);
        const FormFactorBounds f = form_factor_bounds(g, area);
        ASSERT_LE(0.0, f.lower);
        ASSERT_LE(f.lower, f.upper);
        ASSERT_LE(f.upper, 1.0);
        finite_upper += f.upper < 1.0;
        positive_lower += f.lower > 0.0;
        for (int sample = 0; sample < 40; ++sample) {
            const Dir x = random_in_box(rng, r_box, sample % 8 == 0);
            const Dir y = random_in_box(rng, s_box, sample % 8 == 1);
            const Dir nx = random_in_cone(rng, r_cone, sample % 5 == 0);
            const Dir ny = random_in_cone(rng, s_cone, sample % 5 == 1);
            const double dx = y.x - x.x, dy = y.y - x.y, dz = y.z - x.z;
            const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
            if (r == 0.0) continue;
            double cx = (nx.x * dx + nx.y * dy + nx.z * dz) / r;
            double cy = -(ny.x * dx + ny.y * dy + ny.z * dz) / r;
            cx = r_sides == Sidedness::kOneSided ? std::max(0.0, cx) : std::abs(cx);
            cy = s_sides == Sidedness::kOneSided ? std::max(0.0, cy) : std::abs(cy);
            const double kernel = cx * cy / (kPi * r * r);
            const double ff = std::min(1.0, area * kernel);
            const bool ok = g.distance_lower <= r && r <= g.distance_upper &&
                            g.receiver_cos_lower <= cx && cx <= g.receiver_cos_upper &&
                            g.sender_cos_lower <= cy && cy <= g.sender_cos_upper &&
                            g.kernel_lower() <= kernel && kernel <= g.kernel_upper() &&
                            f.lower <= ff && ff <= f.upper;
            if (!ok && failures++ == 0) {
                first_failure << "config " << config << ": r " << r << " in [" << g.distance_lower
                              << ", " << g.distance_upper << "], cx " << cx << " in ["
                              << g.receiver_cos_lower << ", " << g.receiver_cos_upper << "], cy "
                              << cy << " in [" << g.sender_cos_lower << ", "
                              << g.sender_cos_upper << "], F " << ff << " in [" << f.lower
                              << ", " << f.upper << "]";
            }
        }
    }
    EXPECT_EQ(failures, 0) << first_failure.str();
    // The configurations were varied enough to make both bounds informative somewhere.
    EXPECT_GT(finite_upper, 500);
    EXPECT_GT(positive_lower, 100);
}

TEST(FormFactorBounds, ElementFormFactorsLieWithinTheBounds) {
    // Random triangle pairs: the exact point-to-triangle form factor at random points of the
    // receiver, and the element form factor, against the element-vs-cluster bounds (the sender a
    // single triangle: its box, its normal, its area).
    Pcg32 rng(2718, 3);
    int failures = 0, informative = 0;
    for (int k = 0; k < 2000; ++k) {
        const Triangle receiver = random_triangle(rng, {0, 0, 0}, std::pow(10.0, rng.uniform(-2, 0)));
        const Vec3f centre = random_unit(rng) * float(std::pow(10.0, rng.uniform(-1, 1)));
        const Triangle sender = random_triangle(rng, centre, std::pow(10.0, rng.uniform(-2, 0)));
        if (receiver.area() == 0.0 || sender.area() == 0.0) continue;
        for (Sidedness sides : {Sidedness::kOneSided, Sidedness::kDoubleSided}) {
            const FormFactorBounds b = form_factor_bounds(receiver, sender.bounds(),
                                                          triangle_cone(sender), sender.area(),
                                                          Sidedness::kOneSided, sides);
            informative += b.lower > 0.0 && b.upper < 1.0;
            const Vec3f n = receiver.unit_normal();
            for (int s = 0; s < 8; ++s) {
                const TriangleSample w =
                    uniform_triangle_sample(rng.next_double(), rng.next_double());
                const Vec3f x = receiver.point(w.w0, w.w1, w.w2);
                const double f =
                    point_to_triangle_form_factor(x, n, sender.a, sender.b, sender.c, sides);
                failures += !(b.lower <= f && f <= b.upper);
            }
            const double fe = element_form_factor(receiver, sender, 7, sides);
            failures += !(b.lower <= fe && fe <= b.upper);
        }
    }
    EXPECT_EQ(failures, 0);
    EXPECT_GT(informative, 500);
}

TEST(FormFactorBounds, DirectionConeHoldsEveryDirection) {
    Pcg32 rng(77, 1);
    int bounded = 0;
    for (int k = 0; k < 2000; ++k) {
        const Bounds3f from = random_box(rng, {0, 0, 0});
        const Bounds3f to = random_box(rng, random_unit(rng) * float(rng.uniform(0.01, 5)));
        const NormalCone cone = direction_cone(from, to);
        if (cone.is_full()) continue;
        ++bounded;
        const double len = length(cone.axis);
        for (int s = 0; s < 30; ++s) {
            const Dir x = random_in_box(rng, from, s % 3 == 0), y = random_in_box(rng, to, s % 3 == 1);
            const double dx = y.x - x.x, dy = y.y - x.y, dz = y.z - x.z;
            const double cos_angle = (cone.axis.x * dx + cone.axis.y * dy + cone.axis.z * dz) /
                                     (len * std::sqrt(dx * dx + dy * dy + dz * dz));
            // Tolerance 1e-7: the cone's axis is rounded to float.
            EXPECT_GE(cos_angle, double(cone.cos_half_angle) - 1e-7) << k;
        }
    }
    EXPECT_GT(bounded, 1000);
    // Touching or overlapping boxes: every direction.
    const Bounds3f unit{{0, 0, 0}, {1, 1, 1}};
    EXPECT_TRUE(direction_cone(unit, Bounds3f{{1, 0, 0}, {2, 1, 1}}).is_full());
    EXPECT_TRUE(direction_cone(unit, Bounds3f{{0.5f, 0.5f, 0.5f}, {2, 2, 2}}).is_full());
}

TEST(FormFactorBounds, TightForSmallDistantClusters) {
    // Two 1 cm boxes 10 m apart, facing each other with narrow cones: the bounds must be close
    // to the point-to-point value A cos cos / (pi r^2) (ratio upper/lower below 1.02).
    const Bounds3f a{{-0.005f, -0.005f, -0.005f}, {0.005f, 0.005f, 0.005f}};
    const Bounds3f b{{-0.005f, -0.005f, 9.995f}, {0.005f, 0.005f, 10.005f}};
    const NormalCone up{{0, 0, 1}, 0.9999f}, down{{0, 0, -1}, 0.9999f};
    const double area = 1e-4;
    const FormFactorBounds f = form_factor_bounds(a, up, b, down, area);
    const double point_value = area / (kPi * 100.0);
    EXPECT_LE(f.lower, point_value);
    EXPECT_GE(f.upper, point_value);
    EXPECT_LT(f.upper / f.lower, 1.02);
    // Turning the sender's normals away gives an upper bound of 0 (one-sided), but not when it is
    // double-sided.
    const FormFactorBounds away = form_factor_bounds(a, up, b, up, area);
    EXPECT_EQ(away.upper, 0.0);
    const FormFactorBounds both = form_factor_bounds(a, up, b, up, area, Sidedness::kOneSided,
                                                     Sidedness::kDoubleSided);
    EXPECT_LT(both.upper / both.lower, 1.02);
}

TEST(FormFactorBounds, TouchingBoxesGiveTheTrivialBounds) {
    const Bounds3f floor_box{{0, 0, 0}, {1, 1, 0}}, wall_box{{0, 0, 0}, {0, 1, 1}};
    const NormalCone up{{0, 0, 1}, 1.0f}, east{{1, 0, 0}, 1.0f};
    const LinkGeometryBounds g = link_geometry_bounds(floor_box, up, wall_box, east);
    EXPECT_EQ(g.distance_lower, 0.0);
    EXPECT_TRUE(std::isinf(g.kernel_upper()));
    const FormFactorBounds f = form_factor_bounds(g, 1.0);
    EXPECT_EQ(f.lower, 0.0);
    EXPECT_EQ(f.upper, 1.0);
}

TEST(FormFactorBounds, TransportBoundsMultiplyTheFactors) {
    const FormFactorBounds f{0.1, 0.3};
    const TransportBounds t = transport_bounds(f, 0.5, 1.0, 2.0, 4.0);
    EXPECT_DOUBLE_EQ(t.lower, 0.1 * 0.5 * 2.0);
    EXPECT_DOUBLE_EQ(t.upper, 0.3 * 1.0 * 4.0);
    EXPECT_DOUBLE_EQ(t.gap(), 1.2 - 0.1);
}

}  // namespace
}  // namespace clusterbake
