#include "clusterbake/final_gather.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <thread>
#include <vector>

#include <tbb/parallel_for.h>

#include "clusterbake/form_factor.h"
#include "clusterbake/sampling.h"

namespace clusterbake {
namespace {

constexpr float kPiF = 3.14159265f;

// One sender's unoccluded contribution F(x -> q) * B_q, and its share of the ray budget.
struct Share {
    uint32_t element;
    Vec3f irradiance;
    double weight;  // sum of the channels
};

// The corner of box b farthest along n (`farthest`) or against it.
Vec3f corner_along(const Bounds3f& b, Vec3f n, bool farthest) {
    const Vec3f& hi = farthest ? b.upper : b.lower;
    const Vec3f& lo = farthest ? b.lower : b.upper;
    return {n.x > 0 ? hi.x : lo.x, n.y > 0 ? hi.y : lo.y, n.z > 0 ? hi.z : lo.z};
}

// Whether every point of box b lies on or behind the plane through x with normal n.
bool behind(const Bounds3f& b, Vec3f x, Vec3f n) {
    return dot(corner_along(b, n, true) - x, n) <= 0.0f;
}

// Whether every point of box b lies strictly in front of the plane through x with normal n.
bool in_front(const Bounds3f& b, Vec3f x, Vec3f n) {
    return dot(corner_along(b, n, false) - x, n) > 0.0f;
}

// Per split surface element, how far its leaves' B spread: (max - min) / mean of the largest
// channel (infinite for an unlit one); 0 for leaves and clusters (never gathered as one).
std::vector<float> leaf_spreads(const RadiositySolution& solution) {
    const ElementHierarchy& elements = solution.elements;
    std::vector<Vec3f> lo(elements.size()), hi(elements.size());
    std::vector<float> out(elements.size(), 0.0f);
    // Children of a split surface have larger ids than their parent: one pass from the end.
    for (size_t i = elements.size(); i-- > 0;) {
        const uint32_t e = uint32_t(i);
        if (elements.is_cluster(e)) continue;
        const uint32_t k = elements.child_count(e);
        lo[e] = k == 0 ? solution.radiosity[e] : Vec3f(INFINITY);
        hi[e] = k == 0 ? solution.radiosity[e] : Vec3f{};
        for (uint32_t j = 0; j < k; ++j) {
            lo[e] = min(lo[e], lo[elements.child(e, j)]);
            hi[e] = max(hi[e], hi[elements.child(e, j)]);
        }
        const float mean = max_component(solution.radiosity[e]);
        if (k == 0) continue;
        const float spread = max_component(hi[e] - lo[e]);
        out[e] = mean > 0.0f ? spread / mean : INFINITY;
    }
    return out;
}

}  // namespace

FinalGather::FinalGather(const Scene& scene, const RadiositySolution& solution,
                         const Visibility* visibility, const Sky* sky,
                         const FinalGatherSettings& settings)
    : scene_(scene), solution_(solution), visibility_(visibility),
      // Without a sky, DirectLight's escape directions only feed the solver's normalisation.
      direct_(scene, sky, visibility,
              sky && sky->emits() ? std::clamp(settings.sky_samples, 1, 4096) : 1),
      settings_(settings),
      regather_state_(solution.elements.size()), regathered_(solution.elements.size()),
      geometry_(solution.elements.size()) {
    spread_ = leaf_spreads(solution);
    // Every point's walk asks these of many elements: once per element here.
    const ElementHierarchy& elements = solution.elements;
    tbb::parallel_for(size_t(0), elements.size(), [&](size_t i) {
        const uint32_t e = uint32_t(i);
        ElementGeometry& g = geometry_[e];
        g.bounds = elements.bounds(e);
        g.centroid = elements.centroid(e);
        if (elements.is_surface(e)) {
            const std::array<Vec3f, 3>& c = elements.corners(e);
            for (const Vec3f& v : c)
                g.radius2 = std::max(g.radius2, dot(v - g.centroid, v - g.centroid));
            g.triangle = prepare_triangle(c[0], c[1], c[2]);
        } else {
            const Vec3f half = g.bounds.extent() * 0.5f;
            g.radius2 = dot(half, half);
        }
    });
    if (settings_.cluster_share > 0.0) {
        const ClusterTree& tree = elements.tree();
        cluster_moments_.resize(tree.node_count());
        tbb::parallel_for(size_t(0), tree.node_count(), [&](size_t c) {
            if (tree.is_leaf(uint32_t(c))) return;
            ClusterMoments& m = cluster_moments_[c];
            const ClusterNode& node = tree.nodes[c];
            for (uint32_t p = node.first_triangle; p < node.first_triangle + node.triangle_count;
                 ++p) {
                const uint32_t t = tree.triangle_order[p];
                const Vec3f n = scene.normal[t];
                const Vec3f a{std::fabs(n.x), std::fabs(n.y), std::fabs(n.z)};
                const int axis = a.x >= a.y && a.x >= a.z ? 0 : (a.y >= a.z ? 1 : 2);
                const int bin = 2 * axis + (n[axis] < 0.0f ? 1 : 0);
                const Vec3f w = solution.radiosity[elements.element_of_triangle(t)] * scene.area[t];
                for (int k = 0; k < 3; ++k) m.moment[size_t(bin)][size_t(k)] += n * w[k];
            }
        });
    }
    settings_.rays = std::clamp(settings_.rays, 1, 1'000'000);
    settings_.near_rays = std::clamp(settings_.near_rays, 1, 1'000'000);
}

bool FinalGather::at_least_radii_away(uint32_t e, Vec3f x, double radii) const {
    const ElementGeometry& g = geometry_[e];
    return double(dot(g.centroid - x, g.centroid - x)) >= radii * radii * double(g.radius2);
}

Vec3f FinalGather::cluster_irradiance(uint32_t c, Vec3f x, Vec3f n) const {
    const Vec3f to = geometry_[c].centroid - x;
    const float d2 = dot(to, to);
    if (!(d2 > 0.0f)) return {};
    const Vec3f u = to * (-1.0f / std::sqrt(d2));  // from the cluster toward x
    const float receiver_cos = -dot(n, u);
    if (!(receiver_cos > 0.0f)) return {};
    Vec3f intensity{};  // times pi
    for (const std::array<Vec3f, 3>& bin : cluster_moments_[c].moment)
        for (int k = 0; k < 3; ++k) intensity[k] += std::max(0.0f, dot(bin[size_t(k)], u));
    return intensity * (receiver_cos / (kPiF * d2));
}

size_t FinalGather::rays() const { return rays_.load(std::memory_order_relaxed); }

Vec3f FinalGather::irradiance(Vec3f x, uint32_t triangle, uint64_t index, float expected,
                              uint32_t leaf) const {
    return gather(x, triangle, index, settings_.rays, settings_.near_radii > 0.0, expected, leaf);
}

bool FinalGather::sees(Vec3f x, uint32_t triangle, uint32_t e) const {
    const ElementHierarchy& elements = solution_.elements;
    const Vec3f y = geometry_[e].centroid;
    if (!(dot(y - x, scene_.normal[triangle]) > 0.0f)) return false;  // behind x's tangent plane
    if (!visibility_) return true;
    const ShadowSegment segment{x, y, triangle, elements.triangle(e)};
    uint8_t visible = 0;
    visibility_->visible(std::span<const ShadowSegment>(&segment, 1),
                         std::span<uint8_t>(&visible, 1));
    rays_.fetch_add(1, std::memory_order_relaxed);
    return visible != 0;
}

Vec3f FinalGather::regathered_radiosity(uint32_t e) const {
    // The value depends on e alone (its own seed), so whichever point asks first computes it
    // and the rest, and the ray count, are the same for any order and thread count. Measured on
    // the Cornell box with the report's 300 probes: 362 second gathers of 261 elements.
    std::atomic<uint8_t>& state = regather_state_[e];
    uint8_t expected = kRegatherNone;
    if (state.compare_exchange_strong(expected, kRegatherBusy, std::memory_order_acquire)) {
        regathered_[e] = regather(e);
        regathers_.fetch_add(1, std::memory_order_relaxed);
        state.store(kRegatherDone, std::memory_order_release);
        return regathered_[e];
    }
    while (state.load(std::memory_order_acquire) != kRegatherDone) std::this_thread::yield();
    return regathered_[e];
}

Vec3f FinalGather::regather(uint32_t e) const {
    const ElementHierarchy& elements = solution_.elements;
    // Seeded by the element alone: every point near it sees the same re-gathered B.
    const uint64_t index = mix_bits(0x6e6561725f6761ull ^ e);
    const Vec3f h = gather(geometry_[e].centroid, elements.triangle(e), index,
                           settings_.near_rays, false, max_component(solution_.irradiance[e]), e);
    const Vec3f rho = scene_.materials[elements.material(e)].reflectance;
    return max(solution_.radiosity[e] + rho * (h - solution_.irradiance[e]), Vec3f{});
}

Vec3f FinalGather::gather(Vec3f x, uint32_t triangle, uint64_t index, int ray_budget,
                          bool regather_near, float expected, uint32_t leaf) const {
    const ElementHierarchy& elements = solution_.elements;
    const Vec3f n = scene_.normal[triangle];
    const Vec3d x_double = to_double(x), n_double = normalize(to_double(n));
    const float far_spread = regather_near ? settings_.far_spread : settings_.near_far_spread;

    // Unoccluded pass over the element tree, skipping what cannot send light to x. It starts
    // from the root, or, given the solve's links and x's leaf, from the senders linked to the
    // leaf and its ancestors (FinalGatherSettings::links).
    std::vector<Share> shares;
    std::vector<uint32_t> stack;
    const bool linked = settings_.links && leaf < geometry_.size();
    if (linked) {
        for (uint32_t r = leaf; r != ElementHierarchy::kNone; r = elements.parent(r))
            for (size_t i = 0, k = linked_sender_count(*settings_.links, r); i < k; ++i)
                stack.push_back(linked_sender(*settings_.links, r, i));
    } else {
        stack.push_back(0);
    }
    double total = 0.0;
    while (!stack.empty()) {
        const uint32_t e = stack.back();
        stack.pop_back();
        if (max_component(solution_.radiosity[e]) <= 0.0f) continue;  // nothing lit below
        if (behind(geometry_[e].bounds, x, n)) continue;
        const bool surface = elements.is_surface(e);
        // A plane sees nothing of itself (the whole subtree of x's own triangle).
        if (surface && elements.triangle(e) == triangle) continue;
        const uint32_t k = elements.child_count(e);
        // A split surface taken as one sender: a linked one beyond near_radii, else a far and
        // evenly lit one (FinalGatherSettings::far_radii).
        bool as_one = k > 0 && surface &&
                      (linked ? at_least_radii_away(e, x, settings_.near_radii)
                              : settings_.far_radii > 0.0 && spread_[e] <= far_spread &&
                                    at_least_radii_away(e, x, settings_.far_radii));
        // A far cluster that brings little, as one oriented sender (FinalGatherSettings::
        // cluster_share).
        if (!surface && !cluster_moments_.empty() && expected > 0.0f &&
            at_least_radii_away(e, x, settings_.far_radii) && in_front(geometry_[e].bounds, x, n)) {
            const Vec3f h = cluster_irradiance(e, x, n);
            if (max_component(h) <= settings_.cluster_share * double(expected)) {
                const double w = double(h.x) + h.y + h.z;
                if (w > 0.0) {
                    shares.push_back({e, h, w});
                    total += w;
                }
                continue;
            }
        }
        if (k > 0 && !as_one) {
            for (uint32_t i = 0; i < k; ++i) stack.push_back(elements.child(e, i));
            continue;
        }
        const double f = point_to_triangle_form_factor(x_double, n_double, geometry_[e].triangle,
                                                       Sidedness::kOneSided,
                                                       FarSenders::kFarQuadrature);
        if (!(f > 0.0)) continue;
        const bool near = regather_near && k == 0 && f >= settings_.near_min_form_factor &&
                          !at_least_radii_away(e, x, settings_.near_radii) &&
                          sees(x, triangle, e);
        const Vec3f h = (near ? regathered_radiosity(e) : solution_.radiosity[e]) * float(f);
        const double w = double(h.x) + h.y + h.z;
        shares.push_back({e, h, w});
        total += w;
    }

    senders_.fetch_add(shares.size(), std::memory_order_relaxed);
    Vec3f out = direct_.evaluate({x, x, x}, n, triangle, mix_bits(settings_.seed ^ index)).irradiance;
    if (!(total > 0.0)) return out;
    if (!visibility_) {
        for (const Share& s : shares) out += s.irradiance;
        return out;
    }

    // Rays in proportion to the shares, by systematic sampling (one random offset for the whole
    // point): walking the shares in tree order, an element gets one ray for each point of the
    // grid offset + 1, 2, ... that falls in its stretch [cum, cum + m) of the expected counts.
    // An element with m >= 1 thus always gets floor(m) or ceil(m) rays, one with m < 1 a ray
    // with probability m (and the weight 1 / m); the fixed total and the spatial order of the
    // walk stratify the small ones. An element's visibility is the kernel-weighted visible
    // fraction of its rays, sum K v / sum K with K = cos_x cos_y / r^2 at each ray's point:
    // the plain fraction would weigh a partly hidden element's far and near parts alike (20%
    // low in a penumbra, measured against the closed form).
    const double budget = ray_budget;
    Pcg32 rng(mix_bits(settings_.seed ^ (index * 0x9e3779b97f4a7c15ull)), 0x9a7e);
    const double offset = rng.next_double();
    struct Ray {
        uint32_t share;
        float kernel;
    };
    std::vector<ShadowSegment> segments;
    std::vector<Ray> rays;
    std::vector<float> weight(shares.size(), 0.0f);  // of the share's visible fraction
    double cum = 0.0;
    for (uint32_t i = 0; i < shares.size(); ++i) {
        const Share& s = shares[i];
        const double m = budget * s.weight / total;
        const double lo = cum;
        cum += m;
        const int count = int(std::ceil(cum - offset) - std::ceil(lo - offset));
        if (count <= 0) continue;
        weight[i] = m >= 1.0 ? 1.0f : float(1.0 / m);
        if (elements.is_cluster(s.element)) {
            // A cluster gathered as one: each ray to a point on one of its triangles that face
            // x (a ray to one facing away has no kernel), the triangles stratified along the
            // cluster's order (spatially coherent), a few tries each.
            const ClusterNode& node = elements.tree().nodes[s.element];
            for (int k = 0; k < count; ++k) {
                uint32_t st = kNoTriangle;
                for (int attempt = 0; attempt < 8 && st == kNoTriangle; ++attempt) {
                    const double u = attempt == 0 ? (k + rng.next_double()) / count
                                                  : rng.next_double();
                    const uint32_t p =
                        node.first_triangle +
                        std::min(node.triangle_count - 1, uint32_t(u * node.triangle_count));
                    const uint32_t candidate = elements.tree().triangle_order[p];
                    if (dot(scene_.normal[candidate], x - scene_.p0[candidate]) > 0.0f)
                        st = candidate;
                }
                if (st == kNoTriangle) st = elements.tree().triangle_order[node.first_triangle];
                const TriangleSample q = uniform_triangle_sample(rng.next_double(), rng.next_double());
                const Vec3f y = scene_.p0[st] * q.w0 + scene_.p1[st] * q.w1 + scene_.p2[st] * q.w2;
                const Vec3f d = y - x;
                const float r2 = dot(d, d);
                const float kernel =
                    r2 > 0.0f ? std::max(0.0f, dot(n, d)) *
                                    std::max(0.0f, -dot(scene_.normal[st], d)) / (r2 * r2)
                              : 0.0f;
                segments.push_back({x, y, triangle, st});
                rays.push_back({i, kernel});
            }
            continue;
        }
        const std::array<Vec3f, 3>& c = elements.corners(s.element);
        const Triangle t{c[0], c[1], c[2]};
        const Vec3f ns = elements.normal(s.element);
        // Stratified over the element along u1 of the uniform triangle map.
        for (int k = 0; k < count; ++k) {
            const TriangleSample p =
                uniform_triangle_sample((k + rng.next_double()) / count, rng.next_double());
            const Vec3f y = t.point(p.w0, p.w1, p.w2);
            const Vec3f d = y - x;
            const float r2 = dot(d, d);
            const float kernel =
                r2 > 0.0f ? std::max(0.0f, dot(n, d)) * std::max(0.0f, -dot(ns, d)) / (r2 * r2)
                          : 0.0f;
            segments.push_back({x, y, triangle, elements.triangle(s.element)});
            rays.push_back({i, kernel});
        }
    }
    std::vector<uint8_t> visible(segments.size(), 0);
    for (size_t begin = 0; begin < segments.size(); begin += 64) {
        const size_t end = std::min(segments.size(), begin + 64);
        visibility_->visible(std::span<const ShadowSegment>(segments.data() + begin, end - begin),
                             std::span<uint8_t>(visible.data() + begin, end - begin));
    }
    rays_.fetch_add(segments.size(), std::memory_order_relaxed);
    // Rays of one share are contiguous.
    for (size_t k = 0; k < rays.size();) {
        const uint32_t i = rays[k].share;
        double seen = 0.0, all = 0.0;
        size_t count = 0;
        for (; k < rays.size() && rays[k].share == i; ++k, ++count) {
            all += rays[k].kernel;
            if (visible[k]) seen += rays[k].kernel;
        }
        // Kernel 0 at every point (grazing): nothing of the sender is seen. (The plain fraction
        // instead raised zfight's GLB error from 0.98% to 2.3%: its coincident copies.)
        const double fraction = all > 0.0 ? seen / all : 0.0;
        out += shares[i].irradiance * float(fraction * weight[i]);
    }
    return out;
}

}  // namespace clusterbake
