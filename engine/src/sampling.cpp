#include "clusterbake/sampling.h"

#include <array>
#include <cmath>
#include <span>

namespace clusterbake {

double Triangle::area() const {
    const double ux = double(b.x) - a.x, uy = double(b.y) - a.y, uz = double(b.z) - a.z;
    const double vx = double(c.x) - a.x, vy = double(c.y) - a.y, vz = double(c.z) - a.z;
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    return 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
}

Vec3f Triangle::point(double w0, double w1, double w2) const {
    return {float(w0 * a.x + w1 * b.x + w2 * c.x), float(w0 * a.y + w1 * b.y + w2 * c.y),
            float(w0 * a.z + w1 * b.z + w2 * c.z)};
}

namespace {

// Base rules in barycentric coordinates. The 7- and 12-point rules are Dunavant's (1985,
// "High degree efficient symmetrical Gaussian quadrature rules for the triangle"), degree 5 and 6;
// the 7-point one is Radon's, whose points have the closed form a = (6 -+ sqrt 15) / 21.
constexpr double kRadonA1 = 0.10128650732345633880;  // (6 - sqrt 15) / 21
constexpr double kRadonA2 = 0.47014206410511508977;  // (6 + sqrt 15) / 21
constexpr double kRadonW1 = 0.12593918054482715260;  // (155 - sqrt 15) / 1200
constexpr double kRadonW2 = 0.13239415278850618074;  // (155 + sqrt 15) / 1200

constexpr std::array<TriangleSample, 1> kRule1 = {{{1.0 / 3, 1.0 / 3, 1.0 / 3, 1.0}}};
constexpr std::array<TriangleSample, 3> kRule3 = {{
    {2.0 / 3, 1.0 / 6, 1.0 / 6, 1.0 / 3},
    {1.0 / 6, 2.0 / 3, 1.0 / 6, 1.0 / 3},
    {1.0 / 6, 1.0 / 6, 2.0 / 3, 1.0 / 3},
}};
constexpr std::array<TriangleSample, 7> kRule7 = {{
    {1.0 / 3, 1.0 / 3, 1.0 / 3, 9.0 / 40},
    {1 - 2 * kRadonA1, kRadonA1, kRadonA1, kRadonW1},
    {kRadonA1, 1 - 2 * kRadonA1, kRadonA1, kRadonW1},
    {kRadonA1, kRadonA1, 1 - 2 * kRadonA1, kRadonW1},
    {1 - 2 * kRadonA2, kRadonA2, kRadonA2, kRadonW2},
    {kRadonA2, 1 - 2 * kRadonA2, kRadonA2, kRadonW2},
    {kRadonA2, kRadonA2, 1 - 2 * kRadonA2, kRadonW2},
}};
constexpr double kD6A = 0.249286745170910, kD6AW = 0.116786275726379;
constexpr double kD6B = 0.063089014491502, kD6BW = 0.050844906370207;
constexpr double kD6C1 = 0.053145049844817, kD6C2 = 0.310352451033784, kD6CW = 0.082851075618374;
constexpr double kD6C3 = 1 - kD6C1 - kD6C2;
constexpr std::array<TriangleSample, 12> kRule12 = {{
    {1 - 2 * kD6A, kD6A, kD6A, kD6AW},
    {kD6A, 1 - 2 * kD6A, kD6A, kD6AW},
    {kD6A, kD6A, 1 - 2 * kD6A, kD6AW},
    {1 - 2 * kD6B, kD6B, kD6B, kD6BW},
    {kD6B, 1 - 2 * kD6B, kD6B, kD6BW},
    {kD6B, kD6B, 1 - 2 * kD6B, kD6BW},
    {kD6C1, kD6C2, kD6C3, kD6CW},
    {kD6C1, kD6C3, kD6C2, kD6CW},
    {kD6C2, kD6C1, kD6C3, kD6CW},
    {kD6C2, kD6C3, kD6C1, kD6CW},
    {kD6C3, kD6C1, kD6C2, kD6CW},
    {kD6C3, kD6C2, kD6C1, kD6CW},
}};

std::span<const TriangleSample> base_rule(int points) {
    switch (points) {
        case 1: return kRule1;
        case 3: return kRule3;
        case 7: return kRule7;
        case 12: return kRule12;
        default: return {};
    }
}

// Splits count into r * 4^levels with the largest base rule r; false when there is none.
bool decompose(int count, int& rule, int& levels) {
    if (count < 1 || count > kMaxTriangleSampleCount) return false;
    for (int r : {12, 7, 3, 1}) {
        if (count % r != 0) continue;
        int rest = count / r, k = 0;
        while (rest % 4 == 0) {
            rest /= 4;
            ++k;
        }
        if (rest == 1) {
            rule = r;
            levels = k;
            return true;
        }
    }
    return false;
}

// A sub-triangle as the barycentric coordinates of its three corners.
struct BaryTriangle {
    std::array<std::array<double, 3>, 3> corner;
};

std::array<double, 3> midpoint(const std::array<double, 3>& p, const std::array<double, 3>& q) {
    return {0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]), 0.5 * (p[2] + q[2])};
}

// Emits the base rule on every sub-triangle of `levels` midpoint subdivisions of t, depth first
// in the child order corner 0, corner 1, corner 2, middle (the order of element subdivision).
void emit(const BaryTriangle& t, int levels, std::span<const TriangleSample> rule, double scale,
          std::vector<TriangleSample>& out) {
    if (levels == 0) {
        for (const TriangleSample& s : rule) {
            TriangleSample p{};
            double* w[3] = {&p.w0, &p.w1, &p.w2};
            for (int k = 0; k < 3; ++k)
                *w[k] = s.w0 * t.corner[0][k] + s.w1 * t.corner[1][k] + s.w2 * t.corner[2][k];
            p.weight = s.weight * scale;
            out.push_back(p);
        }
        return;
    }
    const auto& [p0, p1, p2] = t.corner;
    const auto m01 = midpoint(p0, p1), m12 = midpoint(p1, p2), m20 = midpoint(p2, p0);
    const BaryTriangle children[4] = {
        {{p0, m01, m20}}, {{m01, p1, m12}}, {{m20, m12, p2}}, {{m12, m20, m01}}};
    for (const BaryTriangle& child : children) emit(child, levels - 1, rule, scale * 0.25, out);
}

}  // namespace

bool is_valid_triangle_sample_count(int count) {
    int rule = 0, levels = 0;
    return decompose(count, rule, levels);
}

std::vector<TriangleSample> triangle_samples(int count) {
    int rule = 0, levels = 0;
    if (!decompose(count, rule, levels)) return {};
    std::vector<TriangleSample> out;
    out.reserve(size_t(count));
    const BaryTriangle whole{{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}};
    emit(whole, levels, base_rule(rule), 1.0, out);
    return out;
}

std::vector<uint32_t> triangle_sample_parents(int count) {
    int rule = 0, levels = 0, dense_rule = 0, dense_levels = 0;
    if (!decompose(count, rule, levels) || count > kMaxTriangleSampleCount / 4 ||
        !decompose(4 * count, dense_rule, dense_levels) || dense_rule != rule ||
        dense_levels != levels + 1)
        return {};
    // Depth first: point i of the dense pattern is base point i % r of the sub-triangle i / r,
    // whose parent sub-triangle is (i / r) / 4.
    const uint32_t r = uint32_t(rule);
    std::vector<uint32_t> parents(size_t(4 * count));
    for (uint32_t i = 0; i < parents.size(); ++i) parents[i] = (i / (4 * r)) * r + i % r;
    return parents;
}

TriangleSample uniform_triangle_sample(double u1, double u2) {
    // Osada et al. 2002: w0 = 1 - sqrt(u1), w1 = sqrt(u1) (1 - u2), w2 = sqrt(u1) u2.
    const double s = std::sqrt(u1);
    return {1.0 - s, s * (1.0 - u2), s * u2, 1.0};
}

std::array<double, 2> uniform_triangle_coordinates(const TriangleSample& w) {
    const double s = 1.0 - w.w0;
    return {s * s, s > 0.0 ? w.w2 / s : 0.0};
}

uint64_t mix_bits(uint64_t value) {
    value += 0x9e3779b97f4a7c15ull;
    value = (value ^ (value >> 30)) * 0xbf58476d1ce4e5b9ull;
    value = (value ^ (value >> 27)) * 0x94d049bb133111ebull;
    return value ^ (value >> 31);
}

Pcg32::Pcg32(uint64_t seed, uint64_t stream) {
    // Hash both words so that neither consecutive seeds nor consecutive streams are related;
    // mixing the stream with a hashed seed keeps (s, t) and (t, s) apart as well.
    const uint64_t hashed_seed = mix_bits(seed);
    seed_raw(hashed_seed, mix_bits(stream ^ mix_bits(hashed_seed)));
}

Pcg32 Pcg32::from_raw(uint64_t init_state, uint64_t init_sequence) {
    Pcg32 generator;
    generator.seed_raw(init_state, init_sequence);
    return generator;
}

void Pcg32::seed_raw(uint64_t init_state, uint64_t init_sequence) {
    // pcg32_srandom_r.
    state_ = 0;
    increment_ = (init_sequence << 1u) | 1u;
    next_u32();
    state_ += init_state;
    next_u32();
}

uint32_t Pcg32::next_u32() {
    // pcg32_random_r: advance the LCG, output a xorshifted, randomly rotated high half.
    const uint64_t old = state_;
    state_ = old * 6364136223846793005ull + increment_;
    const uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
    const uint32_t rot = uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
}

double Pcg32::next_double() {
    // 27 + 26 bits, as in the classic genrand_res53.
    const uint32_t hi = next_u32() >> 5, lo = next_u32() >> 6;
    return (double(hi) * 67108864.0 + double(lo)) * (1.0 / 9007199254740992.0);
}

void orthonormal_basis(Vec3f n, Vec3f& t, Vec3f& b) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float c = n.x * n.y * a;
    t = Vec3f{1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x};
    b = Vec3f{c, sign + n.y * n.y * a, -n.y};
}

}  // namespace clusterbake
