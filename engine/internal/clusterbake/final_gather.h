// A final gather (Lischinski et al. 1993; Christensen et al. 1996): the irradiance at a single
// surface point, gathered from the solved radiosity of every leaf element, instead of the
// solution's piecewise-constant value of the leaf that holds the point.
//
// Why: a leaf's H is an average over its area. Where H varies fast over a leaf (a corner, the
// ceiling beside a lamp hanging 1 cm below it, a contact shadow) the point value differs from
// it by far more than the error of B itself. Gathering smooths: an error in one sender's B
// spreads over everything it lights, and the geometry is exact at the point.
//
//   H(x) = sum over leaf elements q of F(x -> q) V(x, q) B_q  +  direct light at x,
//
// F the exact point-to-triangle form factor (form_factor.h; q one-sided, as in the solver),
// V the visible fraction of q seen from x, and the direct light (punctual lights, sky) from
// direct_light.h at the point. Visibility is estimated with a budget of shadow rays spread in
// proportion to each element's unoccluded share F * B by systematic sampling (final_gather.cpp
// says how), and each element's visible fraction is weighted by the form-factor kernel at its
// rays' points, so that the near part of a half-hidden element counts more than the far part.
// Everything is seeded by (seed, point index), so a value depends on nothing but its inputs and
// is the same on any thread.
//
// Leaves near the point (FinalGatherSettings::near_radii) take a B gathered once more at their
// own centroid, because the solver's B of a small leaf at a room's edge is least accurate
// exactly where a nearby point weighs it most.
//
// Cost: the unoccluded pass is linear in the leaf count (boxes behind the point's tangent
// plane and unlit clusters are skipped), the rays are the budget, and each near sender costs
// one more such pass (with fewer rays). Meant for probes (hundreds to thousands of points). At
// every vertex of a scene it walks from the solve's links instead (FinalGatherSettings::links),
// whose count per leaf the solver keeps bounded.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <vector>

#include "clusterbake/direct_light.h"
#include "clusterbake/form_factor.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/visibility.h"

namespace clusterbake {

struct FinalGatherSettings {
    // Shadow-ray budget per point, clamped to [1, 1e6]. On the Cornell box of ../shared 4096
    // rays gave a relative RMS of 0.0528 against a 16k-path reference, 32768 rays 0.0526: the
    // gather's own noise is small beside the solver's error.
    int rays = 4096;
    int sky_samples = 256;   // sky directions per point (DirectLight); clamped to [1, 4096]
    uint64_t seed = 1;
    // A second gather for near senders: a leaf whose centroid is within near_radii of its
    // radii (the largest centroid-to-corner distance) of the point takes, instead of its
    // solved B, B + rho (H' - H), H' gathered at its centroid with near_rays rays (one level
    // deep). Why: near a room's edge or a contact, the leaves on both sides are solved too
    // bright (up to 20% on the Cornell box: their inherited links carry the light their
    // coarser ancestors see, not what a leaf at the edge sees), and a point there takes most
    // of its light from them. The gather at the leaf sees the exact geometry. On the Cornell
    // box with --sharp at eps 0.03 the RMS error over the report's 300 probes fell from 2.25%
    // to 1.81%, over points 1 cm from two walls from 9.0% to 5.1%. 0 turns it off; near_rays
    // is clamped to [1, 1e6].
    double near_radii = 2.0;
    int near_rays = 512;
    // ... and only a leaf the point sees with at least this form factor, so that a point takes
    // at most 1 / near_min_form_factor second gathers (on a finely tessellated curved surface
    // every neighbour is near, but nearly coplanar: it sends little).
    double near_min_form_factor = 0.01;
    // A split surface at least far_radii of its radii away whose leaves' B differ by at most
    // far_spread of its mean B (the largest channel) is gathered as one sender, with its
    // area-average B, instead of leaf by leaf; near_far_spread in the second gathers, which
    // only need the near geometry right. Both the rays and the sender's shape stay exact; what
    // is lost is the variation of B over it, weighed by a kernel that varies little at that
    // distance. On the Cornell box (--sharp, eps 0.03, 300 probes) this cut the gather with
    // near senders re-gathered from 0.65 s to 0.21-0.28 s, about what the plain gather took,
    // with the RMS error unchanged (1.76-1.81% against 1.83%, the noise of the rays).
    // far_radii <= 0 turns it off.
    double far_radii = 3.0;
    float far_spread = 0.1f;
    float near_far_spread = 0.5f;
    // Given the irradiance a point expects (irradiance()'s `expected`, e.g. the solver's H
    // there), a cluster at least far_radii of its radii away and wholly in front of the point is
    // gathered as one oriented sender when it brings at most cluster_share of that H: its
    // triangles' B A binned by the major axis of their normals (6 bins), each bin sending
    // max(0, sum B A n . u) toward direction u, from the cluster's centroid. Exact for
    // axis-aligned surfaces at the centroid; the error is the far-field one of the solver's own
    // cluster links (6% at 3 radii from a lamp), which is why only clusters that bring little
    // are. Its rays go to points on its triangles. 0 turns it off.
    double cluster_share = 0.0;
    // The solve's links (not owned; null: none; RadiositySettings::keep_links). A point given
    // the leaf it lies on then walks from the senders linked to that leaf and its ancestors, the
    // solver's partition of what lights it, instead of from the root, and takes each as it is:
    // the solver's oracle chose its level for a receiver that holds the point. Only near the
    // point does it go further down: a split surface within near_radii to its leaves (which are
    // re-gathered, above), a cluster to its children unless cluster_share takes it as one.
    // far_spread plays no part then.
    // Why: the walk from the root visits every lit leaf in front of the point, so gathering at
    // every vertex of a scene would cost vertices times leaves (vertex_gather.cpp has figures).
    const SolvedLinks* links = nullptr;
};

class FinalGather {
public:
    // All references must outlive this object. `solution` is the solve over `scene` (its
    // element hierarchy refers to it). visibility may be null (nothing blocks anything); sky
    // may be null (no sky).
    FinalGather(const Scene& scene, const RadiositySolution& solution, const Visibility* visibility,
                const Sky* sky, const FinalGatherSettings& settings = {});

    // H at point x on scene triangle `triangle` (on its front side, normal = its front normal).
    // `index` decorrelates points (a probe's number). `expected`: roughly the H expected there
    // (FinalGatherSettings::cluster_share; 0 = none). `leaf`: the solution's leaf element that
    // holds x, if known (FinalGatherSettings::links).
    Vec3f irradiance(Vec3f x, uint32_t triangle, uint64_t index, float expected = 0.0f,
                     uint32_t leaf = ElementHierarchy::kNone) const;

    // The element of the solution that holds element e of `extended`, a copy of its hierarchy
    // whose leaves may have been split since (output refinement): e or an ancestor.
    uint32_t solved_element(const ElementHierarchy& extended, uint32_t e) const {
        while (e != ElementHierarchy::kNone && e >= geometry_.size()) e = extended.parent(e);
        return e;
    }

    // Shadow rays traced so far, and senders gathered from (all threads, second gathers too).
    size_t rays() const;
    size_t senders() const { return senders_.load(std::memory_order_relaxed); }
    // Near leaves re-gathered at their centroid (FinalGatherSettings::near_radii), each once.
    size_t regathers() const { return regathers_.load(std::memory_order_relaxed); }

private:
    // The gather at x; near senders re-gathered when regather_near.
    Vec3f gather(Vec3f x, uint32_t triangle, uint64_t index, int ray_budget, bool regather_near,
                 float expected, uint32_t leaf) const;
    // Leaf e's B with its irradiance gathered at its centroid (FinalGatherSettings::near_radii),
    // computed once per element and kept for the other points near it.
    Vec3f regathered_radiosity(uint32_t e) const;
    Vec3f regather(uint32_t e) const;
    // Whether x (on `triangle`) sees leaf e's centroid, in front of its tangent plane and
    // unoccluded: a floor leaf that reaches under a block is not re-gathered in the dark
    // beneath it for a point on the block's face (measured: -35% became -59% at such a point).
    bool sees(Vec3f x, uint32_t triangle, uint32_t e) const;
    // Whether surface element e is at least `radii` of its radii (the largest centroid-to-corner
    // distance) from x: a plain distance test, in units of the sender's own size.
    bool at_least_radii_away(uint32_t e, Vec3f x, double radii) const;

    const Scene& scene_;
    const RadiositySolution& solution_;
    const Visibility* visibility_;
    DirectLight direct_;
    FinalGatherSettings settings_;
    std::vector<float> spread_;  // per element: relative spread of its leaves' B
    // Per cluster (element ids below the tree's node count; empty rows for its leaves): sum of
    // B A n over its triangles, per normal bin (+x, -x, +y, -y, +z, -z) and channel.
    struct ClusterMoments {
        std::array<std::array<Vec3f, 3>, 6> moment;  // [bin][channel]
    };
    std::vector<ClusterMoments> cluster_moments_;
    // The light (W/m^2 per channel, before visibility) cluster c sends to x with normal n.
    Vec3f cluster_irradiance(uint32_t c, Vec3f x, Vec3f n) const;
    mutable std::atomic<size_t> rays_{0}, senders_{0}, regathers_{0};
    // Per element, its re-gathered B once known: kRegatherNone, kRegatherBusy (one thread is
    // computing it; the others wait) or kRegatherDone.
    static constexpr uint8_t kRegatherNone = 0, kRegatherBusy = 1, kRegatherDone = 2;
    mutable std::vector<std::atomic<uint8_t>> regather_state_;
    mutable std::vector<Vec3f> regathered_;
    struct ElementGeometry {
        Bounds3f bounds;
        Vec3f centroid;
        float radius2 = 0.0f;  // surfaces: the largest squared centroid-to-corner distance
        PreparedTriangle triangle;  // surfaces: the sender for form factors
    };
    std::vector<ElementGeometry> geometry_;  // per element
};

}  // namespace clusterbake
