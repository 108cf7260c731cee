#include "clusterbake/radiosity.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <cstdio>
#include <string_view>
#include <vector>

#include "clusterbake/cluster_build.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/form_factor.h"
#include "clusterbake/sampling.h"
#include "clusterbake/scene_generators.h"
#include "test_scenes.h"

namespace clusterbake {
namespace {

constexpr double kPi = 3.14159265358979323846;

using testing::add_grid;

// The inside of a unit cube, every face facing inwards, all of one material (the z = 0 face's
// 2 * cells^2 triangles first).
Scene closed_box(int cells, float reflectance, float radiance) {
    return make_furnace_box(cells, reflectance, Vec3f(radiance));
}

Expected<RadiositySolution> solve(const Scene& scene, ClusterTree& tree,
                                  const RadiositySettings& settings = {}) {
    Expected<ClusterTree> built = build_cluster_tree(scene);
    if (!built) return built.status();
    tree = std::move(*built);
    return solve_radiosity(scene, tree, settings);
}

// The same with Embree shadow rays (which also find the enclosed elements that the energy
// normalisation needs).
Expected<RadiositySolution> solve_with_rays(const Scene& scene, ClusterTree& tree,
                                            RadiositySettings settings = {}) {
    Expected<std::unique_ptr<EmbreeVisibility>> visibility = EmbreeVisibility::create(scene);
    if (!visibility) return visibility.status();
    settings.visibility = visibility->get();
    return solve(scene, tree, settings);
}

TEST(Radiosity, FurnaceConvergesToTheClosedForm) {
    // Closed box, every face emitting E = pi Le with reflectance rho: B = E / (1 - rho), within
    // 1% in at most 100 sweeps (plain Gauss-Seidel would need about 7,000 at rho = 0.999).
    // A convergence test, not one of transport: every leaf here is enclosed, so its gather is
    // rescaled to coverage 1 (radiosity.h, "Energy normalisation") and the closed form comes out
    // whatever the form factors. stiff_reference_test.cpp checks transport in stiff boxes.
    for (float rho : {0.5f, 0.9f, 0.99f, 0.999f, 0.9999f}) {
        const Scene scene = closed_box(2, rho, 1.0f);
        ClusterTree tree;
        RadiositySettings settings;
        // The default stopping tolerance (the change and the ambient term's estimate of the
        // light still under way both below 1e-4 of the largest B), and room beyond 100
        // sweeps, so that the sweep bound below is a real check.
        settings.max_sweeps = 1000;
        settings.min_area_fraction = 1e-3;  // the closed form needs no fine elements
        Expected<RadiositySolution> solution = solve_with_rays(scene, tree, settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        const double expected = kPi / (1.0 - rho);
        double worst = 0.0;
        for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
            const Vec3f b = solution->triangle_radiosity(t);
            worst = std::max(worst, std::fabs(b.x - expected) / expected);
            ASSERT_TRUE(std::isfinite(b.x) && b.x >= 0.0f);
        }
        std::printf("  rho %.4f: worst relative error %.2e, %zu links, %zu elements, %zu sweeps\n",
                    rho, worst, solution->stats.links, solution->stats.elements,
                    solution->stats.sweeps);
        // Tolerance: the furnace bound is 1%; at rho = 0.999 the solver issue asks for
        // 1e-3 in at most 100 sweeps, which holds at every rho here (measured at 0.9999:
        // 5.6e-4 in 36 sweeps).
        EXPECT_LT(worst, 1e-3) << "rho " << rho;
        EXPECT_LE(solution->stats.sweeps, 100u) << "rho " << rho;
    }
}

TEST(Radiosity, ClosedSceneConservesEnergy) {
    // One emitting face in a closed box: at steady state the power absorbed equals the power
    // emitted, sum A (1 - rho) H = sum A E, however often light bounces. Checked for one
    // bounce (black walls) and for grey walls up to rho = 0.9, at the default eps.
    for (float rho : {0.0f, 0.6f, 0.9f}) {
        Scene scene = closed_box(4, rho, 0.0f);
        Material lamp;
        lamp.name = "lamp";
        lamp.reflectance = Vec3f(0.0f);
        lamp.emission = Vec3f(2.0f);
        scene.materials.push_back(lamp);
        for (size_t t = 0; t < 32; ++t) scene.material[t] = 1;  // the z = 0 face
        ClusterTree tree;
        RadiositySettings settings;
        settings.min_area_fraction = 1e-4;  // enough for the balance; keeps the test fast
        Expected<RadiositySolution> solution = solve_with_rays(scene, tree, settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        double emitted = 0.0, absorbed = 0.0;
        for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
            const Material& m = scene.materials[scene.material[t]];
            emitted += scene.area[t] * kPi * m.emission.x;
            absorbed +=
                scene.area[t] * (1.0 - m.reflectance.x) * solution->triangle_irradiance(t).x;
        }
        std::printf("  rho %.1f: absorbed / emitted %.5f, %zu links, %zu elements, %zu sweeps, "
                    "normalisation %.4f..%.4f\n",
                    rho, absorbed / emitted, solution->stats.links, solution->stats.elements,
                    solution->stats.sweeps, solution->stats.normalisation_min,
                    solution->stats.normalisation_max);
        // Tolerance: 0.5%, the energy-balance bound, black walls included. Measured
        // 1.0014, 0.9991 and 0.9993 at rho 0, 0.6 and 0.9. (Black walls were held to 1% while
        // an earlier energy normalisation measured 0.9938 to 0.9948 here.)
        EXPECT_NEAR(absorbed / emitted, 1.0, 0.005) << "rho " << rho;
    }
}

using testing::floor_under_emitter;

// The exact irradiance averaged over surface element e of `el`, from `exact(x)` at the 48
// points of the sampling pattern (a smooth field: the quadrature error is far below 1e-4).
template <typename Exact>
double element_average(const ElementHierarchy& el, uint32_t e, Exact&& exact) {
    static const std::vector<TriangleSample> pattern = triangle_samples(48);
    const auto& c = el.corners(e);
    const Triangle t{c[0], c[1], c[2]};
    double sum = 0.0;
    for (const TriangleSample& w : pattern) sum += w.weight * exact(t.point(w.w0, w.w1, w.w2));
    return sum;
}

// The largest relative error of the floor's leaf elements (material 0, facing up) within
// `radius` of the origin against the exact element averages.
template <typename Exact>
double worst_floor_error(const RadiositySolution& solution, float radius, Exact&& exact,
                         int& found) {
    const ElementHierarchy& el = solution.elements;
    double worst = 0.0;
    found = 0;
    for (uint32_t e = 0; e < el.size(); ++e) {
        if (!el.is_surface(e) || el.child_count(e) != 0 || el.material(e) != 0) continue;
        if (el.normal(e).y < 0.5f) continue;
        const Vec3f p = el.centroid(e);
        if (std::fabs(p.x) > radius || std::fabs(p.z) > radius || p.y > 0.01f) continue;
        const double expected = element_average(el, e, exact);
        worst = std::max(worst, std::fabs(solution.irradiance[e].x - expected) / expected);
        ++found;
    }
    return worst;
}

TEST(Radiosity, SquareEmitterOverAPlane) {
    // A unit square emitter (Le = 1) facing down at height 1 over a black plane: the irradiance
    // at x is E * F(x -> square), the closed-form point-to-polygon form factor, and each
    // element's value must match its average over the element, with either oracle.
    const Scene scene = floor_under_emitter(16, false);
    const Vec3f square[4] = {{-0.5f, 1, -0.5f}, {0.5f, 1, -0.5f}, {0.5f, 1, 0.5f}, {-0.5f, 1, 0.5f}};
    auto exact = [&](Vec3f x) {
        return kPi * point_to_polygon_form_factor(x, {0, 1, 0}, square);
    };
    for (auto oracle : {RadiositySettings::Oracle::kError, RadiositySettings::Oracle::kBf}) {
        ClusterTree tree;
        RadiositySettings settings;
        settings.eps = 1e-3;
        settings.oracle = oracle;
        Expected<RadiositySolution> solution = solve(scene, tree, settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        int found = 0;
        const double worst = worst_floor_error(*solution, 1.0f, exact, found);
        ASSERT_GT(found, 0);
        // Tolerance: 2% with the error-driven oracle at eps 1e-3. BF refinement splits the
        // larger side, the emitter, until each piece carries little, and never looks at how the
        // light varies over a receiver, whose value is then a 4-point average: 10% measured at
        // the edge of the lit area, so BF is held to 12% (the gap is the paper's point).
        const double tolerance = oracle == RadiositySettings::Oracle::kError ? 0.02 : 0.12;
        EXPECT_LT(worst, tolerance) << "oracle " << int(oracle) << ", " << found << " elements";
    }
}

// A black open floor (4 x 4 m, facing up) and nothing else but `light`.
Scene open_floor(int cells) {
    Scene scene;
    Material black;
    black.reflectance = Vec3f(0.0f);
    scene.materials = {black};
    scene.objects.resize(1);
    add_grid(scene, {-2, 0, -2}, {0, 0, 4}, {4, 0, 0}, cells, 0, 0);
    return scene;
}

TEST(Radiosity, PointLightOverAPlane) {
    // A point light of intensity I at height 1: H = I cos / d^2 = I h / d^3 on the floor.
    Scene scene = open_floor(8);
    PunctualLight light;
    light.type = LightType::kPoint;
    light.intensity = 3.0f;
    light.position = {0.1f, 1.0f, -0.2f};
    scene.lights.push_back(light);
    auto exact = [&](Vec3f x) {
        const Vec3f d = light.position - x;
        const double d2 = dot(d, d);
        return 3.0 * d.y / (d2 * std::sqrt(d2));
    };
    ClusterTree tree;
    Expected<RadiositySolution> solution = solve_with_rays(scene, tree);
    ASSERT_TRUE(solution) << solution.status().to_string();
    int found = 0;
    const double worst = worst_floor_error(*solution, 0.5f, exact, found);
    ASSERT_GT(found, 0);
    std::printf("  worst relative error %.2e over %d floor elements\n", worst, found);
    // Tolerance: 2%: the light is averaged at 4 points per element, and elements are split
    // where it varies by more than the threshold; here B = 0 (a black floor), so the threshold
    // falls back on the irradiance itself through the minimum receiver weight. Measured 4.1e-5
    // over the 2048 elements there (about 3 cm across).
    EXPECT_LT(worst, 0.02) << found << " elements";
    EXPECT_GT(solution->stats.direct_rays, 0u);
}

TEST(Radiosity, ConstantSkyOverAnOpenPlaneAndUnderARoof) {
    // An open floor under a constant sky L sees H = pi L everywhere. A closed box's floor sees
    // none of it: the sky is sampled with visibility.
    Scene scene = open_floor(4);
    const Sky sky = Sky::constant(Vec3f(2.0f));
    RadiositySettings settings;
    settings.sky = &sky;
    ClusterTree tree;
    Expected<RadiositySolution> solution = solve_with_rays(scene, tree, settings);
    ASSERT_TRUE(solution) << solution.status().to_string();
    for (uint32_t t = 0; t < scene.triangle_count(); ++t)
        // Tolerance: 1e-5 relative (every escape ray escapes; only rounding remains).
        EXPECT_NEAR(solution->triangle_irradiance(t).x, 2.0 * kPi, 2.0 * kPi * 1e-5);

    const Scene box = closed_box(2, 0.5f, 0.0f);
    ClusterTree box_tree;
    Expected<RadiositySolution> dark = solve_with_rays(box, box_tree, settings);
    ASSERT_TRUE(dark) << dark.status().to_string();
    for (uint32_t t = 0; t < box.triangle_count(); ++t)
        EXPECT_EQ(dark->triangle_irradiance(t).x, 0.0f) << "the sky leaked into a closed box";
}

TEST(Radiosity, MaxSecondsCutsRefinementShortButStillSolves) {
    const Scene scene = make_architectural_scene(10'000, 1);
    Expected<std::unique_ptr<EmbreeVisibility>> visibility = EmbreeVisibility::create(scene);
    ASSERT_TRUE(visibility);
    ClusterTree tree;
    RadiositySettings settings;
    settings.visibility = visibility->get();
    settings.max_seconds = 1e-3;
    Expected<RadiositySolution> solution = solve(scene, tree, settings);
    ASSERT_TRUE(solution) << solution.status().to_string();
    EXPECT_TRUE(solution->stats.cut_short);
    EXPECT_GT(solution->stats.sweeps, 0u);
    EXPECT_GT(solution->stats.error_estimate, 0.0);
    double lit = 0.0;
    for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
        const Vec3f h = solution->triangle_irradiance(t);
        ASSERT_TRUE(std::isfinite(h.x) && h.x >= 0.0f) << "triangle " << t << ": " << h.x << ", sweeps " << solution->stats.sweeps << ", final change " << solution->stats.final_change;
        lit += h.x;
    }
    EXPECT_GT(lit, 0.0) << "a cut-short bake must still carry light";
}

TEST(Radiosity, ShadowRaysBlockTheLight) {
    for (bool blocker : {false, true}) {
        const Scene scene = floor_under_emitter(8, blocker);
        Expected<std::unique_ptr<EmbreeVisibility>> visibility = EmbreeVisibility::create(scene);
        ASSERT_TRUE(visibility) << visibility.status().to_string();
        ClusterTree tree;
        RadiositySettings settings;
        settings.visibility = visibility->get();
        Expected<RadiositySolution> solution = solve(scene, tree, settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        EXPECT_GT(solution->stats.shadow_rays, 0u);
        // The floor triangles under the middle of the blocker.
        double under = 0.0;
        int count = 0;
        for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
            if (scene.material[t] != 0 || scene.normal[t].y < 0.5f || scene.p0[t].y > 0.1f) continue;
            const Vec3f c = (scene.p0[t] + scene.p1[t] + scene.p2[t]) * (1.0f / 3.0f);
            if (std::fabs(c.x) > 0.5f || std::fabs(c.z) > 0.5f) continue;
            under += solution->triangle_irradiance(t).x;
            ++count;
        }
        ASSERT_GT(count, 0);
        under /= count;
        if (blocker) {
            // Fully hidden from the emitter: exactly dark (tolerance 1e-6 W/m^2).
            EXPECT_LT(under, 1e-6);
        } else {
            // Directly below a unit-radiance emitter at distance ~1: clearly lit.
            EXPECT_GT(under, 0.5);
        }
    }
}

TEST(Radiosity, StaysPhysicalOnAFurnishedBuilding) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "45 s under the sanitizers; the smaller solves here run the same code, this one in release";
#endif
    // Every B satisfies B <= E_max / (1 - rho_max) (each bounce keeps at most rho of the light),
    // and so does every H. Near cluster links kept at the first refinement, before their
    // senders were lit, once made this scene (and only it among the sizes tried) diverge to
    // infinity; the near-link rule in radiosity.cpp keeps it bounded.
    const Scene scene = make_architectural_scene(3'000, 1);
    Expected<std::unique_ptr<EmbreeVisibility>> visibility = EmbreeVisibility::create(scene);
    ASSERT_TRUE(visibility);
    ClusterTree tree;
    RadiositySettings settings;
    settings.eps = 0.2;  // coarse on purpose: the coarser, the more cluster links
    settings.visibility = visibility->get();
    Expected<RadiositySolution> solution = solve(scene, tree, settings);
    ASSERT_TRUE(solution) << solution.status().to_string();
    float e_max = 0.0f, rho_max = 0.0f;
    for (const Material& m : scene.materials) {
        e_max = std::max(e_max, float(kPi) * max_component(m.emission));
        rho_max = std::max(rho_max, max_component(m.reflectance));
    }
    const float bound = e_max / (1.0f - rho_max);
    for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
        const Vec3f b = solution->triangle_radiosity(t), h = solution->triangle_irradiance(t);
        for (int c = 0; c < 3; ++c) {
            ASSERT_TRUE(std::isfinite(b[c]) && std::isfinite(h[c])) << "triangle " << t;
            ASSERT_GE(h[c], 0.0f) << "triangle " << t;
            // Tolerance: 0.1% above the bound for float rounding.
            ASSERT_LE(b[c], bound * 1.001f) << "triangle " << t;
            ASSERT_LE(h[c], bound * 1.001f) << "triangle " << t;
        }
    }
}

TEST(Radiosity, CancellationStopsTheSolve) {
    const Scene scene = closed_box(2, 0.5f, 1.0f);
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree);
    Progress progress;
    progress.cancel();
    Expected<RadiositySolution> solution = solve_radiosity(scene, *tree, {}, &progress);
    ASSERT_FALSE(solution);
    EXPECT_EQ(solution.status().code(), StatusCode::kCancelled);
}

TEST(Radiosity, RefinementReportsProgressWithinARound) {
    // A round's link levels each move the "refine" fraction on, so that a long first round
    // (minutes on the gas station) does not sit at 0%; fractions never go back.
    const Scene scene = closed_box(4, 0.5f, 1.0f);
    std::vector<double> fractions;
    Progress progress([&](std::string_view stage, double fraction) {
        if (stage == "refine") fractions.push_back(fraction);
    });
    RadiositySettings settings;
    settings.eps = 0.05;
    Expected<ClusterTree> built = build_cluster_tree(scene);
    ASSERT_TRUE(built);
    Expected<RadiositySolution> solution = solve_radiosity(scene, *built, settings, &progress);
    ASSERT_TRUE(solution) << solution.status().to_string();
    ASSERT_FALSE(fractions.empty());
    EXPECT_TRUE(std::is_sorted(fractions.begin(), fractions.end()));
    const double first_round_end = 1.0 / settings.max_refine_rounds;
    const size_t within_first = size_t(std::count_if(
        fractions.begin(), fractions.end(),
        [&](double f) { return f > 0.0 && f < first_round_end; }));
    EXPECT_GE(within_first, 3u) << "the first round's levels report no progress";
    EXPECT_LE(fractions.back(), 1.0);
}

TEST(Radiosity, NoLightIsRefusedBeforeAnyWork) {
    const Scene scene = closed_box(1, 0.5f, 0.0f);
    ClusterTree tree;
    Expected<RadiositySolution> solution = solve(scene, tree);
    ASSERT_FALSE(solution);
    EXPECT_EQ(solution.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(solution.status().message().find("no light"), std::string::npos);
}

// ---- the methods the error report compares (RadiositySettings::cluster_transfer, iteration,
// initial_linking)

// A unit-square emitter (Le = 1, facing down) 100 m above a grey unit-square floor: far enough
// that the root's self-link is kept as one cluster-to-cluster link at eps 1.
Scene far_emitter_over_floor() {
    Scene scene;
    Material grey, light;
    grey.reflectance = Vec3f(0.5f);
    light.reflectance = Vec3f(0.0f);
    light.emission = Vec3f(1.0f);
    scene.materials = {grey, light};
    scene.objects.resize(2);
    add_grid(scene, {-0.5f, 0, -0.5f}, {0, 0, 1}, {1, 0, 0}, 1, 0, 0);    // floor, faces +y
    add_grid(scene, {-0.5f, 100, -0.5f}, {1, 0, 0}, {0, 0, 1}, 1, 1, 1);  // emitter, faces -y
    return scene;
}

TEST(RadiosityMethods, IsotropicClustersSendAndReceiveTheMeanCosine) {
    // Straight down, the directional cluster sends B A / pi and each floor triangle takes it
    // with its cosine 1: H = E A / (pi d^2) = 1e-4 (E = pi). The isotropic cluster sends a
    // quarter of that in every direction, and its receiving cluster hands on a quarter again:
    // 1/16. Tolerance 1% (the emitter's and the floor's extent against 100 m).
    const Scene scene = far_emitter_over_floor();
    double h[2] = {0, 0};
    for (int mode = 0; mode < 2; ++mode) {
        ClusterTree tree;
        RadiositySettings settings;
        settings.eps = 1.0;
        settings.max_refine_rounds = 1;
        settings.cluster_transfer = mode == 0 ? RadiositySettings::ClusterTransfer::kDirectional
                                              : RadiositySettings::ClusterTransfer::kIsotropic;
        Expected<RadiositySolution> solution = solve(scene, tree, settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        h[mode] = solution->triangle_irradiance(0).x;
    }
    EXPECT_NEAR(h[0], 1e-4, 1e-6);
    EXPECT_NEAR(h[1] / h[0], 1.0 / 16.0, 1.0 / 1600.0);
}

TEST(RadiosityMethods, JacobiAndGaussSeidelReachTheSameAnswer) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "four solves to 1e-6 (36 s under the sanitizers); the release build compares them";
#endif
    // A lamp in a closed grey box (rho 0.9), solved to a stopping tolerance of 1e-6 with each
    // iteration, with and without the ambient term: all four end at the same B (tolerance
    // 0.2%). Without the ambient term Jacobi, reading only the previous sweep, needs more sweeps
    // than Gauss-Seidel (classically about twice as many); with it, the sweep counts are
    // printed (the term is exact for Jacobi's error mode in a uniform box, measured: fewer).
    Scene scene = closed_box(4, 0.9f, 0.0f);
    Material lamp;
    lamp.reflectance = Vec3f(0.0f);
    lamp.emission = Vec3f(2.0f);
    scene.materials.push_back(lamp);
    for (size_t t = 0; t < 32; ++t) scene.material[t] = 1;  // the z = 0 face
    std::vector<Vec3f> b[4];
    size_t sweeps[4] = {0, 0, 0, 0};
    for (int mode = 0; mode < 4; ++mode) {
        ClusterTree tree;
        RadiositySettings settings;
        settings.eps = 0.05;
        settings.tolerance = 1e-6;
        settings.max_sweeps = 2000;
        settings.iteration = mode % 2 == 0 ? RadiositySettings::Iteration::kGaussSeidel
                                           : RadiositySettings::Iteration::kJacobi;
        settings.ambient_correction = mode >= 2;
        Expected<RadiositySolution> solution = solve_with_rays(scene, tree, settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        EXPECT_LT(solution->stats.final_change, 1e-6) << "mode " << mode;
        sweeps[mode] = solution->stats.sweeps;
        for (uint32_t t = 0; t < scene.triangle_count(); ++t)
            b[mode].push_back(solution->triangle_radiosity(t));
    }
    std::printf("  sweeps: plain Gauss-Seidel %zu, plain Jacobi %zu; with the ambient term "
                "Gauss-Seidel %zu, Jacobi %zu\n", sweeps[0], sweeps[1], sweeps[2], sweeps[3]);
    EXPECT_GT(sweeps[1], sweeps[0]);
    for (int mode = 1; mode < 4; ++mode)
        for (size_t t = 0; t < b[0].size(); ++t)
            EXPECT_NEAR(b[mode][t].x, b[0][t].x, 2e-3 * b[0][t].x) << "mode " << mode << " triangle " << t;
}

TEST(RadiosityMethods, GuidingSolvesStopEarlyAndTheLastOneStillConverges) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "a comparison of two solves of the furnished room (105 s under the "
                    "sanitizers); every other solve takes the guiding tolerance too";
#endif
    // RadiositySettings::guiding_tolerance_per_eps: on the generated furnished room at eps 0.1,
    // the solves between refinement rounds stop at 1e-2 instead of 1e-4, which must save sweeps,
    // while the last solve still ends below the final tolerance, with the room's mean B (area
    // weighted, per material) within 1% of the solve that took every round to 1e-4: measured
    // 0.66% (25 sweeps against 10), and 0.68% with both solved to 1e-6, so the difference is
    // that of their refinements (0.3% more links guided), not of convergence.
    const Scene scene = make_furnished_room(1);
    ClusterTree trees[2];  // each solution refers to its tree
    std::optional<RadiositySolution> solved[2];
    for (int guided = 0; guided < 2; ++guided) {
        RadiositySettings settings;
        settings.eps = 0.1;
        settings.guiding_tolerance_per_eps = guided ? 0.1 : 0.0;
        Expected<RadiositySolution> solution = solve_with_rays(scene, trees[guided], settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        EXPECT_LT(solution->stats.final_change, settings.tolerance) << "guided " << guided;
        EXPECT_GT(solution->stats.refine_rounds, 2u);
        solved[guided] = std::move(*solution);
    }
    std::vector<double> mean[2], area(scene.materials.size(), 0.0);
    for (int k = 0; k < 2; ++k) mean[k].assign(scene.materials.size(), 0.0);
    for (uint32_t t = 0; t < scene.triangle_count(); ++t) {
        area[scene.material[t]] += scene.area[t];
        for (int k = 0; k < 2; ++k)
            mean[k][scene.material[t]] +=
                scene.area[t] * max_component(solved[k]->triangle_radiosity(t));
    }
    double worst = 0.0;
    for (size_t m = 0; m < area.size(); ++m)
        if (mean[0][m] > 0.0) worst = std::max(worst, std::fabs(mean[1][m] / mean[0][m] - 1.0));
    std::printf("  sweeps %zu with every solve to the tolerance, %zu guided; links %zu and %zu; "
                "mean B per material apart by %.2e at most\n",
                solved[0]->stats.sweeps, solved[1]->stats.sweeps, solved[0]->stats.links,
                solved[1]->stats.links, worst);
    EXPECT_LT(solved[1]->stats.sweeps, solved[0]->stats.sweeps);
    EXPECT_LT(worst, 0.01);
}

TEST(RadiosityMethods, QuadraticInitialLinkingMatchesTheClosedFormToo) {
    // The square emitter over a black plane, as above, starting from a link between every pair
    // of input triangles: the same 2% against the exact element averages (with other links:
    // surface links from the start need less refining than cluster links, measured 9248 against
    // 23256). Scenes beyond kMaxQuadraticTriangles are refused.
    const Scene scene = floor_under_emitter(16, false);
    const Vec3f square[4] = {{-0.5f, 1, -0.5f}, {0.5f, 1, -0.5f}, {0.5f, 1, 0.5f}, {-0.5f, 1, 0.5f}};
    auto exact = [&](Vec3f x) {
        return kPi * point_to_polygon_form_factor(x, {0, 1, 0}, square);
    };
    size_t links[2] = {0, 0};
    for (int mode = 0; mode < 2; ++mode) {
        ClusterTree tree;
        RadiositySettings settings;
        settings.eps = 1e-3;
        settings.initial_linking = mode == 0 ? RadiositySettings::InitialLinking::kRootSelfLink
                                             : RadiositySettings::InitialLinking::kQuadratic;
        Expected<RadiositySolution> solution = solve(scene, tree, settings);
        ASSERT_TRUE(solution) << solution.status().to_string();
        int found = 0;
        EXPECT_LT(worst_floor_error(*solution, 1.0f, exact, found), 0.02) << "mode " << mode;
        EXPECT_GT(found, 0);
        links[mode] = solution->stats.links;
    }
    std::printf("  links: root self-link %zu, quadratic %zu\n", links[0], links[1]);
    EXPECT_NE(links[1], links[0]);  // the setting took effect

    const Scene big = make_architectural_scene(5000, 1);
    ASSERT_GT(big.triangle_count(), RadiositySettings::kMaxQuadraticTriangles);
    Expected<ClusterTree> tree = build_cluster_tree(big);
    ASSERT_TRUE(tree);
    RadiositySettings settings;
    settings.initial_linking = RadiositySettings::InitialLinking::kQuadratic;
    Expected<RadiositySolution> refused = solve_radiosity(big, *tree, settings);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidInput);
}

}  // namespace
}  // namespace clusterbake
