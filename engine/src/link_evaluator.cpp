#include "link_evaluator.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace clusterbake {

namespace {
// Segments between the surfaces of a cluster link (paper 3.2: a handful of rays estimates the
// transmittance between two clusters).
constexpr size_t kClusterSegments = 16;
// Per-pair scratch arrays on the stack for the usual patterns (4 and 16 points), on the heap
// beyond.
constexpr size_t kOnStack = 64;

std::vector<std::array<double, 2>> square_coordinates(const std::vector<TriangleSample>& pattern) {
    std::vector<std::array<double, 2>> out;
    out.reserve(pattern.size());
    for (const TriangleSample& w : pattern) out.push_back(uniform_triangle_coordinates(w));
    return out;
}

// 2 x 32 hashed bits of (a, b) as a point of [0, 1)^2: the same for the same pair on any
// thread, unrelated between pairs.
std::array<double, 2> pair_shift(uint32_t a, uint32_t b) {
    const uint64_t bits = mix_bits((uint64_t(a) << 32) | b);
    constexpr double kUnit = 1.0 / 4294967296.0;
    return {double(bits >> 32) * kUnit, double(bits & 0xffffffffu) * kUnit};
}

// The point of t at `square` moved by `shift` in the unit square of uniform_triangle_sample,
// modulo 1 (a Cranley-Patterson rotation): for a random shift, uniformly distributed on t.
Vec3f shifted_point(const Triangle& t, std::array<double, 2> square, std::array<double, 2> shift) {
    double u1 = square[0] + shift[0], u2 = square[1] + shift[1];
    u1 -= std::floor(u1);
    u2 -= std::floor(u2);
    const TriangleSample w = uniform_triangle_sample(u1, u2);
    return t.point(w.w0, w.w1, w.w2);
}
}  // namespace

LinkEvaluator::LinkEvaluator(const ElementHierarchy& elements, const Visibility* visibility,
                             int samples)
    : elements_(elements), visibility_(visibility), pattern_(triangle_samples(samples)),
      dense_pattern_(triangle_samples(4 * samples)),
      dense_parent_(triangle_sample_parents(samples)),
      pattern_square_(square_coordinates(pattern_)) {}

size_t LinkEvaluator::evaluate(std::span<const ElementPair> pairs,
                               std::span<std::optional<Link>> out) const {
    std::vector<PairWork> work(pairs.size());
    std::vector<double> kernels;
    std::vector<ShadowSegment> segments;
    std::vector<SurfacePoint> from, to;
    // Room for every pair at the dense pattern (or kClusterSegments), so the buffers do not
    // regrow while the batch fills them.
    const size_t most = pairs.size() * std::max(dense_pattern_.size(), kClusterSegments);
    kernels.reserve(most);
    segments.reserve(most);
    // First every pair's segments, then one trace for the batch, then the links.
    for (size_t i = 0; i < pairs.size(); ++i) {
        const auto [r, s] = pairs[i];
        PairWork& w = work[i];
        w.first_segment = uint32_t(segments.size());
        if (elements_.is_surface(r) && elements_.is_surface(s)) {
            if (facing_away(r, s)) {
                w.kind = PairWork::Kind::kFacingAway;
            } else {
                w.kind = PairWork::Kind::kSurfaces;
                surface_segments(r, s, w, kernels, segments);
            }
        } else {
            w.kind = PairWork::Kind::kCluster;
            if (visibility_) cluster_segments(r, s, from, to, segments);
        }
        w.segment_count = uint32_t(segments.size()) - w.first_segment;
    }
    std::vector<uint8_t> visible(segments.size(), 1);
    if (visibility_ && !segments.empty()) visibility_->visible(segments, visible);
    for (size_t i = 0; i < pairs.size(); ++i) {
        const PairWork& w = work[i];
        const std::span<const uint8_t> seen(visible.data() + w.first_segment, w.segment_count);
        switch (w.kind) {
            case PairWork::Kind::kFacingAway: out[i].reset(); break;
            case PairWork::Kind::kSurfaces:
                out[i] = surface_link(pairs[i].sender, w, kernels, seen);
                break;
            case PairWork::Kind::kCluster:
                out[i] = cluster_link(pairs[i].receiver, pairs[i].sender, seen);
                break;
        }
    }
    return visibility_ ? segments.size() : 0;
}

// Two planar triangles whose planes put each wholly behind the other: no light either way.
bool LinkEvaluator::facing_away(uint32_t r, uint32_t s) const {
    const Vec3f nr = elements_.normal(r), ns = elements_.normal(s);
    const auto& rc = elements_.corners(r);
    const auto& sc = elements_.corners(s);
    bool s_in_front = false, r_in_front = false;
    for (const Vec3f& p : sc) s_in_front |= dot(p - rc[0], nr) > 0.0f;
    for (const Vec3f& p : rc) r_in_front |= dot(p - sc[0], ns) > 0.0f;
    return !s_in_front || !r_in_front;
}

// The gap between the boxes of two elements is below the larger one's size.
bool LinkEvaluator::near(uint32_t r, uint32_t s) const {
    const Bounds3f a = elements_.bounds(r), b = elements_.bounds(s);
    const double size = std::max(length(a.extent()), length(b.extent()));
    double gap2 = 0.0;
    for (int k = 0; k < 3; ++k) {
        const double g =
            std::max({0.0, double(b.lower[k]) - a.upper[k], double(a.lower[k]) - b.upper[k]});
        gap2 += g * g;
    }
    return gap2 < size * size;
}

NormalCone LinkEvaluator::cone(uint32_t e) const {
    if (elements_.is_cluster(e)) return elements_.tree().cone[e];
    return NormalCone{elements_.normal(e), 1.0f};
}

FormFactorBounds LinkEvaluator::form_factor_range(uint32_t r, uint32_t s) const {
    if (elements_.is_surface(r)) {
        const auto& c = elements_.corners(r);
        return form_factor_bounds(Triangle{c[0], c[1], c[2]}, elements_.bounds(s), cone(s),
                                  elements_.area(s));
    }
    return form_factor_bounds(elements_.bounds(r), cone(r), elements_.bounds(s), cone(s),
                              elements_.area(s));
}

// Surface to surface: the analytic point-to-triangle form factor at each of the receiver's
// sample points, and one shadow segment from each point that sees the sender to the matching
// point of the same pattern on it. Near elements (gap below their size) take 4 x the points,
// since the kernel varies fastest there (and is singular along a shared edge), but not 4 x the
// segments: the 4 points of the dense pattern that split from one point of the regular pattern
// share its segment (PairWork::shared_segments). What needs the points is the kernel; a third
// surface between two elements this close, which only the segments see, is rare. On the
// Cornell box of ../shared (--sharp) this traced 29-38% fewer shadow rays at eps 0.05 to 0.03,
// with the probe errors within +-0.1% (3.01% -> 2.91%, 2.22% -> 2.13%, 1.81% -> 1.88%).
void LinkEvaluator::surface_segments(uint32_t r, uint32_t s, PairWork& work,
                                     std::vector<double>& kernels,
                                     std::vector<ShadowSegment>& segments) const {
    work.pattern = near(r, s) ? &dense_pattern_ : &pattern_;
    work.first_kernel = uint32_t(kernels.size());
    const auto& rc = elements_.corners(r);
    const auto& sc = elements_.corners(s);
    const Vec3f n = elements_.normal(r);
    const Triangle receiver{rc[0], rc[1], rc[2]}, sender{sc[0], sc[1], sc[2]};
    const std::vector<TriangleSample>& pattern = *work.pattern;
    std::array<Vec3f, kOnStack> stack_points;
    std::vector<Vec3f> heap_points(pattern.size() > kOnStack ? pattern.size() : 0);
    Vec3f* points = pattern.size() > kOnStack ? heap_points.data() : stack_points.data();
    for (size_t i = 0; i < pattern.size(); ++i)
        points[i] = receiver.point(pattern[i].w0, pattern[i].w1, pattern[i].w2);
    const size_t first = kernels.size();
    kernels.resize(first + pattern.size());
    point_to_triangle_form_factors(std::span<const Vec3f>(points, pattern.size()), n, sc[0], sc[1],
                                   sc[2], Sidedness::kOneSided,
                                   std::span<double>(kernels.data() + first, pattern.size()),
                                   FarSenders::kFarQuadrature);
    work.shared_segments = work.pattern == &dense_pattern_ && !dense_parent_.empty();
    if (!work.shared_segments) {
        for (size_t i = 0; i < pattern.size(); ++i)
            if (kernels[first + i] > 0.0)
                segments.push_back({points[i],
                                    sender.point(pattern[i].w0, pattern[i].w1, pattern[i].w2),
                                    elements_.triangle(r), elements_.triangle(s)});
        return;
    }
    // One segment from each regular point one of whose dense children sees the sender, in the
    // order of the regular pattern.
    std::array<int32_t, kOnStack> stack_slot;
    std::vector<int32_t> heap_slot(pattern_.size() > kOnStack ? pattern_.size() : 0);
    int32_t* slot = pattern_.size() > kOnStack ? heap_slot.data() : stack_slot.data();
    shared_segment_slots(kernels.data() + first, slot);
    for (size_t j = 0; j < pattern_.size(); ++j)
        if (slot[j] >= 0) {
            const TriangleSample& w = pattern_[j];
            segments.push_back({receiver.point(w.w0, w.w1, w.w2), sender.point(w.w0, w.w1, w.w2),
                                elements_.triangle(r), elements_.triangle(s)});
        }
}

// With shared segments: for each point of pattern_, the index of its segment among the pair's
// (surface_segments makes them in the order of pattern_), or -1 when none of its dense children
// sees the sender, so that it has none. `kernels` are the pair's, at the dense pattern.
void LinkEvaluator::shared_segment_slots(const double* kernels, int32_t* slot) const {
    std::fill(slot, slot + pattern_.size(), -1);
    for (size_t k = 0; k < dense_pattern_.size(); ++k)
        if (kernels[k] > 0.0) slot[dense_parent_[k]] = 0;
    int32_t next = 0;
    for (size_t j = 0; j < pattern_.size(); ++j)
        if (slot[j] == 0) slot[j] = next++;
}

// F_rs: the kernel averaged over the receiver's points, each times its point's visibility.
Link LinkEvaluator::surface_link(uint32_t s, const PairWork& work, std::span<const double> kernels,
                                 std::span<const uint8_t> visible) const {
    const std::vector<TriangleSample>& pattern = *work.pattern;
    double sum = 0.0, lo = INFINITY, hi = 0.0;
    size_t traced = 0;
    bool all_visible = true;
    std::array<int32_t, kOnStack> stack_slot;  // filled below only when used
    std::vector<int32_t> heap_slot(pattern_.size() > kOnStack ? pattern_.size() : 0);
    int32_t* slot = pattern_.size() > kOnStack ? heap_slot.data() : stack_slot.data();
    if (work.shared_segments) shared_segment_slots(kernels.data() + work.first_kernel, slot);
    for (size_t k = 0; k < pattern.size(); ++k) {
        const double kernel = kernels[work.first_kernel + k];
        double value = 0.0;
        if (kernel > 0.0) {
            const bool seen = work.shared_segments ? visible[size_t(slot[dense_parent_[k]])]
                                                   : visible[traced++];
            if (seen) value = kernel;
            else all_visible = false;
        }
        sum += pattern[k].weight * value;
        lo = std::min(lo, kernel);
        hi = std::max(hi, kernel);
    }
    // Samples prove no occlusion either way: visibility is [1, 1] only when every sample saw
    // the sender, else [0, 1].
    return Link{s, float(sum), all_visible ? float(lo) : 0.0f, float(hi)};
}

// Points on the surfaces of element e for cluster visibility: a surface's pattern points, or
// points on up to `count` of a cluster's triangles, evenly spread over its range. Each is moved
// by `shift` (shifted_point; a cluster's k-th point also by k steps of the R2 sequence, Roberts
// 2018, so that points on one triangle differ), so that the segments of neighbouring links do
// not all line up with the same regular geometry as fixed points (triangle centroids) do. On the
// Cornell box of ../shared (--sharp, the report's 300 probes) the RMS error fell from 2.91% to
// 2.62% at eps 0.05, 2.13% to 2.00% at 0.04 and 1.88% to 1.81% at 0.03 (with the bounds of
// cluster_link), for 5-10% more links.
void LinkEvaluator::surface_points(uint32_t e, size_t count, std::array<double, 2> shift,
                                   std::vector<SurfacePoint>& out) const {
    out.clear();
    if (elements_.is_surface(e)) {
        const auto& c = elements_.corners(e);
        const Triangle t{c[0], c[1], c[2]};
        for (size_t k = 0; k < count && k < pattern_.size(); ++k)
            out.push_back({shifted_point(t, pattern_square_[k], shift), elements_.triangle(e)});
        return;
    }
    const ClusterTree& tree = elements_.tree();
    const Scene& scene = elements_.scene();
    const ClusterNode& node = tree.nodes[e];
    const size_t n = std::min<size_t>(count, node.triangle_count);
    constexpr double kR2a = 0.75487766624669276, kR2b = 0.56984029099805327;
    for (size_t k = 0; k < n; ++k) {
        const uint32_t t =
            tree.triangle_order[node.first_triangle + (2 * k + 1) * node.triangle_count / (2 * n)];
        const Triangle triangle{scene.p0[t], scene.p1[t], scene.p2[t]};
        out.push_back({shifted_point(triangle, {double(k) * kR2a, double(k) * kR2b}, shift), t});
    }
}

// A link involving a cluster: up to kClusterSegments segments between surface points of the
// two sides.
void LinkEvaluator::cluster_segments(uint32_t r, uint32_t s, std::vector<SurfacePoint>& from,
                                     std::vector<SurfacePoint>& to,
                                     std::vector<ShadowSegment>& segments) const {
    surface_points(r, kClusterSegments, pair_shift(s, r), from);
    surface_points(s, kClusterSegments, pair_shift(r, s), to);
    for (size_t k = 0; k < kClusterSegments && !from.empty() && !to.empty(); ++k) {
        const SurfacePoint& a = from[k % from.size()];
        const SurfacePoint& b = to[(k * 7 + 3) % to.size()];  // pair points of different rank
        // Only pairs that can exchange light count: each in front of the other's (one-sided)
        // surface. Besides saving rays, this matters for walls built back to back: a segment
        // from the back of one would start on the far side of the coincident other (segment
        // ends skip coincident geometry, visibility.h) and carry light through the wall.
        const Vec3f d = b.first - a.first;
        const std::vector<Vec3f>& normal = elements_.scene().normal;
        if (dot(d, normal[a.second]) <= 0.0f || dot(d, normal[b.second]) >= 0.0f)
            continue;
        segments.push_back({a.first, b.first, a.second, b.second});
    }
}

// The fraction of the cluster segments that are unoccluded (1 without a Visibility backend),
// and the link's transport bounds.
Link LinkEvaluator::cluster_link(uint32_t r, uint32_t s, std::span<const uint8_t> visible) const {
    float v = 1.0f;
    if (visibility_) {
        size_t seen = 0;
        for (uint8_t x : visible) seen += x;
        // No pair facing each other: most likely no exchange; 0 keeps the link (carrying
        // nothing) for the oracle to refine if its bounds say it may matter.
        v = visible.empty() ? 0.0f : float(seen) / float(visible.size());
    }
    // The fraction v is taken as the transmittance (as Sillion's extinction estimate is), but
    // as an estimate only: unless every segment got through, the link's transport may be
    // anything from 0 to the form factor's upper bound, so the oracle refines it like a
    // partly hidden surface link rather than trusting a handful of rays. With bounds of
    // [f.lower v, f.upper v], the floor under a 2 cm slit kept cluster links whose segments
    // happened to pass it: 85% too much light when the floor, the emitter and the slab were
    // 4 x 4 quads each (Stability.LightThroughANarrowSlit*), -1.4% with these bounds. The
    // furnished room of the main job pays 11% more shadow rays for it (16.0 s -> 18.1 s). A
    // visibility interval of v -+ 1/sqrt(segments) cost as much and left 32 x 32 floor quads
    // 19% too bright.
    const FormFactorBounds f = form_factor_range(r, s);
    if (v < 1.0f) return Link{s, v, 0.0f, float(f.upper)};
    return Link{s, v, float(f.lower), float(f.upper)};
}

}  // namespace clusterbake
