#include "clusterbake/enclosed_sides.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cfloat>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "clusterbake/sampling.h"

namespace clusterbake {
namespace {

struct HitFilter {
    RTCIntersectContext context;
    const EmbreeScene* scene;
    const Scene* triangles;
    uint32_t own;
    bool backs_only;  // also reject hits on a triangle's front
    Vec3f direction;
};

// Rejects the ray's own triangle, and with backs_only every front.
void filter_hits(const RTCFilterFunctionNArguments* args) {
    const auto* c = reinterpret_cast<const HitFilter*>(args->context);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const uint32_t t = c->scene->scene_triangle(RTCHitN_geomID(args->hit, args->N, i),
                                                    RTCHitN_primID(args->hit, args->N, i));
        if (t == c->own ||
            (c->backs_only && t != kNoTriangle && !(dot(c->triangles->normal[t], c->direction) > 0.0f)))
            args->valid[i] = 0;
    }
}

// The first triangle on o + s d, s in [from, to] (kNoTriangle: none), skipping `own` and, with
// backs_only, fronts.
uint32_t first_hit(const EmbreeScene& embree, const Scene& scene, uint32_t own, bool backs_only,
                   Vec3f o, Vec3f d, float from, float to, float* distance) {
    HitFilter context;
    rtcInitIntersectContext(&context.context);
    context.context.filter = &filter_hits;
    context.scene = &embree;
    context.triangles = &scene;
    context.own = own;
    context.backs_only = backs_only;
    context.direction = d;
    RTCRayHit hit;
    hit.ray.org_x = o.x, hit.ray.org_y = o.y, hit.ray.org_z = o.z;
    hit.ray.dir_x = d.x, hit.ray.dir_y = d.y, hit.ray.dir_z = d.z;
    hit.ray.tnear = from;
    hit.ray.tfar = to;
    hit.ray.time = 0.0f;
    hit.ray.mask = 0xFFFFFFFFu;
    hit.ray.id = 0;
    hit.ray.flags = 0;
    hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(embree.native(), &context.context, &hit);
    if (distance) *distance = hit.ray.tfar;
    return embree.scene_triangle(hit.hit.geomID, hit.hit.primID);
}

}  // namespace

Expected<std::vector<uint8_t>> enclosed_back_sides(const Scene& scene, const EmbreeDevice& device,
                                                   int rays) {
    rays = std::clamp(rays, 1, 1024);
    const size_t n = scene.triangle_count();
    std::vector<uint8_t> enclosed(n, 0);
    bool any = false;
    for (uint32_t t = 0; t < n && !any; ++t)
        any = scene.materials[scene.material[t]].double_sided;
    if (!any) return enclosed;
    Expected<EmbreeScene> embree = EmbreeScene::create(device, scene);
    if (!embree) return embree.status();
    const Bounds3f box = embree->bounds();
    const Vec3f extent = box.extent();
    const float diagonal = std::sqrt(dot(extent, extent));
    // Rays start a little behind the triangle, so that one coincident with it (a twin, a
    // z-fighting copy) is not what they hit.
    const float scene_offset = 1e-5f * diagonal;
    const int rows = std::max(1, int(std::lround(std::sqrt(double(rays)))));
    const int columns = (rays + rows - 1) / rows;

    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(n), 256),
                      [&](const tbb::blocked_range<uint32_t>& range) {
        for (uint32_t t = range.begin(); t != range.end(); ++t) {
            if (!scene.materials[scene.material[t]].double_sided) continue;
            const Vec3f back = -scene.normal[t];
            const Vec3f c = (scene.p0[t] + scene.p1[t] + scene.p2[t]) * (1.0f / 3.0f);
            const float m = max_component(Vec3f(std::fabs(c.x), std::fabs(c.y), std::fabs(c.z)));
            const float offset = std::max(scene_offset, 8.0f * FLT_EPSILON * m);
            Vec3f u, v;
            orthonormal_basis(back, u, v);
            Pcg32 rng(mix_bits(0x656e636c6f736564ull ^ t));
            bool inside = true;
            for (int k = 0; k < rays && inside; ++k) {
                // Stratified over the cosine-weighted hemisphere (Malley's method).
                const double s1 = (k % columns + rng.next_double()) / columns;
                const double s2 = (k / columns + rng.next_double()) / rows;
                const double r = std::sqrt(s1), phi = 2.0 * 3.14159265358979323846 * s2;
                const float x = float(r * std::cos(phi)), y = float(r * std::sin(phi));
                const float z = float(std::sqrt(std::max(0.0, 1.0 - s1)));
                const Vec3f d = normalize(u * x + v * y + back * z);
                const Vec3f o = c + back * offset;
                float s = 0.0f;
                const uint32_t h = first_hit(*embree, scene, t, false, o, d, offset, INFINITY, &s);
                inside = h != kNoTriangle && dot(scene.normal[h], d) > 0.0f;
                // A front coincident with a back (a box standing on a floor: the ray leaves the
                // box through its bottom where the floor's top lies) is the solid's boundary.
                if (h != kNoTriangle && !inside) {
                    const float slack = std::max(offset, 8.0f * FLT_EPSILON * s);
                    inside = first_hit(*embree, scene, t, true, o, d, std::max(0.0f, s - slack),
                                       s + slack, nullptr) != kNoTriangle;
                }
            }
            enclosed[t] = inside ? 1 : 0;
        }
    });
    if (Status s = embree->take_error(); !s) return s;
    return enclosed;
}

}  // namespace clusterbake
