// probe_errors (probe_error.h): the report's and the accuracy tests' scoring of a bake against
// the reference, on hand-made values whose statistics are known exactly.
#include "clusterbake/probe_error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace clusterbake {
namespace {

ReferenceValue reference(float h, float se = 0.0f) {
    ReferenceValue r;
    r.irradiance = {h, h, h};
    r.standard_error = {se, se, se};
    return r;
}

TEST(ProbeError, RelativeRmsAndMaxOverTheChannelSums) {
    // Errors +10%, -20%, 0: rms = sqrt((0.01 + 0.04 + 0) / 3), max = 0.2.
    const std::vector<ReferenceValue> ref{reference(1), reference(2), reference(4)};
    const std::vector<Vec3f> values{{1.1f, 1.1f, 1.1f}, {1.6f, 1.6f, 1.6f}, {4, 4, 4}};
    const ProbeErrorStats e = probe_errors(values, ref);
    EXPECT_EQ(e.scored, 3u);
    EXPECT_EQ(e.dark, 0u);
    EXPECT_NEAR(e.rms, std::sqrt(0.05 / 3), 1e-6);
    EXPECT_NEAR(e.max, 0.2, 1e-6);
    EXPECT_NEAR(e.median, 0.1, 1e-6);  // of 0, 0.1, 0.2
    EXPECT_NEAR(e.net_rms, e.rms, 1e-12);  // an exact reference: nothing to remove
    EXPECT_EQ(e.noise, 0.0);
}

TEST(ProbeError, DarkProbesDoNotDominate) {
    // 99 probes at H = 1 with a 1% error, and one at 1e-7 of that (as under the Cornell box's
    // block) where the bake has 0.002: relative error 2e4. Left out, the RMS is the 1%.
    std::vector<ReferenceValue> ref(99, reference(1.0f));
    std::vector<Vec3f> values(99, Vec3f{1.01f, 1.01f, 1.01f});
    ref.push_back(reference(1e-7f));
    values.push_back({0.002f, 0.002f, 0.002f});
    const ProbeErrorStats e = probe_errors(values, ref);
    EXPECT_EQ(e.scored, 99u);
    EXPECT_EQ(e.dark, 1u);
    EXPECT_NEAR(e.rms, 0.01, 1e-6);
    EXPECT_NEAR(e.max, 0.01, 1e-6);
    EXPECT_NEAR(e.median, 0.01, 1e-6);
}

TEST(ProbeError, TheThresholdIsOnePercentOfTheMean) {
    // Mean reference H (1 + 1 + 0.006 + 0.004) / 4 = 0.5025, 1% of it 0.005025: the probe at
    // 0.006 is scored (its error is +100%), the one at 0.004 is dark.
    const std::vector<ReferenceValue> ref{reference(1), reference(1), reference(0.006f),
                                          reference(0.004f)};
    const std::vector<Vec3f> values{{1, 1, 1}, {1, 1, 1}, {0.012f, 0.012f, 0.012f}, {1, 1, 1}};
    const ProbeErrorStats e = probe_errors(values, ref);
    EXPECT_EQ(e.scored, 3u);
    EXPECT_EQ(e.dark, 1u);
    EXPECT_NEAR(e.max, 1.0, 1e-5);
    EXPECT_NEAR(e.rms, std::sqrt(1.0 / 3.0), 1e-5);
    EXPECT_NEAR(e.median, 0.0, 1e-6);  // of 0, 0, 1
}

TEST(ProbeError, TheReferenceNoiseIsRemovedInQuadrature) {
    // Relative errors of 5% each against a reference with 3% relative standard error (of the
    // channel sum 3h: per channel se = h * 0.03 * sqrt(3), summed in quadrature):
    // net = sqrt(0.05^2 - 0.03^2) = 0.04.
    const std::vector<ReferenceValue> ref(10, reference(2.0f, 2.0f * 0.03f * std::sqrt(3.0f)));
    const std::vector<Vec3f> values(10, Vec3f{2.1f, 2.1f, 2.1f});
    const ProbeErrorStats e = probe_errors(values, ref);
    EXPECT_NEAR(e.rms, 0.05, 1e-6);
    EXPECT_NEAR(e.noise, 0.03, 1e-6);
    EXPECT_NEAR(e.net_rms, 0.04, 1e-6);
    // Noise larger than the error: floored at 0, not NaN.
    const std::vector<Vec3f> exact(10, Vec3f{2, 2, 2});
    EXPECT_EQ(probe_errors(exact, ref).net_rms, 0.0);
}

TEST(ProbeError, MedianOfAnEvenCountIsTheMeanOfTheMiddleTwo) {
    const std::vector<ReferenceValue> ref(4, reference(1.0f));
    // Errors 0.4, -0.1, 0.3, 0 (magnitudes sorted 0, 0.1, 0.3, 0.4): median 0.2.
    const std::vector<Vec3f> values{Vec3f(1.4f), Vec3f(0.9f), Vec3f(1.3f), Vec3f(1.0f)};
    EXPECT_NEAR(probe_errors(values, ref).median, 0.2, 1e-6);
}

TEST(ProbeError, ExcludedAndNonFiniteAreSkipped) {
    std::vector<ReferenceValue> ref{reference(1), reference(1), reference(1)};
    ref[1].excluded = true;
    const std::vector<Vec3f> values{{1, 1, 1}, {5, 5, 5}, {NAN, NAN, NAN}};
    const ProbeErrorStats e = probe_errors(values, ref);
    EXPECT_EQ(e.scored, 1u);
    EXPECT_EQ(e.max, 0.0);
    const ProbeErrorStats none = probe_errors(std::vector<Vec3f>{}, ref);
    EXPECT_EQ(none.scored, 0u);
    EXPECT_TRUE(std::isnan(none.rms));
}

}  // namespace
}  // namespace clusterbake
