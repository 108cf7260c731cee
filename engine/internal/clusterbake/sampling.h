// Deterministic sampling: fixed quadrature patterns on a triangle (the receiver sample points of
// element-to-element form factors) and a seeded PCG32 random number generator (tests, Monte Carlo
// references). Nothing here depends on time, threads or global state: the same arguments give the
// same numbers on every run and every thread count.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "clusterbake/bounds.h"
#include "clusterbake/vec.h"

namespace clusterbake {

// A triangle by its corners (world space, metres). The front face is the counter-clockwise one:
// its normal is cross(b - a, c - a), as for Scene triangles.
struct Triangle {
    Vec3f a, b, c;

    Vec3f unit_normal() const { return normalize(cross(b - a, c - a)); }
    // m^2, computed in double from the float corners.
    double area() const;
    Bounds3f bounds() const {
        Bounds3f box;
        box.grow(a);
        box.grow(b);
        box.grow(c);
        return box;
    }
    // The point with barycentric weights (w0, w1, w2) of corners (a, b, c), rounded to float.
    Vec3f point(double w0, double w1, double w2) const;
};

// One point of a triangle quadrature: barycentric weights of the corners (a, b, c), summing to 1,
// and the quadrature weight (the weights of a pattern sum to 1, so a weighted sum of samples of f
// is an estimate of the area average of f).
struct TriangleSample {
    double w0, w1, w2;
    double weight;
};

// Triangle sample patterns. Every point is strictly inside the triangle (never on an edge, where
// the form factor to a touching neighbour is discontinuous) and every weight is positive. A
// pattern of `count` points is a base rule of r points applied on each of the 4^k sub-triangles of
// k levels of midpoint subdivision (the subdivision the solver uses for surface elements), with
// count = r * 4^k. The base rules, symmetric, with the polynomial degree they integrate exactly:
//   r = 1:  the centroid                                  degree 1
//   r = 3:  the points (2/3, 1/6, 1/6)                    degree 2 (Strang and Fix)
//   r = 7:  Radon's rule                                  degree 5 (Dunavant 1985, table)
//   r = 12: Dunavant's rule                               degree 6 (Dunavant 1985, table)
// When count has more than one decomposition the largest r is taken (12 = 12 * 4^0, not 3 * 4).
// So 4 is the centroids of the 4 midpoint sub-triangles, 16 those of the 16, 28 is Radon's rule on
// 4 sub-triangles, and so on. Composite patterns of degree d converge as h^(d+1) for a smooth
// integrand, h the sub-triangle size.
constexpr int kMaxTriangleSampleCount = 12 * 4096;  // 12 points on each of 4^6 sub-triangles

// Whether `count` is r * 4^k for a base rule r in {1, 3, 7, 12}, k >= 0, and at most
// kMaxTriangleSampleCount.
bool is_valid_triangle_sample_count(int count);

// The pattern of `count` points, in a fixed order. Returns an empty vector for an invalid count.
std::vector<TriangleSample> triangle_samples(int count);

// For each point of the pattern of 4 * count points, the index of its parent in the pattern of
// count points: the same point of the base rule on the sub-triangle one subdivision up, which
// its point's sub-triangle splits from. Empty when the two patterns are not nested like that
// (an invalid count, or 3, whose 4x pattern is the 12-point rule).
std::vector<uint32_t> triangle_sample_parents(int count);

// The barycentric weights of the point of a uniform area distribution on a triangle for
// (u1, u2) uniform in [0,1)^2 (the square-root parameterisation, pbrt's SampleUniformTriangle is
// equivalent). Returned as {w0, w1, w2, weight = 1}.
TriangleSample uniform_triangle_sample(double u1, double u2);
// Its inverse: the (u1, u2) in [0,1]^2 that uniform_triangle_sample maps to the point w.
std::array<double, 2> uniform_triangle_coordinates(const TriangleSample& w);

// A branchless orthonormal basis (t, b) around unit n (Duff et al. 2017): t, b, n right-handed.
void orthonormal_basis(Vec3f n, Vec3f& t, Vec3f& b);

// SplitMix64's output function (Steele, Lea, Flood 2014): a bijective 64-bit mixer that sends
// nearby inputs to unrelated outputs.
uint64_t mix_bits(uint64_t value);

// PCG32 (O'Neill 2014, pcg32_random_r: 64-bit LCG state, XSH-RR output), one stream per object.
//
// Consecutive seeds fed straight into PCG32 give correlated streams, so the public constructor
// hashes (seed, stream) first: Pcg32(1) and Pcg32(2), or Pcg32(7, 0) and Pcg32(7, 1), are
// unrelated. from_raw() is the reference seeding of pcg32_srandom_r, for checking the generator
// against published output.
class Pcg32 {
public:
    explicit Pcg32(uint64_t seed, uint64_t stream = 0);
    static Pcg32 from_raw(uint64_t init_state, uint64_t init_sequence);

    uint32_t next_u32();
    // Uniform in [0, 1), 53 random bits.
    double next_double();
    // Uniform in [lo, hi).
    double uniform(double lo, double hi) { return lo + (hi - lo) * next_double(); }

private:
    Pcg32() = default;
    void seed_raw(uint64_t init_state, uint64_t init_sequence);

    uint64_t state_ = 0;
    uint64_t increment_ = 1;
};

}  // namespace clusterbake
