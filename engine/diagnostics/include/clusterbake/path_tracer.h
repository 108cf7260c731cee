// The independent Monte Carlo reference (`clusterbake reference`): a path tracer over the same
// imported Scene and Sky as the radiosity solver, giving the irradiance H at probe points with a
// standard error, so the solver can be checked against it (DESIGN.md 8: "error is reported
// against run time: an independent reference"). It shares no code with the solver (radiosity,
// form factors, sampling, element hierarchy, the probes' tree search): only the scene inputs
// (scene.h, sky.h), the Embree wrapper (embree_device.h; the closest-hit and occlusion queries
// and their self-hit filter are its own, in path_tracer.cpp) and the probe file reader.
//
// Radiometry (DESIGN.md 3), the conventions the solver follows too:
//   - Surfaces are Lambertian: a material emits Le (nits, per RGB channel; exitance E = pi Le)
//     and reflects rho (Material::reflectance) of its irradiance. One-sided unless
//     Material::double_sided: the front is the side Scene::normal points to. A path that meets
//     the BACK of a one-sided surface gets no emission and no reflection there (black; the path
//     ends). Every triangle blocks rays, whatever its side. Double-sided surfaces emit and
//     reflect on both sides.
//   - H at a point x with normal n = integral over the hemisphere of n of the incoming radiance
//     L(w) cos(n, w) dw.
//   - KHR_lights_punctual (Scene::lights): intensity in the extension's units, read as our
//     radiometric units. Point and spot: color * intensity is W/sr, H = color * intensity *
//     cos / d^2; directional: color * intensity is W/m^2 on a surface facing the light,
//     H = color * intensity * cos. Point and spot with range > 0 are multiplied by the window
//     clamp(1 - (d / range)^4, 0, 1)^2. Spot: multiplied by t^2, t = clamp((cos a - cos outer) /
//     max(1e-3, cos inner - cos outer), 0, 1), a the angle between PunctualLight::direction
//     (where the light travels) and the direction from the light to the point. Lights are
//     points: nothing hits them; every path vertex samples each of them by a shadow ray.
//   - The sky (sky.h): radiance arriving along every ray that escapes the scene.
//
// Estimator, per path (one "sample" of a probe):
//   - The path starts at the probe, continues by cosine-weighted hemisphere sampling at every
//     vertex (the probe, then each surface hit), and at every vertex estimates direct light by
//     next-event estimation (NEE):
//       emissive triangles: a triangle chosen with probability proportional to its power
//         (area x mean Le), a point uniform in its area; combined with the emission that the
//         cosine-sampled rays hit by multiple importance sampling (power heuristic), so each
//         emitter is counted once;
//       punctual lights: one shadow ray to each light (they are deltas: no MIS);
//       sky: a constant sky only through the cosine-sampled rays that escape (their pdf is
//         already proportional to the integrand); a map is importance-sampled, pixel (u, v)
//         with probability proportional to luminance x its solid angle and uniformly in solid
//         angle inside it, combined with the escaping rays by MIS.
//   - Depth is not capped at a small number, so closed boxes of reflectance 0.999 converge:
//     Russian roulette starts only once the path throughput (max over RGB) falls below
//     roulette_threshold of its value after the first bounce; max_bounces is a hard cap that
//     only guarantees termination.
//   - Random numbers: PCG32, one stream per (seed, probe index, sample index) through a hash
//     (consecutive seeds into PCG32 give correlated streams), and per-probe sums combined in a
//     fixed order (TBB's deterministic reduction), so results are identical for any thread
//     count, and a probe's result depends on the other probes only through its index.
//   - Output per probe: the mean H over N paths and its standard error, the sample standard
//     deviation of the per-path estimates / sqrt(N), per RGB channel.
//
// Ray offsets, so that scenes at 1e-3 m and at 1e5 m, and far from the origin, behave alike:
// every ray leaves a point p offset by e(p) = max(scene_epsilon x scene diagonal, offset_ulps x
// FLT_EPSILON x max |coordinate of p|) along the side normal it leaves from, and hits on the
// triangle it leaves from (and, for shadow rays, on the target triangle) are rejected by an
// Embree filter. Shadow rays to a point y on an emitter end e(y) above it, on the side facing
// the ray; shadow rays to a point light stop e short of it (a lamp mounted on a ceiling shines).
//
// Probes (probe.h: position and normal, e.g. from read_probes_file) are evaluated at the probe
// point itself with the probe normal: a probe placed on a surface gets that surface's H. The
// probe's rays start at x + e(x) n. A probe touching another surface has no single answer and
// is EXCLUDED (ReferenceValue::excluded, NaN values) by this rule, on the segment along n from
// x - e(x) n to x + (e(x) + c) n, c = contact_distance x scene diagonal:
//   - covered: any triangle crosses the segment beyond x + e(x) n (something lies on the probe
//     within c, e.g. a box standing on a floor probe, an overhang closer than c, the probe a
//     little below the surface it was meant for);
//   - sandwiched: within e(x) of x lie both a triangle whose normal faces along n and one whose
//     normal faces against it (the floor under a closed box's bottom face, coincident opposed
//     surfaces). Coincident twins facing the same way (z-fighting duplicates) are not excluded:
//     they give the point one answer. A lone surface facing against n (a probe on the back of a
//     one-sided wall, or on a double-sided surface wound the other way) is not excluded either.
// A scene without triangles excludes nothing.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "clusterbake/embree_device.h"
#include "clusterbake/probe.h"
#include "clusterbake/progress.h"
#include "clusterbake/scene.h"
#include "clusterbake/sky.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

struct ReferenceSettings {
    // Paths per probe. Range [2, 2^30] (two at least, for a standard error). Default 1024.
    int samples_per_probe = 1024;
    // The random streams' seed: same seed, same result (for any thread count). Default 1.
    uint64_t seed = 1;
    // Worker threads for tracing (0 = all hardware threads). Range [0, 4096].
    unsigned threads = 0;
    // Ray offsets, see the header comment. scene_epsilon in [0, 0.01] (default 1e-5),
    // offset_ulps in [0, 1024] (default 8).
    float scene_epsilon = 1e-5f;
    float offset_ulps = 8.0f;
    // The probe exclusion rule's reach c, relative to the scene diagonal. Range [0, 0.1],
    // default 1e-3 (1 mm in a 1 m box); 0 leaves only the "sandwiched" test.
    float contact_distance = 1e-3f;
    // Russian roulette starts when the path throughput falls below this fraction of its value
    // after the first bounce. Range (0, 1], default 0.05.
    float roulette_threshold = 0.05f;
    // Surface bounces after which a path stops regardless (a guarantee of termination, not a
    // depth limit: 0.999^100000 = 4e-44). Range [1, 10^7], default 100000.
    int max_bounces = 100000;

    // kInvalidInput naming the first field out of range.
    Status validate() const;
};

struct ReferenceValue {
    Vec3f irradiance{};      // H, W/m^2 per RGB channel; NaN when excluded
    Vec3f standard_error{};  // of irradiance, per channel; NaN when excluded
    bool excluded = false;   // the probe touches another surface (the rule above)
};

struct ReferenceStats {
    size_t probes = 0;
    size_t excluded = 0;
    uint64_t paths = 0;     // traced: (probes - excluded) x samples_per_probe
    uint64_t rays = 0;      // closest-hit and shadow rays, the contact tests included
    double seconds = 0.0;   // wall time of trace()
};

struct ReferenceResult {
    std::vector<ReferenceValue> values;  // per probe, in input order
    ReferenceStats stats;
};

// The scene prepared for tracing: an Embree BVH and the light-sampling tables, built once, so
// a caller can trace many probe sets or sample counts (e.g. error against time) at no rebuild.
// Copies what it needs: `scene` and `sky` may go away after create(). Move-only; trace() is
// const and may be called from several threads at once.
class PathTracer {
public:
    // kInvalidInput for a scene that breaks its own invariants (array sizes, a material index
    // out of range) or a value the estimator cannot take: a reflectance outside [0, 1], a
    // negative or non-finite emission or light; Embree's errors (embree_device.h).
    static Expected<PathTracer> create(const Scene& scene, const Sky& sky,
                                       const EmbreeDeviceOptions& device = {});

    PathTracer(PathTracer&&) noexcept;
    PathTracer& operator=(PathTracer&&) noexcept;
    PathTracer(const PathTracer&) = delete;
    PathTracer& operator=(const PathTracer&) = delete;
    ~PathTracer();

    // H at every probe. Reports stage "reference" (fraction of paths done) and polls
    // progress->cancelled() (kCancelled). kInvalidInput for bad settings or a probe with a
    // non-finite position or a normal of no direction (named by index).
    Expected<ReferenceResult> trace(std::span<const Probe> probes,
                                    const ReferenceSettings& settings,
                                    const Progress* progress = nullptr) const;

    struct Data;  // the scene copy, tables and Embree scene (path_tracer.cpp)

private:
    explicit PathTracer(std::unique_ptr<Data> data);
    std::unique_ptr<Data> data_;
};

// One-shot convenience: PathTracer::create, then trace; the values only.
Expected<std::vector<ReferenceValue>> trace_reference(const Scene& scene, const Sky& sky,
                                                      std::span<const Probe> probes,
                                                      const ReferenceSettings& settings,
                                                      const Progress* progress = nullptr);

// The OUT.csv text: "Hr,Hg,Hb,sr,sg,sb\n" per probe with 9 significant digits (%.9g, enough to
// round-trip a float); "nan,nan,nan,nan,nan,nan" for an excluded probe.
std::string format_reference_values(std::span<const ReferenceValue> values);

// Writes format_reference_values to `path`, replaced atomically; kIoError naming the path.
Status write_reference_values(const std::string& path, std::span<const ReferenceValue> values);

}  // namespace clusterbake
