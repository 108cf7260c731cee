#include "clusterbake/output_refinement.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <span>
#include <vector>

#include <tbb/parallel_for.h>

#include "clusterbake/probes.h"
#include "clusterbake/sampling.h"

namespace clusterbake {
namespace {

// A leaf of one output object to gather at its centroid.
struct Candidate {
    uint32_t element;
    uint32_t object;
    float interpolated;  // the mesh's H at the leaf's centroid, largest channel
};

}  // namespace

OutputRefinementPass refine_for_output(RadiositySolution& solution, const RefinedMesh& mesh,
                                       const FinalGather& gather,
                                       const OutputRefinementSettings& settings) {
    ElementHierarchy& elements = solution.elements;
    double h_area = 0.0, area = 0.0;
    for (const RefinedObject& r : mesh.objects)
        for (size_t k = 0; k < (r.irradiance.empty() ? 0 : r.triangles.size()); ++k) {
            float h = 0.0f;
            for (uint32_t v : r.triangles[k]) h += max_component(r.irradiance[v]);
            h_area += double(r.area[k]) * h / 3.0;
            area += r.area[k];
        }
    const float floor = area > 0.0 ? float(settings.floor * h_area / area) : 0.0f;
    const float tolerance = float(settings.tolerance);

    std::vector<Candidate> candidates;
    std::vector<uint32_t> order;
    for (uint32_t o = 0; o < mesh.objects.size(); ++o) {
        const RefinedObject& r = mesh.objects[o];
        if (r.irradiance.empty()) continue;
        order.resize(r.triangles.size());
        for (uint32_t k = 0; k < order.size(); ++k) order[k] = k;
        std::stable_sort(order.begin(), order.end(),
                         [&](uint32_t a, uint32_t b) { return r.element[a] < r.element[b]; });
        for (size_t i = 0; i < order.size();) {
            const uint32_t e = r.element[order[i]];
            size_t end = i;
            float lo = INFINITY, hi = 0.0f;
            for (; end < order.size() && r.element[order[end]] == e; ++end)
                for (uint32_t v : r.triangles[order[end]]) {
                    const float h = max_component(r.irradiance[v]);
                    lo = std::min(lo, h);
                    hi = std::max(hi, h);
                }
            const bool can_split = elements.is_surface(e) && elements.child_count(e) == 0 &&
                                   elements.level(e) + 1 < kMaxRefinedLevel;
            if (can_split && hi - lo > 2.0f * tolerance * std::max(lo, floor)) {
                const std::optional<Vec3f> value = refined_irradiance_at(
                    r, std::span(order).subspan(i, end - i), to_double(elements.centroid(e)));
                candidates.push_back({e, o, max_component(*value)});
            }
            i = end;
        }
    }

    std::vector<uint8_t> split(candidates.size(), 0);
    tbb::parallel_for(size_t(0), candidates.size(), [&](size_t i) {
        const Candidate& c = candidates[i];
        const uint32_t e = c.element;
        const uint64_t index = mix_bits(0x6f75747075745f72ull ^ (uint64_t(c.object) << 32) ^ e);
        const float g = max_component(gather.irradiance(elements.centroid(e), elements.triangle(e),
                                                        index,
                                                        max_component(solution.irradiance[e]),
                                                        gather.solved_element(elements, e)));
        split[i] = std::fabs(g - c.interpolated) > tolerance * std::max(g, floor);
    });

    OutputRefinementPass pass;
    pass.candidates = candidates.size();
    const size_t before = elements.size();
    for (size_t i = 0; i < candidates.size(); ++i)
        if (split[i] && elements.child_count(candidates[i].element) == 0) {
            elements.subdivide(candidates[i].element);
            ++pass.split;
        }
    solution.radiosity.resize(elements.size());
    solution.irradiance.resize(elements.size());
    for (size_t e = before; e < elements.size(); ++e) {
        const uint32_t p = elements.parent(uint32_t(e));
        solution.radiosity[e] = solution.radiosity[p];
        solution.irradiance[e] = solution.irradiance[p];
    }
    return pass;
}

}  // namespace clusterbake
