// Evaluating radiosity links (DESIGN.md 5): the transport coefficient of a receiver-sender pair
// and its bounds, from form factors at sample points and shadow segments. Evaluation only reads
// the element hierarchy, so many threads evaluate batches of pairs at once, while refinement's
// decisions, which split elements, stay serial (radiosity.cpp). A batch's shadow segments go to
// the Visibility backend in one call: a surface link has only 4 or 16 of them, too few to fill
// its packets alone.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "clusterbake/cluster_tree.h"
#include "clusterbake/element_hierarchy.h"
#include "clusterbake/form_factor.h"
#include "clusterbake/sampling.h"
#include "clusterbake/visibility.h"

namespace clusterbake {

// A link gathers light at its receiver from `sender`. For two surfaces, `coefficient` is the
// form factor F_rs times visibility (H_r += coefficient * B_s). Where a cluster takes part, it
// is the visibility alone, and the transport is directional and re-evaluated every sweep.
// [t_lower, t_upper] bound the transport coefficient (F times V) anywhere on the receiver: the
// form factor's range (for two surfaces over the receiver's sample points, for cluster links
// the conservative bounds of form_factor.h) times the visibility interval ([1, 1] when every
// sample segment got through, else [0, 1]). The oracle and the error estimate use them with the
// sender's B bounds.
struct Link {
    uint32_t sender;
    float coefficient;
    float t_lower;
    float t_upper;
};

// Receiver r gathers from sender s (r != s).
struct ElementPair {
    uint32_t receiver;
    uint32_t sender;
};

class LinkEvaluator {
public:
    // `visibility` may be null: everything is visible. `samples`: receiver points per surface
    // link (a triangle_samples() count); near pairs take 4 times as many.
    LinkEvaluator(const ElementHierarchy& elements, const Visibility* visibility, int samples);

    // out[i] = the link of pairs[i], or nothing for two surfaces that face away from each
    // other (no light either way). Returns the number of shadow segments traced. Thread-safe;
    // each result depends only on its pair, never on the batch.
    size_t evaluate(std::span<const ElementPair> pairs, std::span<std::optional<Link>> out) const;

private:
    // Where one pair's share of the batch lies.
    struct PairWork {
        enum class Kind : uint8_t { kFacingAway, kSurfaces, kCluster } kind;
        const std::vector<TriangleSample>* pattern;  // kSurfaces
        uint32_t first_kernel;                       // kSurfaces: into the batch's kernels
        uint32_t first_segment, segment_count;
        bool shared_segments;  // kSurfaces: dense points share their parents' (surface_segments)
    };
    using SurfacePoint = std::pair<Vec3f, uint32_t>;  // a point and its scene triangle

    // Bounds on the form factor from anywhere on r to all of s (form_factor.h).
    FormFactorBounds form_factor_range(uint32_t r, uint32_t s) const;
    bool facing_away(uint32_t r, uint32_t s) const;
    bool near(uint32_t r, uint32_t s) const;
    NormalCone cone(uint32_t e) const;
    void surface_segments(uint32_t r, uint32_t s, PairWork& work, std::vector<double>& kernels,
                          std::vector<ShadowSegment>& segments) const;
    void cluster_segments(uint32_t r, uint32_t s, std::vector<SurfacePoint>& from,
                          std::vector<SurfacePoint>& to,
                          std::vector<ShadowSegment>& segments) const;
    void surface_points(uint32_t e, size_t count, std::array<double, 2> shift,
                        std::vector<SurfacePoint>& out) const;
    void shared_segment_slots(const double* kernels, int32_t* slot) const;
    Link surface_link(uint32_t s, const PairWork& work, std::span<const double> kernels,
                      std::span<const uint8_t> visible) const;
    Link cluster_link(uint32_t r, uint32_t s, std::span<const uint8_t> visible) const;

    const ElementHierarchy& elements_;  // and through it the scene and the cluster tree
    const Visibility* visibility_;
    const std::vector<TriangleSample> pattern_;        // sample points of surface links
    const std::vector<TriangleSample> dense_pattern_;  // the same, 4 x denser, for near pairs
    // Per dense point, its parent in pattern_ (triangle_sample_parents), whose shadow segment
    // it shares; empty when the patterns are not nested (each dense point then has its own).
    const std::vector<uint32_t> dense_parent_;
    // Where each point of pattern_ lies in the unit square of uniform_triangle_sample
    // (surface_points moves them there).
    const std::vector<std::array<double, 2>> pattern_square_;
};

}  // namespace clusterbake
