// Stiff scenes whose answer is not uniform, solved by the radiosity solver and compared at probe
// points with the path tracer (path_tracer.h).
//
// Why these and not only furnaces: in a closed furnace (every face emitting alike) an enclosed
// leaf's gather is rescaled to coverage 1 (radiosity.h, "Energy normalisation"), so B = E /
// (1 - rho) comes out whatever the form factors; those tests (Radiosity.Furnace-
// ConvergesToTheClosedForm, Stability.ClosedSphereFurnaceConvergesToTheClosedForm) check
// convergence, not transport. Here one face of a closed box emits: the rescale fixes each
// leaf's total coverage but not how it is shared between the lamp and the other walls, and the
// inter-reflection amplifies a wrong share by up to 1 / (1 - rho). And an open box under a
// constant sky has no enclosed leaf at all, so its form factors are not rescaled: an error in
// them is an error in the answer. Each case is solved with the default settings, gathered at
// its probes (final_gather.h) and held to a relative tolerance at every probe and for the mean
// over the probes; the tolerances, the measured errors, the reference's paths and standard
// errors, and the experiment that shows a 10% form-factor error fails them, are stated below.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "clusterbake/final_gather.h"
#include "clusterbake/path_tracer.h"
#include "clusterbake/probes.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/scene_generators.h"
#include "clusterbake/sky.h"
#include "solved_scene.h"

namespace clusterbake {
namespace {

constexpr int kCells = 4;  // quads per box edge: 2 * kCells^2 triangles per face

// The inside of the unit cube, every face of reflectance rho facing inwards, faces in the order
// of make_furnace_box: z = 0, z = 1, x = 0, x = 1, y = 0, y = 1.
constexpr uint32_t kTrianglesPerFace = 2 * kCells * kCells;

// The closed box with only its z = 0 face emitting (Le = 1), that face reflecting rho too.
Scene closed_box_lit_by_one_face(float rho) {
    Scene scene = make_furnace_box(kCells, rho, Vec3f(0.0f));
    Material lamp = scene.materials[0];
    lamp.name = "lamp";
    lamp.emission = Vec3f(1.0f);
    scene.materials.push_back(lamp);
    for (uint32_t t = 0; t < kTrianglesPerFace; ++t) scene.material[t] = 1;
    return scene;
}

// The same box, no emitter, without its y = 1 face: open to the sky above.
Scene open_box(float rho) {
    const Scene closed = make_furnace_box(kCells, rho, Vec3f(0.0f));
    Scene scene;
    scene.materials = closed.materials;
    scene.objects = closed.objects;
    const uint32_t kept = uint32_t(closed.triangle_count()) - kTrianglesPerFace;
    for (uint32_t t = 0; t < kept; ++t)
        scene.add_triangle(closed.p0[t], closed.p1[t], closed.p2[t], closed.material[t], 0,
                           {3 * t, 3 * t + 1, 3 * t + 2});
    scene.objects[0].triangle_count = kept;
    return scene;
}

// Probes on one face of the cube, facing in: the face's centre and a point 5 cm from two of its
// edges, and with all_four also a point off-centre and one 5 cm from an edge. The face lies in
// the plane where coordinate `axis` is 0 or 1 (at_one).
void add_face_probes(std::vector<Probe>& probes, int axis, bool at_one, bool all_four) {
    const double uv[4][2] = {{0.5, 0.5}, {0.05, 0.05}, {0.3, 0.7}, {0.5, 0.05}};
    for (int k = 0; k < (all_four ? 4 : 2); ++k) {
        Vec3d x{}, n{};
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;
        x[axis] = at_one ? 1.0 : 0.0;
        x[u] = uv[k][0];
        x[v] = uv[k][1];
        n[axis] = at_one ? -1.0 : 1.0;
        probes.push_back({x, n});
    }
}

struct Comparison {
    double worst = 0.0;        // largest |relative error| over the probes
    double mean = 0.0;         // mean relative error (signed)
    double worst_noise = 0.0;  // largest relative standard error of the reference
};

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Solves `scene` with the default settings (and the sky), gathers at each probe
// (final_gather.h), and compares with the path tracer at `samples` paths per probe. Prints every
// probe and the summary; `label` names the case.
Comparison compare_with_path_tracer(const Scene& scene, const Sky& sky,
                                    const std::vector<Probe>& probes, int samples,
                                    const char* label) {
    Comparison c;
    const auto solve_start = std::chrono::steady_clock::now();
    RadiositySettings settings;
    settings.sky = &sky;
    Expected<std::unique_ptr<testing::SolvedScene>> solved =
        testing::solve_with_visibility(scene, settings);
    EXPECT_TRUE(solved) << solved.status().to_string();
    if (!solved) return c;
    const testing::SolvedScene& s = **solved;
    const FinalGather gather(s.scene, *s.solution, s.visibility.get(), &sky);
    const ProbeResults ours = evaluate_probes(s.scene, s.tree, *s.solution, probes, &gather);
    const double solve_seconds = seconds_since(solve_start);

    const auto reference_start = std::chrono::steady_clock::now();
    ReferenceSettings reference_settings;
    reference_settings.samples_per_probe = samples;
    Expected<std::vector<ReferenceValue>> reference =
        trace_reference(scene, sky, probes, reference_settings);
    EXPECT_TRUE(reference) << reference.status().to_string();
    if (!reference) return c;
    const double reference_seconds = seconds_since(reference_start);

    for (size_t i = 0; i < probes.size(); ++i) {
        const ReferenceValue& r = (*reference)[i];
        EXPECT_FALSE(r.excluded) << label << " probe " << i;
        const double h = ours.irradiance[i].x, ref = r.irradiance.x;
        EXPECT_TRUE(std::isfinite(h) && h >= 0.0) << label << " probe " << i;
        const double e = (h - ref) / ref;
        std::printf("    probe (%.2f %.2f %.2f): H %.5g, reference %.5g (standard error %.4f), "
                    "%+.4f\n",
                    probes[i].position.x, probes[i].position.y, probes[i].position.z, h, ref,
                    r.standard_error.x / ref, e);
        c.worst = std::max(c.worst, std::fabs(e));
        c.mean += e / double(probes.size());
        c.worst_noise = std::max(c.worst_noise, double(r.standard_error.x) / ref);
    }
    std::printf("  %s: relative error worst %.4f, mean %+.4f; reference standard error at most "
                "%.4f (%d paths per probe); %zu links, %zu elements, %zu sweeps; solve and "
                "gather %.2f s, reference %.2f s\n",
                label, c.worst, c.mean, c.worst_noise, samples, s.solution->stats.links,
                s.solution->stats.elements, s.solution->stats.sweeps, solve_seconds,
                reference_seconds);
    return c;
}

// Two probes (the centre, and 5 cm from a corner) or all four per face, on the lamp face, the
// face opposite it and two side faces (the other two sides mirror these).
std::vector<Probe> closed_box_probes(bool all_four) {
    std::vector<Probe> probes;
    add_face_probes(probes, 2, false, all_four);  // z = 0, the lamp
    add_face_probes(probes, 2, true, all_four);   // z = 1, opposite
    add_face_probes(probes, 0, false, all_four);  // x = 0, a side
    add_face_probes(probes, 1, true, all_four);   // y = 1, a side
    return probes;
}

// The tolerances of every closed box below, as relative errors at the probes: 1.5% at each,
// 0.5% for their mean. Why they have teeth (measured once, with these probes and paths, by a
// solve whose shadow rays from and to the lamp face were dropped at random 10% of the time, so
// that every surface link to or from the lamp was 10% weak before the energy normalisation
// rescaled what it could): the mean fell to -2.0%, -2.1% and -2.6% at rho 0.9, 0.99 and 0.999,
// the worst probe to 3.0%, 2.8% and 3.1%. (Form factors all off alike would not show here: an
// enclosed leaf's gather is rescaled to coverage 1.)
constexpr double kClosedWorst = 0.015, kClosedMean = 0.005;

void check_closed_box(float rho, bool all_probes, int samples) {
#ifdef CLUSTERBAKE_SANITIZED
    // Accuracy tests (a solve of a million links and a deep path-traced reference each); the
    // sanitizers check the same solver and tracer on the smaller cases of other tests.
    GTEST_SKIP() << "accuracy test, skipped in sanitizer builds";
#endif
    char label[64];
    std::snprintf(label, sizeof label, "closed box, rho %g", rho);
    const Comparison c = compare_with_path_tracer(closed_box_lit_by_one_face(rho), Sky{},
                                                  closed_box_probes(all_probes), samples, label);
    EXPECT_LT(c.worst, kClosedWorst) << label;
    EXPECT_LT(std::fabs(c.mean), kClosedMean) << label;
}

TEST(StiffReference, ClosedBoxLitByOneFaceAtReflectance09) {
    // Measured: worst 0.61%, mean -0.01%; the reference's standard error at most 0.35% (8192
    // paths per probe, 16 probes).
    check_closed_box(0.9f, true, 8192);
}

TEST(StiffReference, ClosedBoxLitByOneFaceAtReflectance099) {
    // Measured: worst 0.55%, mean +0.13%; the reference's standard error at most 0.31% (1024
    // paths per probe, 16 probes).
    check_closed_box(0.99f, true, 1024);
}

TEST(StiffReference, ClosedBoxLitByOneFaceAtReflectance0999) {
    // Each path bounces about 3,000 times before Russian roulette can end it (the default
    // threshold: 0.999^3000 = 0.05), so fewer probes and paths. The solved H varies by 0.3%
    // over the box here, so the mean is what this case mostly checks. Measured: worst 0.58%,
    // mean +0.04%; the reference's standard error at most 0.38% (256 paths per probe, 8
    // probes).
    check_closed_box(0.999f, false, 256);
}

// The floor and two walls of the open box.
std::vector<Probe> open_box_probes() {
    std::vector<Probe> probes;
    add_face_probes(probes, 1, false, true);  // y = 0, the floor
    add_face_probes(probes, 0, false, true);  // x = 0, a wall
    add_face_probes(probes, 2, true, true);   // z = 1, a wall
    return probes;
}

// The tolerances of the open boxes: 6% at each probe, 3% for their mean. Both solves are too
// bright 5 cm from a corner (measured +4.0% and +4.5%; the leaves at a room's edge are solved
// too bright, final_gather.h, near_radii, says why) and a little too bright on average (+0.9%
// and +1.6%), which the closed boxes are not. Both shrink with eps, so they are the
// discretisation's: at rho 0.99, eps 0.01, 0.002 (the default) and 0.0005 measured mean +2.2%,
// +1.6%, +0.6%, worst 6.2%, 4.5%, 2.3% (at min_area_fraction 1e-4 instead of 1e-5: +1.7%,
// +1.4%, +0.4%, worst 5.3%, 3.7%, 1.6%).
// Why the tolerances have teeth (measured once, with these probes and paths, by solving with
// every reflectance scaled by s and handing the final gather B / s, which is the solve with
// every form factor scaled by s, as the sky's direct light has no form factor): s = 0.9 moved
// the mean to -17% (rho 0.9) and -25% (rho 0.99), the worst probe to 22% and 31%; s = 1.1 (rho
// 0.9) moved the mean to +34%.
constexpr double kOpenWorst = 0.06, kOpenMean = 0.03;

void check_open_box(float rho, int samples) {
#ifdef CLUSTERBAKE_SANITIZED
    GTEST_SKIP() << "accuracy test, skipped in sanitizer builds";
#endif
    char label[64];
    std::snprintf(label, sizeof label, "open box, rho %g", rho);
    const Sky sky = Sky::constant(Vec3f(1.0f));
    const Comparison c =
        compare_with_path_tracer(open_box(rho), sky, open_box_probes(), samples, label);
    EXPECT_LT(c.worst, kOpenWorst) << label;
    EXPECT_LT(std::fabs(c.mean), kOpenMean) << label;
}

TEST(StiffReference, OpenBoxUnderASkyAtReflectance09) {
    // Measured: worst 4.0%, mean +0.9%; the reference's standard error at most 0.16% (65536
    // paths per probe, 12 probes).
    check_open_box(0.9f, 65536);
}

TEST(StiffReference, OpenBoxUnderASkyAtReflectance099) {
    // Measured: worst 4.5%, mean +1.6%; the reference's standard error at most 0.02% (65536
    // paths per probe, 12 probes).
    check_open_box(0.99f, 65536);
}

}  // namespace
}  // namespace clusterbake
