// fast_atan2 against std::atan2 over the whole upper half plane, at magnitudes from 1e-30 to
// 1e30 and at the octant boundaries where its reduction switches branch.
#include "fast_atan2.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace clusterbake {
namespace {

double relative_error(double y, double x) {
    const double exact = std::atan2(y, x);
    return std::abs(fast_atan2(y, x) - exact) / exact;
}

TEST(FastAtan2, MatchesLibmToDoublePrecision) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> unit(-1.0, 1.0), decade(-30.0, 30.0);
    double worst = 0.0;
    for (int i = 0; i < 1'000'000; ++i) {
        const double x = unit(rng) * std::pow(10.0, decade(rng));
        double y = std::abs(unit(rng)) * std::pow(10.0, decade(rng));
        // Every few draws, land next to the boundaries y = |x| and y = tan(pi/8) |x|.
        if (i % 5 == 1) y = std::abs(x) * (1.0 + 1e-9 * unit(rng));
        if (i % 5 == 2) y = std::abs(x) * 0.41421356237309504880 * (1.0 + 1e-12 * unit(rng));
        if (y == 0.0) continue;
        worst = std::max(worst, relative_error(y, x));
    }
    // Measured 2.8e-16 (a few units in the last place: the fit's 1.1e-16 and the reduction's
    // rounding).
    EXPECT_LT(worst, 5e-16);
}

TEST(FastAtan2, AxesAndDiagonals) {
    constexpr double kPi = 3.14159265358979323846;
    EXPECT_EQ(fast_atan2(0.0, 1.0), 0.0);
    EXPECT_EQ(fast_atan2(0.0, 0.0), 0.0);  // a zero vector's angle, as std::atan2(+0, +0)
    EXPECT_NEAR(fast_atan2(0.0, -1.0), kPi, 1e-15);
    EXPECT_NEAR(fast_atan2(1.0, 0.0), kPi / 2, 1e-15);
    EXPECT_NEAR(fast_atan2(1.0, 1.0), kPi / 4, 1e-15);
    EXPECT_NEAR(fast_atan2(1.0, -1.0), 3 * kPi / 4, 1e-15);
    // Tiny angles keep their relative accuracy (Lambert's sum for a far sender adds them).
    EXPECT_LT(relative_error(1e-200, 1.0), 1e-15);
    EXPECT_LT(relative_error(1e-200, -1.0), 1e-15);
}

}  // namespace
}  // namespace clusterbake
