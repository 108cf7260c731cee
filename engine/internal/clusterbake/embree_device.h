// A small RAII wrapper over Embree 3: a device whose error callback turns Embree's errors into a
// Status, and a scene built from a clusterbake::Scene's triangles. Embree's own types stay out of
// this header (the engine links Embree privately); native() hands out the raw handles, as
// Embree's incomplete struct types, for benchmarks and tests that call Embree directly. Those
// handles are borrowed: nothing outside engine/src/embree_device.cpp releases them.
//
// Ownership: both types are move-only. A scene keeps its device's state alive, so an EmbreeScene
// stays valid (and keeps reporting its errors) after the EmbreeDevice it was made from is gone.
// Thread safety: const member functions may be called from any thread at the same time.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "clusterbake/bounds.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/visibility.h"  // kNoTriangle

// Embree 3's handle types are pointers to these (RTCDevice = RTCDeviceTy*, RTCScene =
// RTCSceneTy*); Debian's build does not put Embree in a namespace.
struct RTCDeviceTy;
struct RTCSceneTy;

namespace clusterbake {

struct EmbreeDeviceOptions {
    // Threads Embree may use for BVH builds (0 = Embree's default: all hardware threads). Ray
    // queries run on the caller's threads whatever this says.
    unsigned threads = 0;
    // Further rtcNewDevice configuration ("key=value,..."), appended after the thread count,
    // e.g. "verbose=1". Default empty. A malformed string makes create() fail.
    std::string config;
};

class EmbreeDevice {
public:
    // Fails (kInvalidInput for a bad configuration, kUnsupported for a CPU Embree cannot run on,
    // kTooLarge when out of memory) with Embree's own message.
    static Expected<EmbreeDevice> create(const EmbreeDeviceOptions& options = {});

    EmbreeDevice(EmbreeDevice&&) noexcept;
    EmbreeDevice& operator=(EmbreeDevice&&) noexcept;
    EmbreeDevice(const EmbreeDevice&) = delete;
    EmbreeDevice& operator=(const EmbreeDevice&) = delete;
    ~EmbreeDevice();

    // The errors Embree reported on this device (from any thread) since the last take_error():
    // the first one, which is usually the cause of the rest, with a count of the others; ok when
    // there were none. take_error() also clears them.
    Status peek_error() const;
    Status take_error() const;

    // The raw device, borrowed: valid while this object (or a scene made from it) lives.
    RTCDeviceTy* native() const;

    struct State;  // the RTCDevice and its error record; shared with the scenes made from it

private:
    explicit EmbreeDevice(std::shared_ptr<State> state);
    std::shared_ptr<State> state_;
    friend class EmbreeScene;
};

enum class EmbreeBuildQuality {
    kMedium,  // RTC_BUILD_QUALITY_MEDIUM: binned SAH
    kHigh,    // RTC_BUILD_QUALITY_HIGH: SAH with spatial splits; slower build, faster rays
};

struct EmbreeSceneOptions {
    // Default kHigh. Measured by tests/bench/visibility_bench.cpp (2 threads): both qualities
    // build the 100k-triangle architectural scene and the 99k gas station in the same ~0.05 s
    // and trace at the same speed within this shared machine's noise (+-10%), so the choice is
    // free; HIGH is kept as Embree's documented better BVH for the many rays of a bake.
    EmbreeBuildQuality quality = EmbreeBuildQuality::kHigh;
    // RTC_SCENE_FLAG_ROBUST: Embree's watertight, conservative traversal (no rays slipping
    // through shared edges, no boxes culled by rounding). Default on; off only to measure.
    bool robust = true;
};

// The triangles of a clusterbake::Scene in an Embree scene, committed and ready for queries.
// Scene triangle t becomes Embree geometry 0, primitive t today; scene_triangle() is the one
// place that maps Embree's (geometry id, primitive id) back, so a later split into several
// geometries (instancing, per-object updates) changes nothing for callers.
class EmbreeScene {
public:
    // Copies the triangles (Embree holds its own vertex and index buffers, so `scene` may go
    // away afterwards) and builds the BVH on the device's threads. An empty scene is valid: its
    // rays hit nothing. Fails with the device's error (e.g. kTooLarge when out of memory) or
    // kTooLarge when the scene has more triangles than Embree's 32-bit primitive ids allow.
    static Expected<EmbreeScene> create(const EmbreeDevice& device, const Scene& scene,
                                        const EmbreeSceneOptions& options = {});

    EmbreeScene(EmbreeScene&&) noexcept;
    EmbreeScene& operator=(EmbreeScene&&) noexcept;
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;
    ~EmbreeScene();

    // The scene triangle behind an Embree hit, or kNoTriangle for ids Embree did not give us
    // (RTC_INVALID_GEOMETRY_ID included). Cheap enough for intersection filters.
    uint32_t scene_triangle(unsigned geometry_id, unsigned primitive_id) const {
        if (geometry_id != 0 || primitive_id >= triangle_count_) return kNoTriangle;
        return primitive_id;
    }

    size_t triangle_count() const { return triangle_count_; }
    // Unit normal of scene triangle t (front side, from its corners), for end offsets.
    Vec3f normal(uint32_t t) const { return normals_[t]; }
    const Bounds3f& bounds() const { return bounds_; }   // of the scene's triangles, metres
    double build_seconds() const { return build_seconds_; }  // rtcCommitScene alone
    const EmbreeSceneOptions& options() const { return options_; }

    // Errors reported by Embree on this scene's device since the last take_error().
    Status take_error() const;

    // The raw scene, borrowed, committed; valid while this object lives.
    RTCSceneTy* native() const { return scene_; }

private:
    EmbreeScene() = default;
    void release();

    std::shared_ptr<EmbreeDevice::State> device_;
    RTCSceneTy* scene_ = nullptr;
    uint32_t triangle_count_ = 0;
    std::vector<Vec3f> normals_;
    Bounds3f bounds_;
    double build_seconds_ = 0.0;
    EmbreeSceneOptions options_;
};

}  // namespace clusterbake
