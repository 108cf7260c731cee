#include "clusterbake/final_gather.h"

#include <algorithm>
#include <cmath>

#include "clusterbake/form_factor.h"
#include "clusterbake/sampling.h"

namespace clusterbake {
namespace {

// One sender's unoccluded contribution F(x -> q) * B_q, and its share of the ray budget.
struct Share {
    uint32_t element;
    Vec3f irradiance;
    double weight;  // sum of the channels
};

// Whether every point of box b lies on or behind the plane through x with normal n.
bool behind(const Bounds3f& b, Vec3f x, Vec3f n) {
    // The box corner farthest along n.
    const Vec3f far{n.x > 0 ? b.upper.x : b.lower.x, n.y > 0 ? b.upper.y : b.lower.y,
                    n.z > 0 ? b.upper.z : b.lower.z};
    return dot(far - x, n) <= 0.0f;
}

}  // namespace

FinalGather::FinalGather(const Scene& scene, const RadiositySolution& solution,
                         const Visibility* visibility, const Sky* sky,
                         const FinalGatherSettings& settings)
    : scene_(scene), solution_(solution), visibility_(visibility),
      // Without a sky, DirectLight's escape directions only feed the solver's normalisation.
      direct_(scene, sky, visibility,
              sky && sky->emits() ? std::clamp(settings.sky_samples, 1, 4096) : 1),
      settings_(settings) {
    settings_.rays = std::clamp(settings_.rays, 1, 1'000'000);
}

size_t FinalGather::rays() const { return rays_.load(std::memory_order_relaxed); }

Vec3f FinalGather::irradiance(Vec3f x, uint32_t triangle, uint64_t index) const {
    const ElementHierarchy& elements = solution_.elements;
    const Vec3f n = scene_.normal[triangle];

    // Unoccluded pass over the element tree, skipping what cannot send light to x.
    std::vector<Share> shares;
    std::vector<uint32_t> stack{0};
    double total = 0.0;
    while (!stack.empty()) {
        const uint32_t e = stack.back();
        stack.pop_back();
        if (max_component(solution_.radiosity[e]) <= 0.0f) continue;  // nothing lit below
        if (behind(elements.bounds(e), x, n)) continue;
        if (const uint32_t k = elements.child_count(e); k > 0) {
            for (uint32_t i = 0; i < k; ++i) stack.push_back(elements.child(e, i));
            continue;
        }
        if (elements.triangle(e) == triangle) continue;  // a plane sees nothing of itself
        const std::array<Vec3f, 3>& c = elements.corners(e);
        const double f =
            point_to_triangle_form_factor(x, n, c[0], c[1], c[2], Sidedness::kOneSided);
        if (!(f > 0.0)) continue;
        const Vec3f h = solution_.radiosity[e] * float(f);
        const double w = double(h.x) + h.y + h.z;
        shares.push_back({e, h, w});
        total += w;
    }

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
    const double budget = settings_.rays;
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
        // Kernel 0 at every point (grazing): fall back to the plain fraction.
        const double fraction = all > 0.0 ? seen / all : 0.0;
        out += shares[i].irradiance * float(fraction * weight[i]);
    }
    return out;
}

}  // namespace clusterbake
