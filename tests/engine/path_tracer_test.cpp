// The Monte Carlo reference against closed forms. Estimators with noise are checked by z-scores
// over many probes: z = (H - exact) / standard_error should have mean ~0 and standard deviation
// ~1 when both the estimate and its error are right (a biased H moves the mean, a wrong error
// the spread). Delta-light and sky cases without noise are compared exactly. Exact values are
// computed here, in double, from the float geometry the tracer sees, with formulas independent
// of the engine (Lambert's polygon formula, Howell's corner form factor).
#include "clusterbake/path_tracer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "clusterbake/scene_generators.h"
#include "form_factor_closed_forms.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

constexpr double kPi = std::numbers::pi;

uint32_t add_material(Scene& scene, Vec3f reflectance, Vec3f emission, bool double_sided) {
    Material m;
    m.name = "m" + std::to_string(scene.materials.size());
    m.reflectance = reflectance;
    m.emission = emission;
    m.double_sided = double_sided;
    scene.materials.push_back(m);
    return uint32_t(scene.materials.size() - 1);
}

// The rectangle [x0, x1] x [z0, z1] at height y, its front facing +y (up) or -y.
void add_rect_y(Scene& scene, float y, float x0, float x1, float z0, float z1, bool up,
                uint32_t material) {
    const Vec3f a{x0, y, z0}, b{x0, y, z1}, c{x1, y, z1}, d{x1, y, z0};
    if (up) {
        ASSERT_TRUE(scene.add_triangle(a, b, c, material, 0));
        ASSERT_TRUE(scene.add_triangle(a, c, d, material, 0));
    } else {
        ASSERT_TRUE(scene.add_triangle(a, c, b, material, 0));
        ASSERT_TRUE(scene.add_triangle(a, d, c, material, 0));
    }
}

// Lambert's formula: the form factor from a point (x, unit normal n) to a planar polygon lying
// wholly in front of the point's tangent plane, F = 1/(2 pi) |sum_i angle_i n . unit(r_i x r_i+1)|.
double polygon_form_factor(Vec3d x, Vec3d n, const std::vector<Vec3d>& polygon) {
    double sum = 0.0;
    for (size_t i = 0; i < polygon.size(); ++i) {
        const Vec3d a = polygon[i] - x, b = polygon[(i + 1) % polygon.size()] - x;
        const double angle = std::acos(std::clamp(dot(normalize(a), normalize(b)), -1.0, 1.0));
        sum += angle * dot(n, normalize(cross(a, b)));
    }
    return std::fabs(sum) / (2.0 * kPi);
}

// Howell's corner form factor extended to any foot point by signed superposition: from a point
// at distance c below (or above) the plane of a parallel rectangle [x0, x1] x [z0, z1], facing it,
// whose foot point is (px, pz).
double parallel_rectangle_form_factor(double px, double pz, double c, double x0, double x1,
                                      double z0, double z1) {
    auto corner = [&](double a, double b) {
        const double sign = (a < 0) == (b < 0) ? 1.0 : -1.0;
        return sign * closed_forms::point_parallel_rectangle_corner(std::fabs(a), std::fabs(b), c);
    };
    return corner(x1 - px, z1 - pz) - corner(x0 - px, z1 - pz) - corner(x1 - px, z0 - pz) +
           corner(x0 - px, z0 - pz);
}

// z = (H - exact) / standard_error over many probes: mean ~0 and standard deviation ~1 when the
// estimate and its error are right (a biased H moves the mean, a wrong error the spread). The
// mean of z is slightly negative even for an unbiased estimator with right-skewed paths (a rare
// large path raises H and its error together), about -skewness / (2 sqrt(N)); the pooled score
// sum(H - exact) / sqrt(sum se^2), which divides by no per-probe estimate, checks bias alone.
struct ZStats {
    double mean = 0.0, stdev = 0.0, pooled = 0.0;
    size_t count = 0;
};

ZStats z_stats(const std::vector<ReferenceValue>& values, const std::vector<double>& exact,
               int c) {
    ZStats s;
    std::vector<double> z;
    double difference = 0.0, variance = 0.0;
    for (size_t i = 0; i < values.size(); ++i) {
        EXPECT_FALSE(values[i].excluded) << "probe " << i;
        EXPECT_GT(values[i].standard_error[c], 0.0f) << "probe " << i;
        const double se = values[i].standard_error[c];
        z.push_back((double(values[i].irradiance[c]) - exact[i]) / se);
        difference += double(values[i].irradiance[c]) - exact[i];
        variance += se * se;
    }
    s.count = z.size();
    for (double v : z) s.mean += v;
    s.mean /= double(z.size());
    for (double v : z) s.stdev += (v - s.mean) * (v - s.mean);
    s.stdev = std::sqrt(s.stdev / double(z.size() - 1));
    s.pooled = difference / std::sqrt(variance);
    return s;
}

// Bounds, for 40 to 100 probes: |mean| < 3.5 / sqrt(count) (3.5 sigma of a mean of unit
// normals), spread in [0.7, 1.3] (about 3 sigma of a standard deviation over 40, the per-probe
// errors being estimates themselves), |pooled| < 4.
void expect_z_ok(const ZStats& s, const std::string& what) {
    std::printf("[ z-score ] %s: %zu probes, mean %+.3f, stdev %.3f, pooled %+.2f\n",
                what.c_str(), s.count, s.mean, s.stdev, s.pooled);
    EXPECT_LT(std::fabs(s.mean), 3.5 / std::sqrt(double(s.count))) << what;
    EXPECT_GT(s.stdev, 0.7) << what;
    EXPECT_LT(s.stdev, 1.3) << what;
    EXPECT_LT(std::fabs(s.pooled), 4.0) << what;
}

std::vector<ReferenceValue> trace(const Scene& scene, const Sky& sky,
                                  const std::vector<Probe>& probes, ReferenceSettings settings) {
    Expected<std::vector<ReferenceValue>> values = trace_reference(scene, sky, probes, settings);
    EXPECT_TRUE(values) << values.status().to_string();
    if (!values) return {};
    EXPECT_EQ(values->size(), probes.size());
    return std::move(*values);
}

Probe probe(Vec3f p, Vec3f n) { return Probe{to_double(p), to_double(normalize(n))}; }

// A counter-based uniform in [0, 1) for placing probes (not the tracer's generator).
double hash_uniform(uint64_t i) {
    uint64_t x = i * 0x9E3779B97F4A7C15ull + 0x2545F4914F6CDD1Dull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return double((x ^ (x >> 31)) >> 11) * 0x1p-53;
}

// ---- area lights ------------------------------------------------------------------------------

// A one-sided unit square emitter facing down (reflectance 0, so nothing comes back from it) and
// probes below it at random points, heights and tilts; H = F * pi * Le by Lambert's formula.
// `scale` and `offset` move the whole configuration: the offsets are scale-relative, so the
// z-scores must not change.
void square_emitter_case(float scale, float offset, const std::string& what) {
    Scene scene;
    const Vec3f le{2.0f, 1.0f, 0.5f};
    const uint32_t light = add_material(scene, Vec3f(0.0f), le, false);
    const float x0 = offset - 0.5f * scale, x1 = offset + 0.5f * scale;
    const float height = offset + 1.0f * scale;
    add_rect_y(scene, height, x0, x1, x0, x1, /*up=*/false, light);
    std::vector<Probe> probes;
    std::vector<double> exact;
    const std::vector<Vec3d> polygon{{x0, height, x0}, {x0, height, x1}, {x1, height, x1},
                                     {x1, height, x0}};
    for (uint64_t i = 0; probes.size() < 100; ++i) {
        const float px = offset + scale * float(hash_uniform(4 * i) * 2.0 - 1.0);
        const float pz = offset + scale * float(hash_uniform(4 * i + 1) * 2.0 - 1.0);
        const float py = offset + scale * float(hash_uniform(4 * i + 2) * 0.8 + 0.1);
        const double tilt = hash_uniform(4 * i + 3) * 0.5, azimuth = double(i) * 2.4;
        const Vec3f n{float(std::sin(tilt) * std::cos(azimuth)), float(std::cos(tilt)),
                      float(std::sin(tilt) * std::sin(azimuth))};
        const Probe p = probe({px, py, pz}, n);
        bool above = true;  // Lambert's formula needs the emitter wholly above the horizon
        for (const Vec3d& v : polygon) above &= dot(p.normal, v - p.position) > 0.0;
        if (!above) continue;
        probes.push_back(p);
        exact.push_back(polygon_form_factor(p.position, p.normal, polygon) * kPi);
    }
    ReferenceSettings settings;
    settings.samples_per_probe = 256;
    const std::vector<ReferenceValue> values = trace(scene, Sky{}, probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    for (int c = 0; c < 3; ++c) {
        std::vector<double> channel_exact;
        for (double e : exact) channel_exact.push_back(e * le[c]);
        expect_z_ok(z_stats(values, channel_exact, c),
                    what + " channel " + std::to_string(c));
    }
}

TEST(PathTracer, SquareEmitterMatchesLambertsFormula) {
    square_emitter_case(1.0f, 0.0f, "square emitter");
}

TEST(PathTracer, ScaleAndDistanceFromTheOriginDoNotMatter) {
    square_emitter_case(1e-3f, 1.0f, "square emitter, 1 mm at 1 m");
    square_emitter_case(1e3f, 1e5f, "square emitter, 1 km at 100 km");
}

// A floor under the emitter: probes on it (reflectance of the floor is irrelevant: a floor
// point sees no floor), facing up; the corner superposition of Howell's formula.
TEST(PathTracer, FloorUnderASquareEmitterMatchesHowell) {
    Scene scene;
    const uint32_t light = add_material(scene, Vec3f(0.0f), Vec3f(3.0f), false);
    const uint32_t floor = add_material(scene, Vec3f(0.6f), Vec3f(0.0f), false);
    add_rect_y(scene, 1.0f, -0.5f, 0.5f, -0.5f, 0.5f, false, light);
    add_rect_y(scene, 0.0f, -2.0f, 2.0f, -2.0f, 2.0f, true, floor);
    std::vector<Probe> probes;
    std::vector<double> exact;
    for (uint64_t i = 0; i < 100; ++i) {
        const float px = float(hash_uniform(2 * i) * 3.0 - 1.5);
        const float pz = float(hash_uniform(2 * i + 1) * 3.0 - 1.5);
        probes.push_back(probe({px, 0.0f, pz}, {0, 1, 0}));
        exact.push_back(3.0 * kPi *
                        parallel_rectangle_form_factor(px, pz, 1.0, -0.5, 0.5, -0.5, 0.5));
    }
    ReferenceSettings settings;
    settings.samples_per_probe = 256;
    const std::vector<ReferenceValue> values = trace(scene, Sky{}, probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    expect_z_ok(z_stats(values, exact, 0), "floor under a square emitter");
}

// ---- one-sided and double-sided -------------------------------------------------------------

TEST(PathTracer, OneSidedEmittersAndReflectorsAreBlackBehind) {
    for (const bool double_sided : {false, true}) {
        SCOPED_TRACE(double_sided ? "double-sided" : "one-sided");
        // An emitter facing down at y = 1; probes above it looking down at its back.
        Scene emitter;
        add_rect_y(emitter, 1.0f, -0.5f, 0.5f, -0.5f, 0.5f, false,
                   add_material(emitter, Vec3f(0.0f), Vec3f(1.0f), double_sided));
        std::vector<Probe> above;
        std::vector<double> exact;
        for (int i = 0; i < 40; ++i) {
            const float px = -0.4f + 0.02f * float(i), c = 0.3f + 0.01f * float(i);
            above.push_back(probe({px, 1.0f + c, 0.1f}, {0, -1, 0}));
            exact.push_back(kPi * parallel_rectangle_form_factor(px, 0.1, c, -0.5, 0.5, -0.5, 0.5));
        }
        ReferenceSettings settings;
        settings.samples_per_probe = 256;
        const std::vector<ReferenceValue> values = trace(emitter, Sky{}, above, settings);
        ASSERT_EQ(values.size(), above.size());
        if (double_sided) {
            expect_z_ok(z_stats(values, exact, 0), "back of a double-sided emitter");
        } else {
            for (const ReferenceValue& v : values) {
                EXPECT_EQ(v.irradiance, Vec3f(0.0f)) << "the back of a one-sided emitter shines";
                EXPECT_EQ(v.standard_error, Vec3f(0.0f));
            }
        }

        // A reflector (rho 0.8) whose front faces up at y = 1, lit from below by a directional
        // light travelling up (E = 2 W/m^2); probes under it, facing up at its back. Its
        // radiosity is uniform, B = rho E, so H = F * rho * E, or 0 when one-sided.
        Scene reflector;
        add_rect_y(reflector, 1.0f, -1.0f, 1.0f, -1.0f, 1.0f, true,
                   add_material(reflector, Vec3f(0.8f), Vec3f(0.0f), double_sided));
        PunctualLight sun;
        sun.type = LightType::kDirectional;
        sun.direction = {0, 1, 0};
        sun.intensity = 2.0f;
        reflector.lights.push_back(sun);
        std::vector<Probe> below;
        exact.clear();
        for (int i = 0; i < 60; ++i) {
            const float px = -0.8f + 0.025f * float(i), c = 0.2f + 0.01f * float(i);
            below.push_back(probe({px, 1.0f - c, -0.2f}, {0, 1, 0}));
            exact.push_back(0.8 * 2.0 *
                            parallel_rectangle_form_factor(px, -0.2, c, -1.0, 1.0, -1.0, 1.0));
        }
        const std::vector<ReferenceValue> lit = trace(reflector, Sky{}, below, settings);
        ASSERT_EQ(lit.size(), below.size());
        if (double_sided) {
            expect_z_ok(z_stats(lit, exact, 0), "back of a double-sided reflector");
        } else {
            for (const ReferenceValue& v : lit)
                EXPECT_EQ(v.irradiance, Vec3f(0.0f)) << "the back of a one-sided surface reflects";
        }
    }
}

// ---- punctual lights (deltas: no noise where nothing reflects) -------------------------------

TEST(PathTracer, PointLightIsInverseSquareTimesCosine) {
    Scene scene;
    // A black floor facing up: H is the direct light alone.
    add_rect_y(scene, 0.0f, -5.0f, 5.0f, -5.0f, 5.0f, true,
               add_material(scene, Vec3f(0.0f), Vec3f(0.0f), false));
    PunctualLight bulb;
    bulb.position = {0.5f, 2.0f, -0.25f};
    bulb.color = {1.0f, 0.5f, 0.25f};
    bulb.intensity = 10.0f;
    scene.lights.push_back(bulb);
    PunctualLight ranged = bulb;  // with a range window
    ranged.position = {-1.0f, 1.0f, 1.0f};
    ranged.range = 3.0f;
    ranged.intensity = 4.0f;
    scene.lights.push_back(ranged);
    std::vector<Probe> probes;
    for (int i = 0; i < 20; ++i)
        probes.push_back(probe({-4.0f + 0.4f * float(i), 0.0f, 0.3f * float(i % 7) - 1.0f},
                               {0, 1, 0}));
    probes.push_back(probe({0.0f, 0.5f, 0.0f}, {1, 1, 0}));  // in the air, tilted
    probes.push_back(probe({0.0f, 0.5f, 0.0f}, {0, -1, 0}));  // facing away: 0
    probes.push_back(probe({0.5f, -0.5f, -0.25f}, {0, 1, 0}));  // under the floor: shadowed
    ReferenceSettings settings;
    settings.samples_per_probe = 16;
    const std::vector<ReferenceValue> values = trace(scene, Sky{}, probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    for (size_t i = 0; i < probes.size(); ++i) {
        const Vec3d x = probes[i].position, n = probes[i].normal;
        double expected = 0.0;  // channel 0: color 1
        if (x.y >= 0.0) {
            for (const PunctualLight& l : scene.lights) {
                const Vec3d d = to_double(l.position) - x;
                const double dist = length(d);
                double window = 1.0;
                if (l.range > 0) {
                    const double q = dist / l.range;
                    window = std::pow(std::clamp(1.0 - q * q * q * q, 0.0, 1.0), 2.0);
                }
                expected += l.intensity * std::max(0.0, dot(n, d) / dist) / (dist * dist) * window;
            }
        }
        // Relative 1e-5 (float arithmetic), absolute 1e-7 near zero.
        EXPECT_NEAR(values[i].irradiance.x, expected, 1e-5 * expected + 1e-7) << "probe " << i;
        EXPECT_NEAR(values[i].irradiance.y, 0.5 * expected, 1e-5 * expected + 1e-7);
        EXPECT_EQ(values[i].standard_error.x, 0.0f) << "a point light alone has no noise";
    }
}

TEST(PathTracer, SpotLightConeAndDirectionalShadow) {
    Scene scene;
    add_rect_y(scene, 0.0f, -5.0f, 5.0f, -5.0f, 5.0f, true,
               add_material(scene, Vec3f(0.5f), Vec3f(0.0f), false));
    PunctualLight spot;
    spot.type = LightType::kSpot;
    spot.position = {0.0f, 2.0f, 0.0f};
    spot.direction = {0.0f, -1.0f, 0.0f};
    spot.intensity = 8.0f;
    spot.inner_cone_angle = 0.2f;
    spot.outer_cone_angle = 0.4f;
    scene.lights.push_back(spot);
    std::vector<Probe> probes;
    std::vector<double> expected;
    for (int i = 0; i < 24; ++i) {
        // Radii from the axis out past the outer cone (2 tan 0.4 = 0.85).
        const double r = 0.05 * i;
        probes.push_back(probe({float(r), 0.0f, 0.0f}, {0, 1, 0}));
        const double d2 = r * r + 4.0, cos_a = 2.0 / std::sqrt(d2);
        const double t = std::clamp((cos_a - std::cos(0.4)) / (std::cos(0.2) - std::cos(0.4)),
                                    0.0, 1.0);
        expected.push_back(8.0 * cos_a / d2 * t * t);
    }
    ReferenceSettings settings;
    settings.samples_per_probe = 16;
    const std::vector<ReferenceValue> values = trace(scene, Sky{}, probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    for (size_t i = 0; i < probes.size(); ++i) {
        // Relative 1e-4 of the light without the cone factor: t^2 amplifies the float rounding
        // of cos a by 2 / (cos inner - cos outer) = 34.
        const double d2 = probes[i].position.x * probes[i].position.x + 4.0;
        EXPECT_NEAR(values[i].irradiance.x, expected[i], 1e-4 * 16.0 / std::pow(d2, 1.5) + 1e-7)
            << i;
    }
    EXPECT_GT(values[0].irradiance.x, 1.9f) << "full intensity on the axis";
    EXPECT_EQ(values.back().irradiance.x, 0.0f) << "dark outside the outer cone";

    // A sun at 60 degrees from the zenith over a floor with a blocker plate at y = 1 above
    // [0, 1] x [0, 1]: E cos 60 outside its shadow, 0 inside (the plate's back faces the sun:
    // every triangle blocks, whatever its side).
    Scene sunlit;
    add_rect_y(sunlit, 0.0f, -5.0f, 5.0f, -5.0f, 5.0f, true,
               add_material(sunlit, Vec3f(0.0f), Vec3f(0.0f), false));
    add_rect_y(sunlit, 1.0f, 0.0f, 1.0f, 0.0f, 1.0f, false,
               add_material(sunlit, Vec3f(0.0f), Vec3f(0.0f), false));
    PunctualLight sun;
    sun.type = LightType::kDirectional;
    sun.direction = normalize(Vec3f{std::sin(1.0471976f), -std::cos(1.0471976f), 0.0f});
    sun.intensity = 3.0f;
    sunlit.lights.push_back(sun);
    // The shadow of the plate is shifted by tan 60 = 1.732 along +x.
    const std::vector<Probe> sun_probes{probe({2.2f, 0, 0.5f}, {0, 1, 0}),  // shadowed
                                        probe({1.0f, 0, 0.5f}, {0, 1, 0}),  // lit
                                        probe({2.2f, 0, 2.0f}, {0, 1, 0})};  // lit
    const std::vector<ReferenceValue> sun_values = trace(sunlit, Sky{}, sun_probes, settings);
    ASSERT_EQ(sun_values.size(), 3u);
    EXPECT_EQ(sun_values[0].irradiance.x, 0.0f);
    EXPECT_NEAR(sun_values[1].irradiance.x, 1.5, 1e-5);  // 3 cos 60, relative 1e-5
    EXPECT_NEAR(sun_values[2].irradiance.x, 1.5, 1e-5);
}

// ---- the sky ----------------------------------------------------------------------------------

TEST(PathTracer, ConstantSkyOverAnOpenPlaneIsPiL) {
    Scene scene;
    add_rect_y(scene, 0.0f, -5.0f, 5.0f, -5.0f, 5.0f, true,
               add_material(scene, Vec3f(0.7f), Vec3f(0.0f), false));
    const Vec3f sky{1.0f, 2.0f, 3.0f};
    std::vector<Probe> probes;
    for (int i = 0; i < 10; ++i) probes.push_back(probe({0.9f * float(i) - 4.0f, 0, 1}, {0, 1, 0}));
    probes.push_back(probe({0, -1, 0}, {0, 1, 0}));  // under the floor, at its (black) back
    ReferenceSettings settings;
    settings.samples_per_probe = 64;
    const std::vector<ReferenceValue> values = trace(scene, Sky::constant(sky), probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    for (size_t i = 0; i + 1 < probes.size(); ++i)
        for (int c = 0; c < 3; ++c)  // every cosine ray escapes: exact within float rounding
            EXPECT_NEAR(values[i].irradiance[c], kPi * sky[c], 1e-5 * kPi * sky[c]) << i;
    EXPECT_EQ(values.back().irradiance, Vec3f(0.0f));
}

// An 8 x 4 map: random texels in the upper half, bright ones in the lower half, which a floor
// facing up must not see. Exact: each upper pixel's L x integral of cos over it, with
// cos theta sin theta integrating to (sin^2 theta_1 - sin^2 theta_0) / 2.
TEST(PathTracer, SkyMapIsImportanceSampledWithoutBias) {
    const int w = 8, h = 4;
    std::vector<Vec3f> texels(w * h);
    for (int i = 0; i < w * h; ++i)
        texels[size_t(i)] = i < w * h / 2 ? Vec3f(float(4.0 * hash_uniform(1000 + i) *
                                                        hash_uniform(2000 + i)))
                                          : Vec3f(50.0f);
    texels[3] = Vec3f(40.0f);  // one bright texel near the zenith
    const Sky sky = Sky::map(w, h, texels);
    double exact_floor = 0.0;
    for (int v = 0; v < h / 2; ++v)
        for (int u = 0; u < w; ++u) {
            const double t0 = kPi * v / h, t1 = kPi * (v + 1) / h;
            exact_floor += texels[size_t(v * w + u)].x * (2.0 * kPi / w) *
                           (std::pow(std::sin(t1), 2) - std::pow(std::sin(t0), 2)) / 2.0;
        }
    Scene scene;
    add_rect_y(scene, 0.0f, -5.0f, 5.0f, -5.0f, 5.0f, true,
               add_material(scene, Vec3f(0.5f), Vec3f(0.0f), false));
    std::vector<Probe> probes;
    for (int i = 0; i < 100; ++i)
        probes.push_back(probe({float(i % 10) - 4.5f, 0.0f, float(i / 10) - 4.5f}, {0, 1, 0}));
    ReferenceSettings settings;
    settings.samples_per_probe = 256;
    const std::vector<ReferenceValue> values = trace(scene, sky, probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    expect_z_ok(z_stats(values, std::vector<double>(probes.size(), exact_floor), 0),
                "sky map over a floor");

    // The upper hemisphere uniformly L = 2, the lower dark: a floor facing up gets pi L.
    std::vector<Vec3f> half(w * h, Vec3f(0.0f));
    for (int i = 0; i < w * h / 2; ++i) half[size_t(i)] = Vec3f(2.0f);
    const std::vector<ReferenceValue> uniform =
        trace(scene, Sky::map(w, h, half), {probes[0], probes[55]}, settings);
    ASSERT_EQ(uniform.size(), 2u);
    for (const ReferenceValue& v : uniform)  // 4 standard errors
        EXPECT_NEAR(v.irradiance.x, 2.0 * kPi, 4.0 * v.standard_error.x + 1e-5);
}

// No geometry at all, probes facing every way: the map's convention (Sky::direction_of_pixel)
// and its sampling must agree for any normal. Exact by a 32 x 32 midpoint rule inside each
// pixel (uniform in solid angle), whose error is far below the noise.
TEST(PathTracer, SkyMapForAnyNormal) {
    const int w = 8, h = 4;
    std::vector<Vec3f> texels(w * h);
    for (int i = 0; i < w * h; ++i)
        texels[size_t(i)] = Vec3f(float(0.1 + 3.0 * std::pow(hash_uniform(3000 + i), 3.0)));
    const Sky sky = Sky::map(w, h, texels);
    std::vector<Probe> probes;
    std::vector<double> exact;
    const int sub = 32;
    for (int i = 0; i < 60; ++i) {
        const double z = 2.0 * hash_uniform(4000 + 2 * i) - 1.0;
        const double phi = 2 * kPi * hash_uniform(4001 + 2 * i), r = std::sqrt(1 - z * z);
        const Vec3d n{r * std::cos(phi), z, r * std::sin(phi)};
        probes.push_back(Probe{{0.1 * i, 0, 0}, n});
        double sum = 0.0;
        for (int v = 0; v < h; ++v) {
            const double c0 = std::cos(kPi * v / h), c1 = std::cos(kPi * (v + 1) / h);
            for (int u = 0; u < w; ++u) {
                double pixel = 0.0;
                for (int a = 0; a < sub; ++a)
                    for (int b = 0; b < sub; ++b) {
                        const double ct = c0 + (c1 - c0) * (a + 0.5) / sub;
                        const double st = std::sqrt(std::max(0.0, 1 - ct * ct));
                        const double ph = 2 * kPi * (u + (b + 0.5) / sub) / w;
                        const Vec3d dir{st * std::sin(ph), ct, -st * std::cos(ph)};
                        pixel += std::max(0.0, dot(n, dir));
                    }
                const double solid_angle = 2 * kPi / w * (c0 - c1);
                sum += texels[size_t(v * w + u)].x * pixel / (sub * sub) * solid_angle;
            }
        }
        exact.push_back(sum);
    }
    ReferenceSettings settings;
    settings.samples_per_probe = 256;
    const std::vector<ReferenceValue> values = trace(Scene{}, sky, probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    expect_z_ok(z_stats(values, exact, 0), "sky map, any normal, no geometry");
}

// ---- closed boxes -----------------------------------------------------------------------------

// A closed box, every face emitting E = pi Le inward with reflectance rho: H = E / (1 - rho)
// everywhere inside (the furnace).
Scene furnace_box(float rho, Vec3f le) {
    Scene outward;
    outward.materials.push_back(Material{});
    testing::add_box(outward, {{0, 0, 0}, {1, 1, 1}}, 2, 0);
    Scene box;
    const uint32_t m = add_material(box, Vec3f(rho), le, false);
    for (size_t t = 0; t < outward.triangle_count(); ++t)  // re-wound: fronts face inward
        box.add_triangle(outward.p0[t], outward.p2[t], outward.p1[t], m, 0);
    return box;
}

// Probes on the faces (random points, inward normals).
std::vector<Probe> furnace_probes(size_t count) {
    std::vector<Probe> probes;
    for (size_t i = 0; i < count; ++i) {
        const int face = int(i % 6), axis = face / 2;
        Vec3d p{hash_uniform(3 * i), hash_uniform(3 * i + 1), hash_uniform(3 * i + 2)};
        Vec3d n{0, 0, 0};
        p[axis] = face % 2 == 0 ? 0.0 : 1.0;
        n[axis] = face % 2 == 0 ? 1.0 : -1.0;
        probes.push_back(Probe{p, n});
    }
    return probes;
}

TEST(PathTracer, FurnaceBoxGivesEOverOneMinusRho) {
    for (const float rho : {0.5f, 0.9f}) {
        const Vec3f le{1.0f, 0.5f, 0.25f};
        const Scene box = furnace_box(rho, le);
        const std::vector<Probe> probes = furnace_probes(60);
        ReferenceSettings settings;
        settings.samples_per_probe = 256;
        const std::vector<ReferenceValue> values = trace(box, Sky{}, probes, settings);
        ASSERT_EQ(values.size(), probes.size());
        const double exact = kPi * le.x / (1.0 - rho);
        expect_z_ok(z_stats(values, std::vector<double>(probes.size(), exact), 0),
                    "furnace rho " + std::to_string(rho));
    }
}

// Reflectance 0.999: H = 1000 E, reached only by paths of thousands of bounces; a small depth
// cap would fall far short.
TEST(PathTracer, FurnaceAtReflectance0999HasNoDepthCap) {
    const Scene box = furnace_box(0.999f, Vec3f(1.0f));
    const std::vector<Probe> probes = furnace_probes(3);
    ReferenceSettings settings;
    settings.samples_per_probe = 32;
    const std::vector<ReferenceValue> values = trace(box, Sky{}, probes, settings);
    ASSERT_EQ(values.size(), probes.size());
    const double exact = kPi / (1.0 - 0.999f);
    for (const ReferenceValue& v : values) {
        // 4 standard errors, and the error itself under 25%.
        EXPECT_NEAR(v.irradiance.x, exact, 4.0 * v.standard_error.x) << v.standard_error.x;
        EXPECT_LT(v.standard_error.x, 0.25 * exact);
    }
}

// ---- probes that touch another surface ----------------------------------------------------------

TEST(PathTracer, ExcludesProbesTouchingAnotherSurface) {
    Scene scene;
    const uint32_t grey = add_material(scene, Vec3f(0.5f), Vec3f(0.0f), false);
    add_rect_y(scene, 0.0f, -5.0f, 5.0f, -5.0f, 5.0f, true, grey);
    // A closed box standing on the floor (its bottom face coincides with the floor, facing it).
    testing::add_box(scene, {{0, 0, 0}, {1, 1, 1}}, 1, grey);
    // A plate 0.005 m above the floor (the diagonal is ~14 m, so c = 0.014 m covers it) and one
    // 0.5 m above.
    add_rect_y(scene, 0.005f, 2.0f, 3.0f, 2.0f, 3.0f, false, grey);
    add_rect_y(scene, 0.5f, -3.0f, -2.0f, -3.0f, -2.0f, false, grey);
    // A z-fighting twin of part of the floor, facing the same way.
    add_rect_y(scene, 0.0f, -3.0f, -2.0f, 2.0f, 3.0f, true, grey);
    scene.lights.push_back(PunctualLight{});
    scene.lights.back().position = {0.0f, 4.0f, 0.0f};
    const std::vector<Probe> probes{
        probe({0.5f, 0.0f, 0.5f}, {0, 1, 0}),     // under the box: sandwiched
        probe({1.5f, 0.0f, 0.5f}, {0, 1, 0}),     // beside it
        probe({2.5f, 0.0f, 2.5f}, {0, 1, 0}),     // under the low plate: covered
        probe({-2.5f, 0.0f, -2.5f}, {0, 1, 0}),   // under the high plate: fine
        probe({-2.5f, 0.0f, 2.5f}, {0, 1, 0}),    // on the twin floors: fine
        probe({0.5f, 1.0f, 0.5f}, {0, 1, 0}),     // on the box top
        probe({0.5f, -0.001f, 0.5f}, {0, 1, 0}),  // just below the floor: covered
    };
    const std::vector<bool> excluded{true, false, true, false, false, false, true};
    ReferenceSettings settings;
    settings.samples_per_probe = 16;
    Expected<PathTracer> tracer = PathTracer::create(scene, Sky{});
    ASSERT_TRUE(tracer) << tracer.status().to_string();
    Expected<ReferenceResult> result = tracer->trace(probes, settings);
    ASSERT_TRUE(result) << result.status().to_string();
    ASSERT_EQ(result->values.size(), probes.size());
    for (size_t i = 0; i < probes.size(); ++i) {
        EXPECT_EQ(result->values[i].excluded, excluded[i]) << "probe " << i;
        EXPECT_EQ(std::isnan(result->values[i].irradiance.x), bool(excluded[i])) << i;
        EXPECT_EQ(std::isnan(result->values[i].standard_error.z), bool(excluded[i])) << i;
    }
    EXPECT_EQ(result->stats.excluded, 3u);
    EXPECT_EQ(result->stats.paths, 4u * 16u);
    EXPECT_GT(result->values[1].irradiance.x, 0.0f);
    EXPECT_EQ(format_reference_values(std::span(result->values).subspan(0, 1)),
              "nan,nan,nan,nan,nan,nan\n");
}

// ---- determinism, reuse, errors ---------------------------------------------------------------

TEST(PathTracer, SameSeedSameResultForAnyThreadCount) {
    const Scene scene = make_cornell_box();
    // Floor points beside the blocks (millimetres).
    std::vector<Probe> probes;
    for (const Vec3f mm : {Vec3f(450, 0, 100), Vec3f(100, 0, 400), Vec3f(200, 0, 500),
                           Vec3f(500, 0, 520), Vec3f(50, 0, 50), Vec3f(400, 0, 150)})
        probes.push_back(probe(mm * 0.001f, {0, 1, 0}));
    Expected<PathTracer> tracer = PathTracer::create(scene, Sky{});
    ASSERT_TRUE(tracer) << tracer.status().to_string();
    ReferenceSettings settings;
    settings.samples_per_probe = 200;  // not a multiple of the block size
    auto run = [&](unsigned threads, uint64_t seed, std::span<const Probe> which) {
        settings.threads = threads;
        settings.seed = seed;
        Expected<ReferenceResult> r = tracer->trace(which, settings);
        EXPECT_TRUE(r) << r.status().to_string();
        return r ? r->values : std::vector<ReferenceValue>{};
    };
    const std::vector<ReferenceValue> one = run(1, 7, probes);
    const std::vector<ReferenceValue> two = run(2, 7, probes);
    const std::vector<ReferenceValue> again = run(0, 7, probes);
    const std::vector<ReferenceValue> other = run(2, 8, probes);
    std::vector<Probe> changed = probes;  // the others moved: probe 3 keeps its stream
    changed[0] = probe({0.3f, 0.0f, 0.3f}, {0, 1, 0});
    changed.pop_back();
    const std::vector<ReferenceValue> alone = run(2, 7, changed);
    ASSERT_EQ(one.size(), probes.size());
    ASSERT_EQ(two.size(), probes.size());
    ASSERT_EQ(alone.size(), probes.size() - 1);
    EXPECT_EQ(format_reference_values(one), format_reference_values(two));
    EXPECT_EQ(format_reference_values(one), format_reference_values(again));
    EXPECT_EQ(format_reference_values(std::span(alone).subspan(3, 1)),
              format_reference_values(std::span(one).subspan(3, 1)))
        << "a probe's result depends on the other probes";
    int differ = 0;
    for (size_t i = 0; i < probes.size(); ++i) {
        differ += one[i].irradiance != other[i].irradiance;
        EXPECT_GT(one[i].irradiance.x, 0.0f);
        // Seeds 7 and 8 agree within 5 combined standard errors.
        const float se = std::hypot(one[i].standard_error.x, other[i].standard_error.x);
        EXPECT_NEAR(one[i].irradiance.x, other[i].irradiance.x, 5.0f * se);
    }
    EXPECT_EQ(differ, int(probes.size())) << "another seed gave the same numbers";
}

TEST(PathTracer, BadSettingsProbesScenesAndCancellation) {
    ReferenceSettings bad;
    bad.samples_per_probe = 1;
    EXPECT_EQ(bad.validate().code(), StatusCode::kInvalidInput);
    bad = {};
    bad.roulette_threshold = 0.0f;
    EXPECT_EQ(bad.validate().code(), StatusCode::kInvalidInput);
    bad = {};
    bad.contact_distance = -1.0f;
    EXPECT_EQ(bad.validate().code(), StatusCode::kInvalidInput);
    bad = {};
    bad.scene_epsilon = std::nanf("");
    EXPECT_EQ(bad.validate().code(), StatusCode::kInvalidInput);
    EXPECT_TRUE(ReferenceSettings{}.validate().is_ok());

    Scene scene = make_cornell_box();
    Expected<PathTracer> tracer = PathTracer::create(scene, Sky{});
    ASSERT_TRUE(tracer) << tracer.status().to_string();
    const std::vector<Probe> no_normal{Probe{{0, 0, 0}, {0, 0, 0}}};
    Expected<ReferenceResult> r = tracer->trace(no_normal, ReferenceSettings{});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(r.status().message().find("probe 0"), std::string::npos) << r.status().message();
    EXPECT_TRUE(tracer->trace({}, ReferenceSettings{})) << "no probes is no work, not an error";

    Progress progress;
    progress.cancel();
    const std::vector<Probe> probes{probe(scene.bounds().center(), {0, 1, 0})};
    r = tracer->trace(probes, ReferenceSettings{}, &progress);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status().code(), StatusCode::kCancelled);

    scene.materials[0].reflectance = Vec3f(1.5f);
    Expected<PathTracer> brighter = PathTracer::create(scene, Sky{});
    ASSERT_FALSE(brighter);
    EXPECT_EQ(brighter.status().code(), StatusCode::kInvalidInput);
}

TEST(PathTracer, ReportsProgressToTheEnd) {
    const Scene scene = make_cornell_box();
    Expected<PathTracer> tracer = PathTracer::create(scene, Sky{});
    ASSERT_TRUE(tracer) << tracer.status().to_string();
    double last = -1.0;
    bool monotone = true;
    Progress progress([&](std::string_view stage, double fraction) {
        EXPECT_EQ(stage, "reference");
        monotone &= fraction >= last;
        last = fraction;
    });
    ReferenceSettings settings;
    settings.samples_per_probe = 256;
    settings.threads = 1;  // one reporting thread, so the order is the order of the calls
    const std::vector<Probe> probes(4, probe({0.45f, 0.0f, 0.1f}, {0, 1, 0}));
    Expected<ReferenceResult> r = tracer->trace(probes, settings, &progress);
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_TRUE(monotone);
    EXPECT_EQ(last, 1.0);
    EXPECT_EQ(r->stats.paths, 4u * 256u);
    EXPECT_GT(r->stats.rays, r->stats.paths);
}

}  // namespace
}  // namespace clusterbake
