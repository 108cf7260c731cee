// Visibility between points of the scene (DESIGN.md sections 2 and 5): batched shadow-segment
// queries behind an interface, so that the solver does not care which tracer answers them.
// EmbreeVisibility (embree_visibility.h) is the first backend; the paper's hybrid tracer (uniform
// grids in regular subtrees, paper 2.3) is meant to be the second. Cluster-to-cluster links use
// the extinction grid (extinction_grid.h) instead of rays.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

// The index of no triangle: a segment end that lies on no surface, a ray that hit nothing.
inline constexpr uint32_t kNoTriangle = UINT32_MAX;

// A shadow ray between two points, world space, metres. Each end usually lies on a surface (a
// sample point of the sender and of the receiver): name its scene triangle, and the segment never
// counts that triangle as a blocker, whatever the angle (a point on a triangle is never hidden by
// it). kNoTriangle for an end that lies on no surface (a light, a cluster centre).
//
// Each end is also moved by a small offset relative to the scene's size and to the float
// spacing at its coordinates (see EmbreeVisibilityOptions): off its triangle towards the other
// end, then in along the segment. So geometry within that distance of an end (coincident twins of
// its triangle, neighbours sharing its edge, a floor under a table leg) does not block it, and a
// segment between two points of one flat surface runs just above it.
struct ShadowSegment {
    Vec3f origin;
    Vec3f target;
    uint32_t origin_triangle = kNoTriangle;
    uint32_t target_triangle = kNoTriangle;
};

// Counters since creation, summed over all threads.
struct VisibilityStats {
    uint64_t queries = 0;   // calls to visible()
    uint64_t segments = 0;  // segments asked about
    uint64_t rays = 0;      // segments that reached the tracer (not trivially answered)
    uint64_t visible = 0;   // segments found unoccluded
};

class Visibility {
public:
    virtual ~Visibility() = default;

    // out[i] = 1 when nothing in the scene blocks segments[i], else 0; out.size() must equal
    // segments.size() (checked). Meant for the samples of one link at a time: a backend
    // traces them together (packets), so batches of 16 or more pay best.
    //
    // Segments with a non-finite coordinate answer 0 (never traced); segments shorter than the
    // end offsets answer 1 (nothing fits between their ends). Results depend only on each
    // segment, never on the batch it came in or on the thread count.
    //
    // Thread-safe: any number of threads (TBB workers) may call this at once on one object.
    virtual void visible(std::span<const ShadowSegment> segments,
                         std::span<uint8_t> out) const = 0;

    // One segment (a convenience for tests and rare queries; batches are much faster).
    bool visible(const ShadowSegment& segment) const {
        uint8_t result = 0;
        visible(std::span<const ShadowSegment>(&segment, 1), std::span<uint8_t>(&result, 1));
        return result != 0;
    }

    // Sticky: the first error the backend met while answering (e.g. an Embree error reported
    // through its device callback), ok if none. Queries cannot fail one by one without slowing
    // the hot path, so the solver checks this after each pass and abandons the pass's results.
    virtual Status status() const = 0;

    virtual VisibilityStats stats() const = 0;

    // A short name for reports: "embree", "hybrid".
    virtual std::string_view name() const = 0;
};

}  // namespace clusterbake
