// atan2 for the angles of Lambert's form factor formula, to double precision but without libm's
// slow paths: the solver computes three or four such angles per form factor, hundreds of
// millions per bake, and glibc's atan2 was 15% of a Cornell box bake's time (perf, 2 cores).
#pragma once

#include <cmath>

namespace clusterbake {

// atan2(y, x) for y >= 0 (an angle in [0, pi]); 0 for (0, 0), as std::atan2(+0, +0). Relative
// error 2.8e-16 against std::atan2 at worst (fast_atan2_test.cpp). The octant reduction brings the
// argument to |t| <= tan(pi/8); there atan(t) = t + t^3 Q(t^2), Q of degree 10 a Chebyshev fit
// to (atan(t) - t) / t^3 computed at 40 digits (mpmath.chebyfit), with a relative error of
// 1.1e-16 in double evaluation.
inline double fast_atan2(double y, double x) {
    constexpr double kPi = 3.14159265358979323846;
    constexpr double kTanPiOver8 = 0.41421356237309504880;
    constexpr double kQ[] = {-0.01917688711906226, 0.03923165829558719,  -0.0508544973794026,
                             0.0585814891280221,   -0.06664511447381948, 0.07692183190826087,
                             -0.09090904578123903, 0.11111111015256361,  -0.14285714284666542,
                             0.1999999999999552,   -0.3333333333333333};
    const double ax = std::abs(x);
    // Selects rather than branches: the octants of a bake's angles are hard to predict.
    const bool steep = y > ax;  // past pi/4 from the x axis: use pi/2 - atan(ax / y)
    const double num = steep ? ax : y, den = steep ? y : ax;
    if (!(den > 0.0)) return 0.0;  // both zero (a zero-length vector's angle)
    const bool upper = num > kTanPiOver8 * den;  // atan(t) = pi/4 + atan((t - 1) / (t + 1))
    const double t = (upper ? num - den : num) / (upper ? num + den : den);
    // Q(u) by Estrin's scheme: a shorter dependency chain than Horner's.
    const double u = t * t, u2 = u * u, u4 = u2 * u2;
    const double p01 = kQ[0] * u + kQ[1], p23 = kQ[2] * u + kQ[3], p45 = kQ[4] * u + kQ[5];
    const double p67 = kQ[6] * u + kQ[7], p89 = kQ[8] * u + kQ[9];
    const double p03 = p01 * u2 + p23, p47 = p45 * u2 + p67;
    const double p07 = p03 * u4 + p47;
    const double q = (p07 * u2 + p89) * u + kQ[10];
    double angle = (upper ? kPi / 4 : 0.0) + (t + t * u * q);
    angle = steep ? kPi / 2 - angle : angle;
    return x < 0.0 ? kPi - angle : angle;
}

}  // namespace clusterbake
