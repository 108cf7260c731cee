// Tests of the triangle sample patterns and the PCG32 generator (sampling.h). The suite names
// start with FormFactor because the patterns exist for the form-factor quadrature.
#include "clusterbake/sampling.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <set>
#include <utility>
#include <vector>

namespace clusterbake {
namespace {

double factorial(int n) { return n <= 1 ? 1.0 : n * factorial(n - 1); }

// The average over the triangle of w1^i w2^j: (2 i! j!) / (i + j + 2)!.
double monomial_average(int i, int j) {
    return 2.0 * factorial(i) * factorial(j) / factorial(i + j + 2);
}

double pattern_average(const std::vector<TriangleSample>& pattern, int i, int j) {
    double sum = 0.0;
    for (const TriangleSample& s : pattern) sum += s.weight * std::pow(s.w1, i) * std::pow(s.w2, j);
    return sum;
}

// The largest error of the pattern over the monomials of total degree `degree`.
double worst_monomial_error(const std::vector<TriangleSample>& pattern, int degree) {
    double worst = 0.0;
    for (int i = 0; i <= degree; ++i) {
        const int j = degree - i;
        worst = std::max(worst, std::abs(pattern_average(pattern, i, j) - monomial_average(i, j)));
    }
    return worst;
}

TEST(FormFactorSampling, BaseRulesIntegrateTheirDegreeExactly) {
    struct Rule {
        int points, degree;
    };
    for (const Rule rule : {Rule{1, 1}, Rule{3, 2}, Rule{7, 5}, Rule{12, 6}}) {
        const std::vector<TriangleSample> pattern = triangle_samples(rule.points);
        ASSERT_EQ(pattern.size(), size_t(rule.points));
        for (int degree = 0; degree <= rule.degree; ++degree) {
            // Tolerance: the 12-point weights are tabulated to 15 digits.
            EXPECT_LT(worst_monomial_error(pattern, degree), 1e-13)
                << rule.points << " points, degree " << degree;
        }
        // And not one degree more: the check above can fail.
        EXPECT_GT(worst_monomial_error(pattern, rule.degree + 1), 1e-6) << rule.points;
    }
}

TEST(FormFactorSampling, PatternsArePositiveInteriorAndNormalised) {
    for (int count : {1, 3, 4, 7, 12, 16, 28, 48, 64, 112, 192, 448, 768, 12 * 4096}) {
        ASSERT_TRUE(is_valid_triangle_sample_count(count)) << count;
        const std::vector<TriangleSample> pattern = triangle_samples(count);
        ASSERT_EQ(pattern.size(), size_t(count));
        double total = 0.0;
        for (const TriangleSample& s : pattern) {
            EXPECT_GT(s.weight, 0.0);
            EXPECT_GT(s.w0, 0.0);
            EXPECT_GT(s.w1, 0.0);
            EXPECT_GT(s.w2, 0.0);
            EXPECT_NEAR(s.w0 + s.w1 + s.w2, 1.0, 1e-15);
            total += s.weight;
        }
        EXPECT_NEAR(total, 1.0, 1e-12) << count;
    }
}

TEST(FormFactorSampling, InvalidCountsGiveNoPattern) {
    for (int count : {0, -1, 2, 5, 6, 8, 9, 10, 11, 13, 20, 24, 12 * 4096 * 4}) {
        EXPECT_FALSE(is_valid_triangle_sample_count(count)) << count;
        EXPECT_TRUE(triangle_samples(count).empty()) << count;
    }
}

TEST(FormFactorSampling, FourIsTheCentroidsOfTheMidpointSubTriangles) {
    const std::vector<TriangleSample> pattern = triangle_samples(4);
    std::set<std::array<long, 3>> points;
    for (const TriangleSample& s : pattern) {
        EXPECT_DOUBLE_EQ(s.weight, 0.25);
        points.insert({std::lround(s.w0 * 6), std::lround(s.w1 * 6), std::lround(s.w2 * 6)});
    }
    const std::set<std::array<long, 3>> expected = {{4, 1, 1}, {1, 4, 1}, {1, 1, 4}, {2, 2, 2}};
    EXPECT_EQ(points, expected);
}

TEST(FormFactorSampling, ParentsAreTheSamePointOneSubdivisionUp) {
    // count: the parent pattern; levels: its subdivisions (so a point and its parent share a
    // sub-triangle of that level, whose barycentric coordinates span 1 / 2^levels).
    const std::pair<int, int> cases[] = {{1, 0},  {4, 1},  {16, 2}, {7, 0},
                                         {28, 1}, {12, 0}, {48, 1}};
    for (const auto& [count, levels] : cases) {
        const std::vector<TriangleSample> coarse = triangle_samples(count);
        const std::vector<TriangleSample> fine = triangle_samples(4 * count);
        const std::vector<uint32_t> parents = triangle_sample_parents(count);
        ASSERT_EQ(parents.size(), fine.size()) << count;
        std::vector<int> children(coarse.size(), 0);
        std::vector<std::array<double, 3>> mean(coarse.size(), {0, 0, 0});
        const double span = std::ldexp(1.0, -levels);
        for (size_t i = 0; i < fine.size(); ++i) {
            const uint32_t p = parents[i];
            ASSERT_LT(p, coarse.size()) << count;
            ++children[p];
            EXPECT_DOUBLE_EQ(fine[i].weight, coarse[p].weight / 4) << count << " " << i;
            const double d = std::max({std::fabs(fine[i].w0 - coarse[p].w0),
                                       std::fabs(fine[i].w1 - coarse[p].w1),
                                       std::fabs(fine[i].w2 - coarse[p].w2)});
            EXPECT_LT(d, span) << count << " " << i;
            mean[p] = {mean[p][0] + fine[i].w0 / 4, mean[p][1] + fine[i].w1 / 4,
                       mean[p][2] + fine[i].w2 / 4};
        }
        for (size_t p = 0; p < coarse.size(); ++p) {
            EXPECT_EQ(children[p], 4) << count << " " << p;
            // Centroids (r = 1): the 4 children's centroids average to their parent's.
            if (count == 1 || count == 4 || count == 16) {
                EXPECT_NEAR(mean[p][0], coarse[p].w0, 1e-12) << count;
                EXPECT_NEAR(mean[p][1], coarse[p].w1, 1e-12) << count;
            }
        }
    }
    // 3's 4x pattern is the 12-point rule, not the 3-point rule subdivided; invalid counts.
    for (int count : {3, 0, 2, 5, 12 * 4096})
        EXPECT_TRUE(triangle_sample_parents(count).empty()) << count;
}

TEST(FormFactorSampling, CompositePatternsConverge) {
    // A smooth non-polynomial integrand, exp(w1) cos(w2), whose average over the triangle is
    // 2 * int_0^1 e^u sin(1 - u) du = e - sin 1 - cos 1
    // (an antiderivative of e^u sin(1 - u) is e^u (sin(1 - u) + cos(1 - u)) / 2).
    auto f = [](const TriangleSample& s) { return std::exp(s.w1) * std::cos(s.w2); };
    auto average = [&](int count) {
        double sum = 0.0;
        for (const TriangleSample& s : triangle_samples(count)) sum += s.weight * f(s);
        return sum;
    };
    const double exact = std::exp(1.0) - std::sin(1.0) - std::cos(1.0);
    const double e1 = std::abs(average(1) - exact);
    const double e4 = std::abs(average(4) - exact);
    const double e16 = std::abs(average(16) - exact);
    const double e7 = std::abs(average(7) - exact);
    const double e28 = std::abs(average(28) - exact);
    // Degree 1 rules: error / 4 per halving of h (tolerance: a factor 3 at least).
    EXPECT_LT(e4, e1 / 3);
    EXPECT_LT(e16, e4 / 3);
    // Degree 5: error / 64 per halving (at least 30).
    EXPECT_LT(e28, e7 / 30);
    EXPECT_LT(std::abs(average(12 * 256) - exact), 1e-13);
}

TEST(FormFactorSampling, UniformTriangleSamplesHaveTheRightMoments) {
    Pcg32 rng(20240611);
    const int n = 200000;
    double m0 = 0, m1 = 0, m2 = 0, m11 = 0;
    for (int k = 0; k < n; ++k) {
        const double u1 = rng.next_double(), u2 = rng.next_double();
        const TriangleSample s = uniform_triangle_sample(u1, u2);
        ASSERT_GE(s.w0, 0.0);
        ASSERT_GE(s.w1, 0.0);
        ASSERT_GE(s.w2, 0.0);
        m0 += s.w0;
        m1 += s.w1;
        m2 += s.w2;
        m11 += s.w1 * s.w1;
    }
    // Uniform on the triangle: E[w_i] = 1/3 (standard deviation of one sample sqrt(1/18)),
    // E[w1^2] = 1/6. Tolerance: 5 standard errors.
    const double tol = 5.0 * std::sqrt(1.0 / 18.0 / n);
    EXPECT_NEAR(m0 / n, 1.0 / 3, tol);
    EXPECT_NEAR(m1 / n, 1.0 / 3, tol);
    EXPECT_NEAR(m2 / n, 1.0 / 3, tol);
    EXPECT_NEAR(m11 / n, 1.0 / 6, 2 * tol);
}

TEST(FormFactorSampling, UniformTriangleCoordinatesInvertTheSample) {
    // Every point of the 16-point pattern maps to a point of the unit square and back to itself
    // (to rounding), and so do random points; at the corner w0 = 1, u1 = 0.
    std::vector<TriangleSample> points = triangle_samples(16);
    Pcg32 rng(7);
    for (int k = 0; k < 1000; ++k)
        points.push_back(uniform_triangle_sample(rng.next_double(), rng.next_double()));
    for (const TriangleSample& w : points) {
        const auto [u1, u2] = uniform_triangle_coordinates(w);
        ASSERT_GE(u1, 0.0);
        ASSERT_LE(u1, 1.0);
        ASSERT_GE(u2, 0.0);
        ASSERT_LE(u2, 1.0);
        const TriangleSample back = uniform_triangle_sample(u1, u2);
        EXPECT_NEAR(back.w0, w.w0, 1e-12);
        EXPECT_NEAR(back.w1, w.w1, 1e-12);
        EXPECT_NEAR(back.w2, w.w2, 1e-12);
    }
    EXPECT_EQ(uniform_triangle_coordinates({1.0, 0.0, 0.0, 1.0})[0], 0.0);
}

TEST(FormFactorPcg32, MatchesTheReferenceOutput) {
    // pcg32-demo (pcg-random.org minimal C implementation) with initstate 42, initseq 54.
    Pcg32 rng = Pcg32::from_raw(42, 54);
    const uint32_t expected[] = {0xa15c02b7, 0x7b47f409, 0xba1d3330,
                                 0x83d2f293, 0xbfa4784b, 0xcbed606e};
    for (uint32_t value : expected) EXPECT_EQ(rng.next_u32(), value);
}

TEST(FormFactorPcg32, IsDeterministic) {
    Pcg32 a(7, 3), b(7, 3);
    for (int k = 0; k < 100; ++k) ASSERT_EQ(a.next_u32(), b.next_u32());
}

// Pearson correlation of the first n doubles of two generators.
double correlation(Pcg32 a, Pcg32 b, int n) {
    double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    for (int k = 0; k < n; ++k) {
        const double x = a.next_double(), y = b.next_double();
        sa += x;
        sb += y;
        saa += x * x;
        sbb += y * y;
        sab += x * y;
    }
    const double cov = sab / n - (sa / n) * (sb / n);
    return cov / std::sqrt((saa / n - sa / n * sa / n) * (sbb / n - sb / n * sb / n));
}

TEST(FormFactorPcg32, HashedSeedsGiveUncorrelatedStreams) {
    // Consecutive seeds and consecutive streams: correlation within 5 standard errors of 0
    // (standard error 1 / sqrt(n)).
    const int n = 20000;
    const double tol = 5.0 / std::sqrt(double(n));
    for (uint64_t seed = 0; seed < 8; ++seed) {
        EXPECT_LT(std::abs(correlation(Pcg32(seed), Pcg32(seed + 1), n)), tol) << seed;
        EXPECT_LT(std::abs(correlation(Pcg32(5, seed), Pcg32(5, seed + 1), n)), tol) << seed;
        EXPECT_NE(Pcg32(seed).next_u32(), Pcg32(seed + 1).next_u32());
    }
}

TEST(FormFactorPcg32, DoublesAreUniform) {
    // Chi-square over 32 bins, 31 degrees of freedom: the 99.99th percentile is about 66.
    Pcg32 rng(99);
    const int n = 320000, bins = 32;
    std::vector<int> count(bins, 0);
    for (int k = 0; k < n; ++k) {
        const double u = rng.next_double();
        ASSERT_GE(u, 0.0);
        ASSERT_LT(u, 1.0);
        ++count[size_t(u * bins)];
    }
    double chi2 = 0.0;
    const double expected = double(n) / bins;
    for (int c : count) chi2 += (c - expected) * (c - expected) / expected;
    EXPECT_LT(chi2, 66.0);
}

}  // namespace
}  // namespace clusterbake
