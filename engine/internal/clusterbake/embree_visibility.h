// Visibility (visibility.h) answered by Embree 3: shadow segments as occlusion rays, traced in
// packets of 16 when coherent and one by one otherwise, with scale-relative end offsets and an
// intersection filter that ignores each segment's own end triangles (embree_visibility.cpp
// explains both).
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <span>
#include <string_view>

#include "clusterbake/embree_device.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/visibility.h"

namespace clusterbake {

// How segments go to Embree. Selectable so tests/bench/visibility_bench.cpp can measure each in
// one run; the default is the fastest measured (see embree_visibility.cpp). Answers are the same
// in every mode.
enum class EmbreeQueryMode {
    kAuto,      // per group of 16: a packet when coherent (one link's samples), else kSingle
    kPacket16,  // rtcOccluded16, 16 segments a packet (AVX-512 width on this machine)
    kSingle,    // rtcOccluded1 per segment
};

struct EmbreeVisibilityOptions {
    // Each end p of a segment is moved by its offset
    //     e(p) = max(scene_epsilon * scene diagonal, end_ulps * ulp(max |coordinate of p|)):
    // first off its triangle along the triangle's normal, to the side the other end is on (ends
    // that name a triangle), then in along the segment (every end). So results do not depend on
    // the scene's unit or on its distance from the origin: the first term covers rounding in
    // Embree's hit distances and in points sampled on triangles, relative to the scene's size;
    // the second covers coordinates much larger than the scene (a 10 m building at x = 1e6 m),
    // where the float spacing at p, not the scene, limits how exactly p lies on its surface.
    // Defaults: 1e-5 (84 float ulps of the diagonal; 1 mm in a 100 m building) and 8 ulps.
    // Ranges: scene_epsilon in [0, 0.01], end_ulps in [0, 1024] (checked by create()).
    float scene_epsilon = 1e-5f;
    float end_ulps = 8.0f;
    EmbreeQueryMode mode = EmbreeQueryMode::kAuto;
    EmbreeDeviceOptions device;  // used only by the create() that makes its own device
    EmbreeSceneOptions scene;    // likewise
};

// The ray a segment becomes (see EmbreeVisibility::ray): origin + t * direction for t in
// [tnear, tfar]. When `traced` is false no ray is needed and `answer` is the result.
struct SegmentRay {
    Vec3f origin;
    Vec3f direction;
    float tnear = 0.0f;
    float tfar = 1.0f;
    bool traced = true;
    uint8_t answer = 1;
    // Whether the ray comes within an offset of an end triangle's plane, where it could meet
    // that triangle, so the end-triangle filter has to run.
    bool filter = false;
};

class EmbreeVisibility final : public Visibility {
public:
    // Builds a device and an Embree scene over `scene` (which may go away afterwards).
    static Expected<std::unique_ptr<EmbreeVisibility>> create(
        const Scene& scene, const EmbreeVisibilityOptions& options = {});
    // Takes over an existing Embree scene (options.device and options.scene are ignored).
    static Expected<std::unique_ptr<EmbreeVisibility>> create(
        EmbreeScene scene, const EmbreeVisibilityOptions& options = {});

    using Visibility::visible;
    void visible(std::span<const ShadowSegment> segments,
                 std::span<uint8_t> out) const override;
    Status status() const override;
    VisibilityStats stats() const override;
    std::string_view name() const override { return "embree"; }

    // The ray traced for `segment`, end offsets applied (exposed for tests and benchmarks).
    SegmentRay ray(const ShadowSegment& segment) const;

    const EmbreeScene& embree_scene() const { return scene_; }
    const EmbreeVisibilityOptions& options() const { return options_; }

private:
    EmbreeVisibility(EmbreeScene scene, const EmbreeVisibilityOptions& options);
    void trace(std::span<const ShadowSegment> segments, std::span<uint8_t> out) const;

    EmbreeScene scene_;
    EmbreeVisibilityOptions options_;
    float scene_offset_ = 0.0f;  // scene_epsilon * diagonal, metres

    // Counters: one relaxed add per call, not per ray, so threads barely contend.
    mutable std::atomic<uint64_t> queries_{0}, segments_{0}, rays_{0}, visible_{0};
    mutable std::mutex status_mutex_;
    mutable Status status_;
};

}  // namespace clusterbake
