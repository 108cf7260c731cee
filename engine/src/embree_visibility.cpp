// Shadow segments through Embree 3.
//
// Self-intersection at the ends, three mechanisms, each for a problem the others leave:
//  - An end on a triangle is lifted off it along the triangle's normal, towards the other end,
//    by the scale-relative offset e(p). A point sampled on a triangle lies off its plane by
//    rounding (about an ulp of the scene), so a ray leaving it at a grazing angle would otherwise
//    meet the triangle's coplanar neighbours (the next cell of a tessellated floor) edge-on, where
//    rounding decides, and differently in Embree's packet and single-ray kernels. Lifted by e(p),
//    far above that rounding, the ray clears them at any angle, and a segment along a floor
//    runs parallel to it instead of inside it.
//  - Every end is then pulled in along the segment by e(p) (tnear, tfar): for ends on no
//    triangle, and for coincident twins of an end's triangle (the z-fighting duplicates of real
//    scenes), which the normal offset leaves at distance e only when the ray is perpendicular.
//  - Hits on the two named end triangles are rejected outright by an intersection filter: a point
//    is never hidden by its own triangle, whatever the angle and the rounding. (A fixed offset
//    cannot promise that: a grazing ray re-crosses a plane at distance ~ulp / sin(angle).)
//    Embree calls it only for hits inside [tnear, tfar], and we pass it only with rays that can
//    meet an end triangle at all (SegmentRay::filter: those grazing an end's plane), so the
//    common segment pays no callback, occluded or not.
// Why a filter and not only offsets: offsets large enough for every grazing case would hide
// real blockers near the ends (contact shadows). The filter is a context filter
// (RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION, set by EmbreeScene) passed with our queries only, so the
// same scene also answers plain Embree queries unfiltered (the benchmark's raw baseline). It
// finds the segments through our extension of RTCIntersectContext (the way Embree's API
// documents for user data) and the ray id.
#include "clusterbake/embree_visibility.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>
#include <new>

#include "clusterbake/check.h"

namespace clusterbake {

namespace {

// The query context Embree hands back to the filter. Embree sees only the first member.
struct FilterContext {
    RTCIntersectContext context;
    const ShadowSegment* segments;  // ray id i is segments[i]
    const EmbreeScene* scene;
};

void ignore_end_triangles(const RTCFilterFunctionNArguments* args) {
    const auto* filter = reinterpret_cast<const FilterContext*>(args->context);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const uint32_t triangle = filter->scene->scene_triangle(
            RTCHitN_geomID(args->hit, args->N, i), RTCHitN_primID(args->hit, args->N, i));
        const ShadowSegment& segment = filter->segments[RTCRayN_id(args->ray, args->N, i)];
        if (triangle != kNoTriangle &&
            (triangle == segment.origin_triangle || triangle == segment.target_triangle)) {
            args->valid[i] = 0;  // not a blocker: keep traversing
        }
    }
}

FilterContext make_context(const ShadowSegment* segments, const EmbreeScene* scene,
                           bool coherent) {
    FilterContext filter;
    rtcInitIntersectContext(&filter.context);
    filter.context.flags =
        coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    filter.context.filter = &ignore_end_triangles;
    filter.segments = segments;
    filter.scene = scene;
    return filter;
}

}  // namespace

EmbreeVisibility::EmbreeVisibility(EmbreeScene scene, const EmbreeVisibilityOptions& options)
    : scene_(std::move(scene)), options_(options) {
    const Bounds3f& bounds = scene_.bounds();
    scene_offset_ = bounds.empty() ? 0.0f : options.scene_epsilon * length(bounds.extent());
}

Expected<std::unique_ptr<EmbreeVisibility>> EmbreeVisibility::create(
    const Scene& scene, const EmbreeVisibilityOptions& options) {
    Expected<EmbreeDevice> device = EmbreeDevice::create(options.device);
    if (!device) return device.status();
    Expected<EmbreeScene> embree_scene = EmbreeScene::create(*device, scene, options.scene);
    if (!embree_scene) return embree_scene.status();
    return create(std::move(*embree_scene), options);
}

Expected<std::unique_ptr<EmbreeVisibility>> EmbreeVisibility::create(
    EmbreeScene scene, const EmbreeVisibilityOptions& options) {
    if (!(options.scene_epsilon >= 0.0f && options.scene_epsilon <= 0.01f)) {
        return Status(StatusCode::kInvalidInput,
                      "embree visibility: scene_epsilon " + std::to_string(options.scene_epsilon) +
                          " outside [0, 0.01]");
    }
    if (!(options.end_ulps >= 0.0f && options.end_ulps <= 1024.0f)) {
        return Status(StatusCode::kInvalidInput, "embree visibility: end_ulps " +
                                                     std::to_string(options.end_ulps) +
                                                     " outside [0, 1024]");
    }
    try {
        return std::unique_ptr<EmbreeVisibility>(new EmbreeVisibility(std::move(scene), options));
    } catch (const std::bad_alloc&) {
        return Status(StatusCode::kTooLarge, "embree visibility: out of memory");
    }
}

SegmentRay EmbreeVisibility::ray(const ShadowSegment& segment) const {
    SegmentRay result;
    if (!is_finite(segment.origin) || !is_finite(segment.target)) {
        result.traced = false;
        result.answer = 0;
        return result;
    }
    const auto end_offset = [&](Vec3f p) {
        const float magnitude =
            max_component(Vec3f(std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)));
        // FLT_EPSILON * m is between one and two ulps of m.
        return std::max(scene_offset_, options_.end_ulps * FLT_EPSILON * magnitude);
    };
    const float origin_offset = end_offset(segment.origin);
    const float target_offset = end_offset(segment.target);
    // Off the end's own surface, to the side the other end is on (+normal when exactly in its
    // plane). Ids that are not triangles of this scene get no lift (and match no hit).
    Vec3f origin = segment.origin, target = segment.target;
    const bool on_origin = segment.origin_triangle < scene_.triangle_count();
    const bool on_target = segment.target_triangle < scene_.triangle_count();
    float origin_side = 0.0f, target_side = 0.0f;  // +-1: which side of its plane each end goes
    if (on_origin) {
        const Vec3f n = scene_.normal(segment.origin_triangle);
        origin_side = dot(n, segment.target - segment.origin) < 0.0f ? -1.0f : 1.0f;
        origin += n * (origin_side * origin_offset);
    }
    if (on_target) {
        const Vec3f n = scene_.normal(segment.target_triangle);
        target_side = dot(n, segment.origin - segment.target) < 0.0f ? -1.0f : 1.0f;
        target += n * (target_side * target_offset);
    }
    // The ray starts an offset above the origin's plane; if it also ends more than an offset
    // above it, it never comes near that plane again, so it cannot meet the origin's triangle,
    // and the filter need not run (likewise for the target). That is almost every segment
    // between two surfaces; the filter is for those that graze an end's plane, and for all
    // segments when the offsets are 0.
    if (on_origin) {
        const float height = origin_side * dot(scene_.normal(segment.origin_triangle),
                                               target - segment.origin);
        result.filter |= !(origin_offset > 0.0f && height > origin_offset);
    }
    if (on_target) {
        const float height = target_side * dot(scene_.normal(segment.target_triangle),
                                               origin - segment.target);
        result.filter |= !(target_offset > 0.0f && height > target_offset);
    }
    const Vec3f direction = target - origin;
    const float segment_length = length(direction);
    // Overflow (ends near FLT_MAX) counts as non-finite: Embree could not trace it either.
    if (!std::isfinite(segment_length)) {
        result.traced = false;
        result.answer = 0;
        return result;
    }
    result.origin = origin;
    result.direction = direction;  // unnormalised: t = 1 is the (lifted) target
    if (!(segment_length > 0.0f)) {
        result.traced = false;
        return result;
    }
    // 1 - x loses x below 2^-24, which needs a segment some 10^7 offsets long: far longer than
    // any scene diagonal.
    result.tnear = origin_offset / segment_length;
    result.tfar = 1.0f - target_offset / segment_length;
    if (!(result.tnear < result.tfar)) result.traced = false;  // nothing fits between the ends
    return result;
}

void EmbreeVisibility::visible(std::span<const ShadowSegment> segments,
                               std::span<uint8_t> out) const {
    CB_CHECK_EQ(segments.size(), out.size());
    CB_CHECK_LE(segments.size(), size_t(UINT32_MAX));  // ray ids are 32-bit
    if (segments.empty()) return;
    trace(segments, out);
    uint64_t visible_count = 0;
    for (size_t i = 0; i < segments.size(); ++i) visible_count += out[i];
    queries_.fetch_add(1, std::memory_order_relaxed);
    segments_.fetch_add(segments.size(), std::memory_order_relaxed);
    visible_.fetch_add(visible_count, std::memory_order_relaxed);
}

namespace {

void set_ray(const SegmentRay& r, unsigned id, RTCRay& ray) {
    ray.org_x = r.origin.x;
    ray.org_y = r.origin.y;
    ray.org_z = r.origin.z;
    ray.dir_x = r.direction.x;
    ray.dir_y = r.direction.y;
    ray.dir_z = r.direction.z;
    ray.tnear = r.tnear;
    ray.tfar = r.tfar;
    ray.time = 0.0f;
    ray.mask = 0xFFFFFFFFu;
    ray.id = id;
    ray.flags = 0;
}

void set_lane(const SegmentRay& r, unsigned id, RTCRay16& rays, size_t lane) {
    rays.org_x[lane] = r.origin.x;
    rays.org_y[lane] = r.origin.y;
    rays.org_z[lane] = r.origin.z;
    rays.dir_x[lane] = r.direction.x;
    rays.dir_y[lane] = r.direction.y;
    rays.dir_z[lane] = r.direction.z;
    rays.tnear[lane] = r.tnear;
    rays.tfar[lane] = r.tfar;
    rays.time[lane] = 0.0f;
    rays.mask[lane] = 0xFFFFFFFFu;
    rays.id[lane] = id;
    rays.flags[lane] = 0;
}

// Whether the traced rays of a group are coherent enough for packet traversal: their origins,
// and their ends, each within a box no larger than the shortest ray, as the samples of one link
// between two patches are. Incoherent packets cost more than single rays in Embree 3's robust
// kernels (its fast coherent packet path is disabled in robust mode, and the hybrid kernel only
// falls back to single rays once few lanes remain). The bound 1 was measured against 0.25 (too
// strict: links between large or nearby triangles went ray by ray, 15-30% slower than packets)
// and 4 (random segments started to go as packets).
bool coherent(const SegmentRay* rays, size_t count) {
    constexpr float kMaxSpread = 1.0f;
    Bounds3f origins, targets;
    float shortest = std::numeric_limits<float>::infinity();
    for (size_t i = 0; i < count; ++i) {
        if (!rays[i].traced) continue;
        origins.grow(rays[i].origin);
        targets.grow(rays[i].origin + rays[i].direction);
        shortest = std::min(shortest, dot(rays[i].direction, rays[i].direction));
    }
    const float spread = std::max(dot(origins.extent(), origins.extent()),
                                  dot(targets.extent(), targets.extent()));
    return spread < kMaxSpread * kMaxSpread * shortest;  // squared lengths
}

}  // namespace

// Groups of 16 segments: each group goes to rtcOccluded16 as one packet, or ray by ray to
// rtcOccluded1, by `mode` (kAuto: a packet when the group is coherent). Measured with
// tests/bench/visibility_bench.cpp (2 shared cores, AVX-512; architectural 100k, furnished room,
// gas station): for one link's samples packets trace 7-14 Mrays/s against 3.5-6.5 for single
// rays; for unrelated segments packets drop to 1-2.5 Mrays/s against 2-6 for single rays. So
// neither fixed choice is right, and kAuto takes the better one per group. rtcOccluded1M streams
// (flagged coherent) were measured too, at or below packets in every row (e.g. 6.3 vs 7.5 and
// 1.0 vs 1.1 Mrays/s), and removed: Embree repacks a coherent stream into the same 16-wide
// packets, so a stream adds a copy and nothing else.
void EmbreeVisibility::trace(std::span<const ShadowSegment> segments,
                             std::span<uint8_t> out) const {
    // Two contexts: with the end-triangle filter, and without it for rays that cannot meet an end
    // triangle (SegmentRay::filter), which then skip the callback on every candidate hit.
    FilterContext filtered = make_context(segments.data(), &scene_, /*coherent=*/true);
    FilterContext plain = filtered;
    plain.context.filter = nullptr;
    RTCScene rtc_scene = scene_.native();
    uint64_t traced = 0;
    SegmentRay prepared[16];
    for (size_t first = 0; first < segments.size(); first += 16) {
        const size_t count = std::min<size_t>(16, segments.size() - first);
        size_t active = 0;
        bool any_filter = false;
        for (size_t lane = 0; lane < count; ++lane) {
            prepared[lane] = ray(segments[first + lane]);
            if (!prepared[lane].traced) {
                out[first + lane] = prepared[lane].answer;
                continue;
            }
            ++active;
            any_filter |= prepared[lane].filter;
        }
        if (active == 0) continue;
        traced += active;
        const bool packet = options_.mode == EmbreeQueryMode::kPacket16 ||
                            (options_.mode == EmbreeQueryMode::kAuto && active > 1 &&
                             coherent(prepared, count));
        if (packet) {
            alignas(64) int valid[16];
            RTCRay16 rays{};  // inactive lanes hold zeros, not stack garbage
            for (size_t lane = 0; lane < 16; ++lane) {
                valid[lane] = lane < count && prepared[lane].traced ? -1 : 0;
                if (valid[lane] != 0) set_lane(prepared[lane], unsigned(first + lane), rays, lane);
            }
            rtcOccluded16(valid, rtc_scene, any_filter ? &filtered.context : &plain.context, &rays);
            for (size_t lane = 0; lane < count; ++lane) {
                // Embree marks an occluded ray by setting tfar to -inf.
                if (valid[lane] != 0) out[first + lane] = rays.tfar[lane] >= 0.0f ? 1 : 0;
            }
        } else {
            for (size_t lane = 0; lane < count; ++lane) {
                if (!prepared[lane].traced) continue;
                RTCRay rtc_ray;
                set_ray(prepared[lane], unsigned(first + lane), rtc_ray);
                rtcOccluded1(rtc_scene, prepared[lane].filter ? &filtered.context : &plain.context,
                             &rtc_ray);
                out[first + lane] = rtc_ray.tfar >= 0.0f ? 1 : 0;
            }
        }
    }
    rays_.fetch_add(traced, std::memory_order_relaxed);
}

Status EmbreeVisibility::status() const {
    std::lock_guard<std::mutex> lock(status_mutex_);
    if (status_.is_ok()) status_ = scene_.take_error();
    return status_;
}

VisibilityStats EmbreeVisibility::stats() const {
    VisibilityStats result;
    result.queries = queries_.load(std::memory_order_relaxed);
    result.segments = segments_.load(std::memory_order_relaxed);
    result.rays = rays_.load(std::memory_order_relaxed);
    result.visible = visible_.load(std::memory_order_relaxed);
    return result;
}

}  // namespace clusterbake
