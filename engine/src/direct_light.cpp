#include "clusterbake/direct_light.h"

#include <algorithm>
#include <cmath>

#include "clusterbake/sampling.h"

namespace clusterbake {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Without a sky, the escape directions are traced in this many groups (see evaluate). On the
// Cornell box of ../shared (--sharp, eps 0.03) the solver's escape rays fell from 864k to 523k,
// with the same leaves enclosed.
constexpr int kEscapeGroups = 4;


}  // namespace

Vec3f punctual_irradiance(const PunctualLight& light, Vec3f x, Vec3f n, float far_distance,
                          Vec3f& shadow_target) {
    const Vec3f power = light.color * light.intensity;
    if (light.type == LightType::kDirectional) {
        const Vec3f to_light = normalize(-light.direction);
        shadow_target = x + to_light * far_distance;
        const float c = dot(n, to_light);
        return c > 0.0f ? power * c : Vec3f{};
    }
    shadow_target = light.position;
    const Vec3f d = light.position - x;
    const float d2 = dot(d, d);
    if (!(d2 > 0.0f)) return {};
    const float dist = std::sqrt(d2);
    const float c = dot(n, d) / dist;
    if (c <= 0.0f) return {};
    float window = 1.0f;
    if (light.range > 0.0f) {
        const float q = dist / light.range;
        window = std::clamp(1.0f - q * q * q * q, 0.0f, 1.0f);
        window *= window;
    }
    if (light.type == LightType::kSpot) {
        const float cos_outer = std::cos(light.outer_cone_angle);
        const float cos_inner = std::cos(light.inner_cone_angle);
        const float cos_a = dot(normalize(light.direction), d * (-1.0f / dist));
        const float t = std::clamp((cos_a - cos_outer) / std::max(1e-3f, cos_inner - cos_outer),
                                   0.0f, 1.0f);
        window *= t * t;
    }
    return power * (c * window / d2);
}

DirectLight::DirectLight(const Scene& scene, const Sky* sky, const Visibility* visibility,
                         int sky_samples)
    : sky_(sky && sky->emits() ? sky : nullptr), visibility_(visibility),
      sky_samples_(sky_samples) {
    for (const PunctualLight& l : scene.lights)
        if (l.intensity > 0.0f && max_component(l.color) > 0.0f) lights_.push_back(l);
    const Bounds3f b = scene.bounds();
    far_ = 4.0f * std::max(length(b.extent()), 1e-30f);
}

DirectLightSample DirectLight::evaluate(const std::array<Vec3f, 3>& corners, Vec3f n,
                                        uint32_t triangle, uint64_t seed) const {
    DirectLightSample out;
    const Triangle t{corners[0], corners[1], corners[2]};
    std::vector<ShadowSegment> segments;
    std::vector<uint8_t> visible;
    auto trace = [&]() -> const std::vector<uint8_t>& {
        visible.assign(segments.size(), 1);
        if (visibility_ && !segments.empty()) visibility_->visible(segments, visible);
        out.rays += segments.size();
        return visible;
    };

    // Punctual lights at the 4 points of the receiver pattern (corners of the spread).
    if (!lights_.empty()) {
        static const std::vector<TriangleSample> pattern = triangle_samples(4);
        std::vector<Vec3f> at_point(pattern.size());
        for (const PunctualLight& light : lights_) {
            segments.clear();
            std::vector<Vec3f> unoccluded(pattern.size());
            for (size_t k = 0; k < pattern.size(); ++k) {
                const Vec3f x = t.point(pattern[k].w0, pattern[k].w1, pattern[k].w2);
                Vec3f target;
                unoccluded[k] = punctual_irradiance(light, x, n, far_, target);
                segments.push_back({x, target, triangle, kNoTriangle});
            }
            const std::vector<uint8_t>& v = trace();
            for (size_t k = 0; k < pattern.size(); ++k)
                if (v[k]) at_point[k] += unoccluded[k];
        }
        float lo = INFINITY, hi = 0.0f;
        for (size_t k = 0; k < pattern.size(); ++k) {
            out.irradiance += at_point[k] * float(pattern[k].weight);
            lo = std::min(lo, max_component(at_point[k]));
            hi = std::max(hi, max_component(at_point[k]));
        }
        out.spread = hi - lo;
    }

    // Sky (and escape) directions: a stratified grid over the cosine-weighted hemisphere,
    // jittered, each from its own uniform point on the element.
    if (visibility_ || sky_) {
        const int side = std::max(1, int(std::lround(std::sqrt(double(sky_samples_)))));
        const int count = side * side;
        Pcg32 rng(seed, 0x5eedu);
        Vec3f tangent, bitangent;
        orthonormal_basis(n, tangent, bitangent);
        segments.clear();
        std::vector<Vec3f> directions;
        directions.reserve(count);
        for (int i = 0; i < side; ++i)
            for (int j = 0; j < side; ++j) {
                const double u1 = (i + rng.next_double()) / side;
                const double u2 = (j + rng.next_double()) / side;
                const double r = std::sqrt(u1), phi = 2.0 * kPi * u2;
                const float lx = float(r * std::cos(phi)), ly = float(r * std::sin(phi));
                const float lz = float(std::sqrt(std::max(0.0, 1.0 - u1)));
                const Vec3f w = normalize(tangent * lx + bitangent * ly + n * lz);
                const TriangleSample p =
                    uniform_triangle_sample(rng.next_double(), rng.next_double());
                const Vec3f x = t.point(p.w0, p.w1, p.w2);
                directions.push_back(w);
                segments.push_back({x, x + w * far_, triangle, kNoTriangle});
            }
        if (!sky_) {
            // Only whether any direction escapes matters then: the directions go in groups
            // that each span the whole grid (every kEscapeGroups-th), and the first group
            // with one that escapes ends the search.
            std::vector<ShadowSegment> all;
            all.swap(segments);
            size_t traced = 0, escaped = 0;
            for (int g = 0; g < kEscapeGroups && escaped == 0; ++g) {
                segments.clear();
                for (int k = g; k < count; k += kEscapeGroups) segments.push_back(all[size_t(k)]);
                for (uint8_t x : trace()) escaped += x;
                traced += segments.size();
            }
            out.escaped = traced > 0 ? float(escaped) / float(traced) : 0.0f;
            return out;
        }
        const std::vector<uint8_t>& v = trace();
        Vec3f sky{};
        size_t escaped = 0;
        for (int k = 0; k < count; ++k) {
            if (!v[k]) continue;
            ++escaped;
            sky += sky_->radiance(directions[k]);
        }
        out.escaped = float(escaped) / float(count);
        // Cosine-weighted directions: each sample estimates pi * L(w) V(w).
        out.irradiance += sky * float(kPi / count);
    }
    return out;
}

}  // namespace clusterbake
