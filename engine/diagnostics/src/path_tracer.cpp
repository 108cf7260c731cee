// The Monte Carlo reference (path_tracer.h has the conventions and the estimator). Written apart
// from the solver on purpose: its own random numbers, light sampling, ray queries and offsets,
// so that an error shared by both would have to be made twice.
#include "clusterbake/path_tracer.h"
#include "clusterbake/sampling.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <new>
#include <optional>

#include "atomic_write.h"

namespace clusterbake {

namespace {

constexpr float kPi = 3.14159265358979f;
constexpr float kInvPi = 0.318309886183791f;
constexpr double kPiD = 3.14159265358979323846;
constexpr float kInfinity = std::numeric_limits<float>::infinity();
// Samples per leaf of the deterministic reduction: the unit of work, of progress and of the
// cancellation poll. 64 paths take well under a millisecond in small scenes.
constexpr int kBlock = 64;

// ---- random numbers -------------------------------------------------------------------------

// SplitMix64 (Steele, Lea, Flood 2014): a bijective mixer, so distinct inputs stay distinct.
uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

// PCG32 (O'Neill 2014, XSH RR), seeded through the hash above: consecutive seeds into PCG32
// directly give correlated streams.
class Pcg32 {
public:
    Pcg32(uint64_t seed, uint64_t probe, uint64_t sample) {
        const uint64_t h = splitmix64(splitmix64(splitmix64(seed) ^ probe) ^ sample);
        inc_ = (splitmix64(h) << 1) | 1u;
        state_ = 0;
        next();
        state_ += h;
        next();
    }
    uint32_t next() {
        const uint64_t old = state_;
        state_ = old * 6364136223846793005ull + inc_;
        const uint32_t xorshifted = uint32_t(((old >> 18) ^ old) >> 27);
        const uint32_t rot = uint32_t(old >> 59);
        return (xorshifted >> rot) | (xorshifted << ((32 - rot) & 31));
    }
    float uniform() { return float(next() >> 8) * 0x1p-24f; }  // [0, 1)
    double uniform_double() { return double(next()) * 0x1p-32; }

private:
    uint64_t state_ = 0, inc_ = 1;
};

// ---- small geometry -------------------------------------------------------------------------


float luminance(Vec3f c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }
float mean(Vec3f c) { return (c.x + c.y + c.z) * (1.0f / 3.0f); }

// The power heuristic (Veach 1997, beta = 2), for the strategy with pdf a against pdf b.
float power_heuristic(float a, float b) {
    const float a2 = a * a, b2 = b * b;
    return a2 + b2 > 0.0f ? a2 / (a2 + b2) : 0.0f;
}

bool finite_non_negative(Vec3f c) {
    return is_finite(c) && c.x >= 0.0f && c.y >= 0.0f && c.z >= 0.0f;
}

// ---- the sky map's importance sampling --------------------------------------------------------

// Pixel (u, v) is chosen with probability lum(u, v) x Omega_v / total, Omega_v the pixel's solid
// angle (2 pi / W)(cos theta_v - cos theta_{v+1}), rows by their marginal, then the column
// within the row; the direction is uniform in solid angle inside the pixel. The radiance is
// constant per pixel (nearest lookup), so the solid-angle pdf lum / total is proportional to it.
struct SkyTable {
    int width = 0, height = 0;
    double total = 0.0;             // sum of lum x Omega over all pixels
    std::vector<float> row_cdf;     // height + 1 entries, 0 ... 1
    std::vector<float> column_cdf;  // per row, width + 1 entries, 0 ... 1

    void build(const Sky& sky) {
        width = sky.width();
        height = sky.height();
        row_cdf.assign(size_t(height) + 1, 0.0f);
        column_cdf.assign(size_t(height) * (size_t(width) + 1), 0.0f);
        std::vector<double> rows(size_t(height), 0.0);
        std::vector<double> column(size_t(width) + 1);
        for (int v = 0; v < height; ++v) {
            const double omega = 2.0 * kPiD / width *
                                 (std::cos(kPiD * v / height) - std::cos(kPiD * (v + 1) / height));
            column[0] = 0.0;
            for (int u = 0; u < width; ++u)
                column[size_t(u) + 1] =
                    column[size_t(u)] + double(luminance(sky.texels()[size_t(v) * width + u]));
            float* cdf = &column_cdf[size_t(v) * (size_t(width) + 1)];
            const double row = column[size_t(width)];
            for (int u = 0; u <= width; ++u)
                cdf[u] = row > 0.0 ? float(column[size_t(u)] / row) : float(u) / float(width);
            rows[size_t(v)] = column[size_t(width)] * omega;
        }
        double sum = 0.0;
        for (int v = 0; v < height; ++v) sum += rows[size_t(v)];
        total = sum;
        double running = 0.0;
        for (int v = 0; v < height; ++v) {
            running += rows[size_t(v)];
            row_cdf[size_t(v) + 1] = sum > 0.0 ? float(running / sum) : 0.0f;
        }
    }

    // The index i with cdf[i] <= x < cdf[i + 1] (zero-width entries are never chosen).
    static int find(const float* cdf, int n, float x) {
        const int i = int(std::upper_bound(cdf, cdf + n + 1, x) - cdf) - 1;
        return std::clamp(i, 0, n - 1);
    }

    // A direction and its pixel; false when the pixel drawn has no weight (only by rounding).
    bool sample(const Sky& sky, Pcg32& rng, Vec3f& w, Vec3f& radiance, float& pdf) const {
        const int v = find(row_cdf.data(), height, rng.uniform());
        const int u = find(&column_cdf[size_t(v) * (size_t(width) + 1)], width, rng.uniform());
        radiance = sky.texels()[size_t(v) * width + u];
        pdf = float(double(luminance(radiance)) / total);
        if (!(pdf > 0.0f)) return false;
        const double phi = 2.0 * kPiD * (u + double(rng.uniform())) / width;
        const double c0 = std::cos(kPiD * v / height), c1 = std::cos(kPiD * (v + 1) / height);
        const double cos_theta = c0 + double(rng.uniform()) * (c1 - c0);
        const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
        w = Vec3f(float(sin_theta * std::sin(phi)), float(cos_theta),
                  float(-sin_theta * std::cos(phi)));
        return true;
    }

    float pdf(Vec3f radiance) const { return float(double(luminance(radiance)) / total); }
};

struct Light {
    LightType type = LightType::kPoint;
    Vec3f intensity{};  // color x intensity: W/sr (point, spot) or W/m^2 (directional)
    Vec3f position{};
    Vec3f direction{};  // unit, where the light travels
    float range = 0.0f;
    float cos_inner = 1.0f, cos_outer = 0.0f;
};

struct SurfaceMaterial {
    Vec3f reflectance{};
    Vec3f emission{};
    bool double_sided = false;
    bool emits = false;
};

// ---- Embree queries with the self-hit filter --------------------------------------------------

// The query context Embree hands back to the filters; Embree sees only the first member.
struct IgnoreContext {
    RTCIntersectContext context;
    const EmbreeScene* scene;
    uint32_t ignore_a, ignore_b;
};

// Rejects hits on the triangle a ray leaves from (and a shadow ray's target): a point is never
// hidden by its own triangle, whatever the angle and the rounding.
void ignore_own_triangles(const RTCFilterFunctionNArguments* args) {
    const auto* c = reinterpret_cast<const IgnoreContext*>(args->context);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const uint32_t t = c->scene->scene_triangle(RTCHitN_geomID(args->hit, args->N, i),
                                                    RTCHitN_primID(args->hit, args->N, i));
        if (t != kNoTriangle && (t == c->ignore_a || t == c->ignore_b)) args->valid[i] = 0;
    }
}

struct ContactContext {
    RTCIntersectContext context;
    const EmbreeScene* scene;
    Vec3f normal;
    float band;  // e(x): the segment starts e before x
    bool covered = false, along = false, against = false;
};

// Sees every triangle on a probe's contact segment (rejecting each, so traversal goes on) and
// stops the query once the probe is known to be excluded.
void record_contact(const RTCFilterFunctionNArguments* args) {
    auto* c = reinterpret_cast<ContactContext*>(const_cast<RTCIntersectContext*>(args->context));
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const uint32_t t = c->scene->scene_triangle(RTCHitN_geomID(args->hit, args->N, i),
                                                    RTCHitN_primID(args->hit, args->N, i));
        if (t == kNoTriangle) continue;
        // Embree passes the potential hit's distance as the ray's tfar.
        const float s = RTCRayN_tfar(args->ray, args->N, i) - c->band;  // from x along n
        if (s > c->band) {
            c->covered = true;
        } else {
            const float d = dot(c->scene->normal(t), c->normal);
            if (d > 0.0f) c->along = true;
            if (d < 0.0f) c->against = true;
        }
        if (!(c->covered || (c->along && c->against))) args->valid[i] = 0;
    }
}

void set_ray(RTCRay& ray, Vec3f origin, Vec3f direction, float tfar) {
    ray.org_x = origin.x;
    ray.org_y = origin.y;
    ray.org_z = origin.z;
    ray.tnear = 0.0f;
    ray.dir_x = direction.x;
    ray.dir_y = direction.y;
    ray.dir_z = direction.z;
    ray.time = 0.0f;
    ray.tfar = tfar;
    ray.mask = 0xFFFFFFFFu;
    ray.id = 0;
    ray.flags = 0;
}

struct Hit {
    uint32_t triangle = kNoTriangle;
    float u = 0.0f, v = 0.0f;  // Embree's barycentrics: p0 + u e1 + v e2
};

// A path vertex: the point, the normal of the side the path is on (the hemisphere that gathers),
// the ray origin lifted off the surface, the triangle (kNoTriangle at the probe) and the BSDF
// value f (1 at the probe: H integrates L cos; rho / pi on a Lambertian surface).
struct Vertex {
    Vec3f point;
    Vec3f normal;
    Vec3f origin;
    uint32_t triangle = kNoTriangle;
    Vec3f f{1.0f};
};

struct Sums {
    double sum[3] = {0, 0, 0};
    double squares[3] = {0, 0, 0};
    Sums& operator+=(const Sums& o) {
        for (int c = 0; c < 3; ++c) {
            sum[c] += o.sum[c];
            squares[c] += o.squares[c];
        }
        return *this;
    }
};

}  // namespace

struct PathTracer::Data {
    explicit Data(EmbreeScene scene) : embree(std::move(scene)) {}

    EmbreeScene embree;
    std::vector<Vec3f> p0, e1, e2;  // corners as p0 + u e1 + v e2 (Embree's barycentrics)
    std::vector<Vec3f> normal;
    std::vector<float> area;
    std::vector<uint32_t> material;
    std::vector<SurfaceMaterial> materials;
    // Emissive triangles, chosen by power: cumulative weights (last = 1) and each triangle's
    // probability (0 for the others), so a hit can find its NEE pdf.
    std::vector<uint32_t> emitters;
    std::vector<double> emitter_cdf;
    std::vector<float> emitter_pmf;
    std::vector<Light> lights;
    Sky sky;
    bool sky_emits = false;
    bool sky_map = false;
    SkyTable sky_table;
    float diagonal = 0.0f;  // of the triangles' bounds, metres
};

namespace {

// One trace's view of the scene: the data, and the settings that shape each path (offsets,
// roulette, bounce cap). Stateless beyond that, so any number of threads share one.
class Sampler {
public:
    Sampler(const PathTracer::Data& data, const ReferenceSettings& settings)
        : d_(data),
          settings_(settings),
          scene_offset_(settings.scene_epsilon * data.diagonal) {}

    // e(p) of the header comment. FLT_EPSILON x m is one to two ulps of m.
    float offset(Vec3f p) const {
        const float m = max_component(Vec3f(std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)));
        return std::max(scene_offset_, settings_.offset_ulps * FLT_EPSILON * m);
    }

    bool intersect(Vec3f origin, Vec3f direction, uint32_t ignore, Hit& hit) const {
        IgnoreContext c;
        rtcInitIntersectContext(&c.context);
        c.context.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
        c.context.filter = ignore != kNoTriangle ? &ignore_own_triangles : nullptr;
        c.scene = &d_.embree;
        c.ignore_a = c.ignore_b = ignore;
        RTCRayHit rh;
        set_ray(rh.ray, origin, direction, kInfinity);
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(d_.embree.native(), &c.context, &rh);
        hit.triangle = d_.embree.scene_triangle(rh.hit.geomID, rh.hit.primID);
        if (hit.triangle == kNoTriangle) return false;
        hit.u = rh.hit.u;
        hit.v = rh.hit.v;
        return true;
    }

    // Whether anything but triangles a and b lies on origin + t direction, t in [0, tfar].
    bool occluded(Vec3f origin, Vec3f direction, float tfar, uint32_t a, uint32_t b) const {
        IgnoreContext c;
        rtcInitIntersectContext(&c.context);
        c.context.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
        c.context.filter = (a != kNoTriangle || b != kNoTriangle) ? &ignore_own_triangles : nullptr;
        c.scene = &d_.embree;
        c.ignore_a = a;
        c.ignore_b = b;
        RTCRay ray;
        set_ray(ray, origin, direction, tfar);
        rtcOccluded1(d_.embree.native(), &c.context, &ray);
        return ray.tfar < 0.0f;  // Embree marks an occluded ray by tfar = -inf
    }

    // The probe exclusion rule (path_tracer.h) for the probe at x with unit normal n.
    bool excluded(Vec3f x, Vec3f n) const {
        if (d_.embree.triangle_count() == 0) return false;
        const float e = offset(x);
        ContactContext c;
        rtcInitIntersectContext(&c.context);
        c.context.filter = &record_contact;
        c.scene = &d_.embree;
        c.normal = n;
        c.band = e;
        RTCRay ray;
        set_ray(ray, x - n * e, n, 2.0f * e + settings_.contact_distance * d_.diagonal);
        rtcOccluded1(d_.embree.native(), &c.context, &ray);
        return c.covered || (c.along && c.against);
    }

    // Direct light at vertex v (not yet multiplied by the path throughput).
    Vec3f direct(const Vertex& v, Pcg32& rng, uint64_t& rays) const {
        Vec3f sum{};
        // Emissive triangles: a triangle by power, a point uniform in its area; MIS against the
        // cosine sampling that may hit the same point.
        if (!d_.emitters.empty()) {
            const double x = rng.uniform_double();
            const size_t k = std::min<size_t>(
                size_t(std::upper_bound(d_.emitter_cdf.begin(), d_.emitter_cdf.end(), x) -
                       d_.emitter_cdf.begin()),
                d_.emitters.size() - 1);
            const uint32_t t = d_.emitters[k];
            const float s = std::sqrt(rng.uniform()), r = rng.uniform();
            const Vec3f y = d_.p0[t] + d_.e1[t] * (s * (1.0f - r)) + d_.e2[t] * (s * r);
            const Vec3f d = y - v.point;
            const float dist2 = dot(d, d);
            const Vec3f w = d / std::sqrt(dist2);
            const float cos_x = dot(v.normal, w);
            const float cos_y = -dot(d_.normal[t], w);
            const SurfaceMaterial& m = d_.materials[d_.material[t]];
            const bool lit_side = cos_y > 0.0f || (m.double_sided && cos_y < 0.0f);
            if (dist2 > 0.0f && cos_x > 0.0f && lit_side) {
                const float pdf = d_.emitter_pmf[t] / d_.area[t] * dist2 / std::fabs(cos_y);
                // The target end is lifted off the emitter on the side facing x.
                const Vec3f target = y + d_.normal[t] * (cos_y > 0.0f ? offset(y) : -offset(y));
                ++rays;
                if (!occluded(v.origin, target - v.origin, 1.0f, v.triangle, t))
                    sum += m.emission * (cos_x / pdf * power_heuristic(pdf, cos_x * kInvPi));
            }
        }
        // Punctual lights: deltas, one shadow ray each.
        for (const Light& l : d_.lights) {
            if (l.type == LightType::kDirectional) {
                const Vec3f w = -l.direction;
                const float cos_x = dot(v.normal, w);
                if (cos_x <= 0.0f) continue;
                ++rays;
                if (!occluded(v.origin, w, kInfinity, v.triangle, kNoTriangle))
                    sum += l.intensity * cos_x;
                continue;
            }
            const Vec3f d = l.position - v.point;
            const float dist2 = dot(d, d);
            if (!(dist2 > 0.0f)) continue;
            const float dist = std::sqrt(dist2);
            const Vec3f w = d / dist;
            const float cos_x = dot(v.normal, w);
            if (cos_x <= 0.0f) continue;
            float scale = cos_x / dist2;
            if (l.range > 0.0f) {
                const float q = dist / l.range;
                const float window = std::clamp(1.0f - q * q * q * q, 0.0f, 1.0f);
                scale *= window * window;
            }
            if (l.type == LightType::kSpot) {
                const float cos_a = -dot(l.direction, w);  // light -> point against its axis
                const float t = std::clamp(
                    (cos_a - l.cos_outer) / std::max(1e-3f, l.cos_inner - l.cos_outer), 0.0f, 1.0f);
                scale *= t * t;
            }
            if (!(scale > 0.0f)) continue;
            // The segment stops e short of the light, so a lamp mounted on a surface shines.
            const Vec3f segment = l.position - v.origin;
            const float length_to_light = length(segment);
            const float tfar = 1.0f - offset(l.position) / length_to_light;
            ++rays;
            if (!(tfar > 0.0f) || !occluded(v.origin, segment, tfar, v.triangle, kNoTriangle))
                sum += l.intensity * scale;
        }
        // The sky map, importance-sampled; MIS against the cosine rays that escape.
        if (d_.sky_map) {
            Vec3f w, radiance;
            float pdf = 0.0f;
            if (d_.sky_table.sample(d_.sky, rng, w, radiance, pdf)) {
                const float cos_x = dot(v.normal, w);
                if (cos_x > 0.0f) {
                    ++rays;
                    if (!occluded(v.origin, w, kInfinity, v.triangle, kNoTriangle))
                        sum += radiance * (cos_x / pdf * power_heuristic(pdf, cos_x * kInvPi));
                }
            }
        }
        return sum * v.f;
    }

    // One path's estimate of H at the probe (point x, unit normal n).
    Vec3f path(Vec3f x, Vec3f n, Pcg32& rng, uint64_t& rays) const {
        Vec3f h{};
        Vec3f beta{1.0f};
        Vertex v{x, n, x + n * offset(x), kNoTriangle, Vec3f{1.0f}};
        for (int bounce = 0;; ++bounce) {
            h += beta * direct(v, rng, rays);
            if (bounce >= settings_.max_bounces) break;
            // Cosine-weighted continuation: f cos / pdf = f pi.
            Vec3f t, b;
            orthonormal_basis(v.normal, t, b);
            const float u1 = rng.uniform(), u2 = rng.uniform();
            const float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
            const float cos_theta = std::sqrt(std::max(0.0f, 1.0f - u1));
            if (!(cos_theta > 0.0f)) break;
            const Vec3f w =
                normalize(t * (r * std::cos(phi)) + b * (r * std::sin(phi)) + v.normal * cos_theta);
            beta = beta * v.f * kPi;
            // Russian roulette only once the throughput is low against its value after the
            // first bounce (pi): closed bright boxes keep their long paths.
            const float level = max_component(beta) * kInvPi;
            if (!(level > 0.0f)) break;
            if (level < settings_.roulette_threshold) {
                const float q = level / settings_.roulette_threshold;
                if (rng.uniform() >= q) break;
                beta = beta / q;
            }
            const float pdf_bsdf = cos_theta * kInvPi;
            Hit hit;
            ++rays;
            if (!intersect(v.origin, w, v.triangle, hit)) {
                if (d_.sky_emits) {
                    const Vec3f radiance = d_.sky.radiance(w);
                    const float weight =
                        d_.sky_map ? power_heuristic(pdf_bsdf, d_.sky_table.pdf(radiance)) : 1.0f;
                    h += beta * radiance * weight;
                }
                break;
            }
            const uint32_t tri = hit.triangle;
            const SurfaceMaterial& m = d_.materials[d_.material[tri]];
            const float cos_in = -dot(d_.normal[tri], w);
            // The back of a one-sided surface is black; a ray in the plane meets nothing.
            if (!(cos_in > 0.0f || (m.double_sided && cos_in < 0.0f))) break;
            const Vec3f p = d_.p0[tri] + d_.e1[tri] * hit.u + d_.e2[tri] * hit.v;
            if (m.emits) {
                // NEE could have chosen this point too (pdf_light > 0 for every emitter with
                // an area): weigh by MIS.
                const Vec3f d = p - v.point;
                const float pmf = d_.emitter_pmf[tri];
                const float pdf_light =
                    pmf > 0.0f ? pmf / d_.area[tri] * dot(d, d) / std::fabs(cos_in) : 0.0f;
                h += beta * m.emission * power_heuristic(pdf_bsdf, pdf_light);
            }
            const Vec3f side = cos_in > 0.0f ? d_.normal[tri] : -d_.normal[tri];
            v = Vertex{p, side, p + side * offset(p), tri, m.reflectance * kInvPi};
        }
        return h;
    }
private:
    const PathTracer::Data& d_;
    const ReferenceSettings& settings_;
    float scene_offset_;  // scene_epsilon x diagonal
};

}  // namespace

Status ReferenceSettings::validate() const {
    auto bad = [](const std::string& what) {
        return Status(StatusCode::kInvalidInput, "reference settings: " + what);
    };
    if (samples_per_probe < 2 || samples_per_probe > (1 << 30))
        return bad("samples_per_probe " + std::to_string(samples_per_probe) +
                   " outside [2, 2^30]");
    if (threads > 4096) return bad("threads " + std::to_string(threads) + " outside [0, 4096]");
    if (!(scene_epsilon >= 0.0f && scene_epsilon <= 0.01f))
        return bad("scene_epsilon " + std::to_string(scene_epsilon) + " outside [0, 0.01]");
    if (!(offset_ulps >= 0.0f && offset_ulps <= 1024.0f))
        return bad("offset_ulps " + std::to_string(offset_ulps) + " outside [0, 1024]");
    if (!(contact_distance >= 0.0f && contact_distance <= 0.1f))
        return bad("contact_distance " + std::to_string(contact_distance) + " outside [0, 0.1]");
    if (!(roulette_threshold > 0.0f && roulette_threshold <= 1.0f))
        return bad("roulette_threshold " + std::to_string(roulette_threshold) +
                   " outside (0, 1]");
    if (max_bounces < 1 || max_bounces > 10'000'000)
        return bad("max_bounces " + std::to_string(max_bounces) + " outside [1, 10^7]");
    return Status::ok();
}

PathTracer::PathTracer(std::unique_ptr<Data> data) : data_(std::move(data)) {}
PathTracer::PathTracer(PathTracer&&) noexcept = default;
PathTracer& PathTracer::operator=(PathTracer&&) noexcept = default;
PathTracer::~PathTracer() = default;

Expected<PathTracer> PathTracer::create(const Scene& scene, const Sky& sky,
                                        const EmbreeDeviceOptions& device_options) {
    const size_t n = scene.triangle_count();
    if (scene.p1.size() != n || scene.p2.size() != n || scene.normal.size() != n ||
        scene.area.size() != n || scene.material.size() != n)
        return Status(StatusCode::kInvalidInput, "reference: the scene's triangle arrays differ "
                                                 "in size");
    for (size_t t = 0; t < n; ++t)
        if (scene.material[t] >= scene.materials.size())
            return Status(StatusCode::kInvalidInput,
                          "reference: triangle " + std::to_string(t) + " names material " +
                              std::to_string(scene.material[t]) + " of " +
                              std::to_string(scene.materials.size()));
    for (size_t i = 0; i < scene.materials.size(); ++i) {
        const Material& m = scene.materials[i];
        const Vec3f r = m.reflectance;
        if (!finite_non_negative(r) || max_component(r) > 1.0f || !finite_non_negative(m.emission))
            return Status(StatusCode::kInvalidInput,
                          "reference: material " + std::to_string(i) + " ('" + m.name +
                              "'): reflectance must be in [0, 1] and emission finite and >= 0");
    }
    for (size_t i = 0; i < scene.lights.size(); ++i) {
        const PunctualLight& l = scene.lights[i];
        const bool ok = finite_non_negative(l.color) && std::isfinite(l.intensity) &&
                        l.intensity >= 0.0f && std::isfinite(l.range) && l.range >= 0.0f &&
                        is_finite(l.position) && is_finite(l.direction) &&
                        (l.type == LightType::kPoint || length(l.direction) > 0.0f) &&
                        std::isfinite(l.inner_cone_angle) && std::isfinite(l.outer_cone_angle);
        if (!ok)
            return Status(StatusCode::kInvalidInput,
                          "reference: light " + std::to_string(i) + " ('" + l.name +
                              "') has a negative or non-finite value or no direction");
    }
    try {
        Expected<EmbreeDevice> device = EmbreeDevice::create(device_options);
        if (!device) return device.status();
        Expected<EmbreeScene> embree = EmbreeScene::create(*device, scene);
        if (!embree) return embree.status();
        auto d = std::make_unique<Data>(std::move(*embree));
        d->p0 = scene.p0;
        d->e1.resize(n);
        d->e2.resize(n);
        for (size_t t = 0; t < n; ++t) {
            d->e1[t] = scene.p1[t] - scene.p0[t];
            d->e2[t] = scene.p2[t] - scene.p0[t];
        }
        d->normal = scene.normal;
        d->area = scene.area;
        d->material = scene.material;
        for (const Material& m : scene.materials)
            d->materials.push_back({m.reflectance, m.emission, m.double_sided,
                                    max_component(m.emission) > 0.0f});
        // Emitters by power: area x mean Le (per side; a double-sided emitter shows one side
        // to any point).
        double total = 0.0;
        d->emitter_pmf.assign(n, 0.0f);
        for (size_t t = 0; t < n; ++t) {
            const SurfaceMaterial& m = d->materials[d->material[t]];
            if (!m.emits || !(d->area[t] > 0.0f)) continue;
            d->emitters.push_back(uint32_t(t));
            total += double(d->area[t]) * mean(m.emission);
            d->emitter_cdf.push_back(total);
        }
        for (size_t k = 0; k < d->emitters.size(); ++k) {
            const uint32_t t = d->emitters[k];
            d->emitter_pmf[t] =
                float(double(d->area[t]) * mean(d->materials[d->material[t]].emission) / total);
            d->emitter_cdf[k] /= total;
        }
        if (!d->emitter_cdf.empty()) d->emitter_cdf.back() = 1.0;
        for (const PunctualLight& l : scene.lights) {
            Light light;
            light.type = l.type;
            light.intensity = l.color * l.intensity;
            if (!(max_component(light.intensity) > 0.0f)) continue;
            light.position = l.position;
            light.direction = normalize(l.direction);
            light.range = l.range;
            light.cos_inner = std::cos(l.inner_cone_angle);
            light.cos_outer = std::cos(l.outer_cone_angle);
            d->lights.push_back(light);
        }
        d->sky = sky;
        d->sky_emits = sky.emits();
        d->sky_map = d->sky_emits && sky.kind() == Sky::Kind::kMap;
        if (d->sky_map) d->sky_table.build(sky);
        d->diagonal = length(d->embree.bounds().extent());
        return PathTracer(std::move(d));
    } catch (const std::bad_alloc&) {
        return Status(StatusCode::kTooLarge, "reference: out of memory preparing " +
                                                 std::to_string(n) + " triangles");
    }
}

namespace {

// One trace() call's shared state: the counters, the progress and the cancellation, which all
// worker threads touch.
class TraceJob {
public:
    TraceJob(const Sampler& sampler, const ReferenceSettings& settings, const Progress* progress,
             uint64_t total_paths)
        : sampler_(sampler),
          settings_(settings),
          progress_(progress),
          total_(total_paths),
          step_(std::max<uint64_t>(total_paths / 100, 1)) {}

    // The value of probe `index` at x with normal n: per-path sums in a fixed tree of blocks,
    // the same additions in the same order for any thread count.
    ReferenceValue probe(uint32_t index, Vec3f x, Vec3f n) {
        const int count = settings_.samples_per_probe;
        const Sums sums = tbb::parallel_deterministic_reduce(
            tbb::blocked_range<int>(0, count, kBlock), Sums{},
            [&](const tbb::blocked_range<int>& block, Sums acc) {
                return paths(index, x, n, block, acc);
            },
            [](Sums a, const Sums& b) { return a += b; });
        ReferenceValue value;
        for (int c = 0; c < 3; ++c) {
            const double mean_h = sums.sum[c] / count;
            // The sample variance of the per-path estimates, then that of their mean.
            const double variance =
                std::max(0.0, (sums.squares[c] - sums.sum[c] * mean_h) / (count - 1));
            value.irradiance[c] = float(mean_h);
            value.standard_error[c] = float(std::sqrt(variance / count));
        }
        return value;
    }

    bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }
    uint64_t rays() const { return rays_.load(); }
    tbb::task_group_context& group() { return group_; }

private:
    Sums paths(uint32_t index, Vec3f x, Vec3f n, const tbb::blocked_range<int>& block, Sums acc) {
        if (cancelled()) return acc;
        if (progress_ && progress_->cancelled()) {
            // Cancelling the group stops the scheduling of the remaining blocks too (2^30
            // paths are 2^24 blocks), not only their work; the nested reductions are bound to
            // the group through the parallel_for that runs them.
            cancelled_.store(true, std::memory_order_relaxed);
            group_.cancel_group_execution();
            return acc;
        }
        uint64_t block_rays = 0;
        for (int s = block.begin(); s != block.end(); ++s) {
            Pcg32 rng(settings_.seed, index, uint64_t(s));
            const Vec3f h = sampler_.path(x, n, rng, block_rays);
            for (int c = 0; c < 3; ++c) {
                acc.sum[c] += double(h[c]);
                acc.squares[c] += double(h[c]) * double(h[c]);
            }
        }
        rays_.fetch_add(block_rays, std::memory_order_relaxed);
        const uint64_t count = uint64_t(block.size());
        const uint64_t now = done_.fetch_add(count, std::memory_order_relaxed) + count;
        // About every 1%, from whichever thread crosses the mark; the lock keeps the callback
        // single-threaded, and try_lock keeps the other workers running.
        if (progress_ && now / step_ != (now - count) / step_) {
            std::unique_lock<std::mutex> lock(report_mutex_, std::try_to_lock);
            if (lock) progress_->report("reference", double(now) / double(total_));
        }
        return acc;
    }

    const Sampler& sampler_;
    const ReferenceSettings& settings_;
    const Progress* progress_;
    uint64_t total_, step_;
    std::atomic<uint64_t> done_{0}, rays_{0};
    std::atomic<bool> cancelled_{false};
    std::mutex report_mutex_;
    tbb::task_group_context group_;
};

}  // namespace

Expected<ReferenceResult> PathTracer::trace(std::span<const Probe> probes,
                                            const ReferenceSettings& settings,
                                            const Progress* progress) const {
    if (Status s = settings.validate(); !s) return s;
    const auto start = std::chrono::steady_clock::now();
    std::vector<Vec3f> points(probes.size()), normals(probes.size());
    for (size_t i = 0; i < probes.size(); ++i) {
        const Probe& p = probes[i];
        points[i] = Vec3f(float(p.position.x), float(p.position.y), float(p.position.z));
        normals[i] = normalize(Vec3f(float(p.normal.x), float(p.normal.y), float(p.normal.z)));
        if (!is_finite(points[i]) || !is_finite(normals[i]) || !(length(normals[i]) > 0.5f))
            return Status(StatusCode::kInvalidInput,
                          "reference: probe " + std::to_string(i) +
                              " has a non-finite position or a normal of no direction");
    }
    std::optional<tbb::global_control> limit;
    if (settings.threads > 0)
        limit.emplace(tbb::global_control::max_allowed_parallelism, settings.threads);
    const Sampler sampler(*data_, settings);
    ReferenceResult result;
    try {
        // The contact rule first: excluded probes cost no paths.
        std::vector<uint8_t> excluded(probes.size(), 0);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, probes.size(), 64), [&](const auto& r) {
            for (size_t i = r.begin(); i != r.end(); ++i)
                excluded[i] = sampler.excluded(points[i], normals[i]);
        });
        result.values.resize(probes.size());
        std::vector<uint32_t> traced;
        const float nan = std::numeric_limits<float>::quiet_NaN();
        for (size_t i = 0; i < probes.size(); ++i) {
            if (excluded[i]) {
                result.values[i] = {Vec3f(nan), Vec3f(nan), true};
                ++result.stats.excluded;
            } else {
                traced.push_back(uint32_t(i));
            }
        }
        const uint64_t total = uint64_t(traced.size()) * uint64_t(settings.samples_per_probe);
        TraceJob job(sampler, settings, progress, total);
        if (progress) progress->report("reference", 0.0);
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, traced.size(), 1),
            [&](const auto& r) {
                for (size_t k = r.begin(); k != r.end() && !job.cancelled(); ++k) {
                    const uint32_t i = traced[k];
                    result.values[i] = job.probe(i, points[i], normals[i]);
                }
            },
            tbb::auto_partitioner(), job.group());
        if (job.cancelled() || (progress && progress->cancelled()))
            return Status(StatusCode::kCancelled, "reference: cancelled");
        result.stats.probes = probes.size();
        result.stats.paths = total;
        // One contact ray per probe, when there are triangles to meet.
        result.stats.rays = job.rays() + (data_->embree.triangle_count() > 0 ? probes.size() : 0);
    } catch (const std::bad_alloc&) {
        return Status(StatusCode::kTooLarge, "reference: out of memory");
    }
    if (Status s = data_->embree.take_error(); !s) return s;
    if (progress) progress->report("reference", 1.0);
    result.stats.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

Expected<std::vector<ReferenceValue>> trace_reference(const Scene& scene, const Sky& sky,
                                                      std::span<const Probe> probes,
                                                      const ReferenceSettings& settings,
                                                      const Progress* progress) {
    if (Status s = settings.validate(); !s) return s;
    EmbreeDeviceOptions device;
    device.threads = settings.threads;
    Expected<PathTracer> tracer = PathTracer::create(scene, sky, device);
    if (!tracer) return tracer.status();
    Expected<ReferenceResult> result = tracer->trace(probes, settings, progress);
    if (!result) return result.status();
    return std::move(result->values);
}

std::string format_reference_values(std::span<const ReferenceValue> values) {
    std::string text;
    char line[192];
    for (const ReferenceValue& v : values) {
        const Vec3f& h = v.irradiance;
        const Vec3f& s = v.standard_error;
        // printf may spell NaN "-nan"; the contract is one spelling.
        bool any_nan = v.excluded;
        for (int c = 0; c < 3; ++c) any_nan |= std::isnan(h[c]) || std::isnan(s[c]);
        if (any_nan) {
            text += "nan,nan,nan,nan,nan,nan\n";
            continue;
        }
        std::snprintf(line, sizeof line, "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", double(h.x),
                      double(h.y), double(h.z), double(s.x), double(s.y), double(s.z));
        text += line;
    }
    return text;
}

Status write_reference_values(const std::string& path, std::span<const ReferenceValue> values) {
    const std::string text = format_reference_values(values);
    return detail::write_file_atomic(
        path, std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
}

}  // namespace clusterbake
