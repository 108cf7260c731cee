#include "clusterbake/vertex_gather.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cstring>
#include <mutex>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "clusterbake/sampling.h"

namespace clusterbake {
namespace {

constexpr float kPi = 3.14159265f;
// How far a vertex copy at a jump of light moves toward its own triangles' centroid before it
// gathers: enough to be on its side of the jump, little enough to stay near the vertex.
constexpr float kSplitInset = 0.25f;
// Every other vertex moves this little toward them: a vertex on a room's edge lies in the plane
// of the wall beside it, where every shadow ray toward the wall skims along it and weighs
// nothing (form_factor's kernel is 0 there), so the wall would count as unseen.
constexpr float kInset = 0.01f;
// Adjacent triangles whose solver normals agree this closely gather as one plane.
constexpr float kSamePlane = 0.9999f;

// Per vertex, the triangles that use it (compressed rows).
struct Adjacency {
    std::vector<uint32_t> first;  // vertex_count + 1 offsets into triangles
    std::vector<uint32_t> triangles;
};

Adjacency adjacency(const RefinedObject& r) {
    Adjacency a;
    a.first.assign(r.vertices.size() + 1, 0);
    for (const auto& t : r.triangles)
        for (uint32_t v : t) ++a.first[v + 1];
    for (size_t v = 0; v < r.vertices.size(); ++v) a.first[v + 1] += a.first[v];
    a.triangles.resize(a.first.back());
    std::vector<uint32_t> next(a.first.begin(), a.first.end() - 1);
    for (uint32_t i = 0; i < r.triangles.size(); ++i)
        for (uint32_t v : r.triangles[i]) a.triangles[next[v]++] = i;
    return a;
}

// Whether each vertex is one of the copies made where the light jumps (refined_mesh.h, step 4):
// they share their identity (source vertices, weights and side). Vertices that only share a
// position (a hard edge or a UV seam of the input) are distinct surfaces, gathered as any other.
std::vector<uint8_t> jump_copies(const RefinedObject& r) {
    std::vector<uint32_t> order(r.vertices.size());
    for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
    auto key = [&](uint32_t v) { return r.vertices[v].identity(); };
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key(a) < key(b); });
    std::vector<uint8_t> copy(r.vertices.size(), 0);
    for (size_t i = 1; i < order.size(); ++i)
        if (key(order[i]) == key(order[i - 1])) copy[order[i]] = copy[order[i - 1]] = 1;
    return copy;
}

}  // namespace

size_t VertexValueCache::KeyHash::operator()(const Key& k) const {
    uint64_t h = 0x9e3779b97f4a7c15ull;
    const auto& [source, weight, back] = k;
    for (int i = 0; i < 3; ++i) {
        uint64_t w;
        std::memcpy(&w, &weight[size_t(i)], sizeof w);
        h = mix_bits(h ^ source[size_t(i)]) ^ mix_bits(w + uint64_t(i));
    }
    return size_t(h ^ uint64_t(back));
}

const VertexValueCache::Values* VertexValueCache::find(size_t object,
                                                       const RefinedVertex& v) const {
    if (object >= objects_.size()) return nullptr;
    const auto it = objects_[object].find(key(v));
    return it == objects_[object].end() ? nullptr : &it->second;
}

void VertexValueCache::insert(size_t object, const RefinedVertex& v, const Values& values) {
    if (object >= objects_.size()) objects_.resize(object + 1);
    objects_[object].emplace(key(v), values);
}

FinalGatherSettings vertex_gather_settings(int rays, const SolvedLinks* links) {
    FinalGatherSettings s;
    s.rays = rays;
    // Measured on ../shared's subpass scene under a sky at eps 0.3 (112k vertices, no output
    // refinement, 2 cores): 61 s from the root with sender and cluster budgets, 52 s from the
    // links; with output refinement the whole bake went from 263 s to 130 s (this and the jump
    // copies found by identity). The GLB's error went down with it: the Cornell box of ../shared
    // (600 probes) 4.97% to 4.39%, the furnished room at eps 0.1 25.3% to 24.3%.
    s.links = links;
    // Far clusters that bring little taken as one: measured on the furnished room at eps 0.03
    // (34k vertices, walking from the root) 23 s without, 10 s with, and with a sender budget
    // for split surfaces (since made unneeded by the links), the GLB's RMS error at 200 probes
    // 24.1% and 25.0%; on the Cornell box of ../shared 5.8% and 6.2%.
    s.cluster_share = 0.02;
    // Half the probes' rays for the second gathers and the sky: zfight (sky) at eps 0.1 kept its
    // GLB error (0.98%) in 80% of the time, the Cornell box at eps 0.03 5.9% (6.2% with 512
    // near rays: within the noise); a quarter (128, 64) raised zfight's to 1.24%.
    s.near_rays = 256;
    s.sky_samples = 128;
    return s;
}

GatherEnd gather_vertex_values(const RadiositySolution& solution, const FinalGather& gather,
                               RefinedMesh& mesh, const Progress* progress,
                               VertexGatherStats* stats,
                               std::optional<std::chrono::steady_clock::time_point> deadline,
                               VertexValueCache* cache, std::array<double, 2> share) {
    using Clock = std::chrono::steady_clock;
    const Scene& solver = solution.elements.scene();
    const Clock::time_point start = Clock::now();
    std::atomic<size_t> gathers{0}, done{0}, cached{0};
    std::mutex report_mutex;
    size_t reported = 0;  // the vertex count of the last progress report
    // A deadline already past ends the gathers before they start.
    std::atomic<bool> out_of_time{deadline && start >= *deadline};
    std::atomic<bool> stop{out_of_time.load()};
    size_t vertices = 0, total = 0;
    for (const RefinedObject& r : mesh.objects)
        if (!r.irradiance.empty()) total += r.vertices.size();
    // The values go to copies, moved into the mesh only once every vertex is gathered.
    std::vector<std::vector<Vec3f>> irradiance(mesh.objects.size()),
        radiosity(mesh.objects.size());
    std::vector<std::vector<uint8_t>> copy_by_object(mesh.objects.size());
    for (size_t o = 0; o < mesh.objects.size() && !stop; ++o) {
        const RefinedObject& r = mesh.objects[o];
        if (r.irradiance.empty()) continue;
        irradiance[o] = r.irradiance;
        radiosity[o] = r.radiosity;
        const Adjacency adjacent = adjacency(r);
        copy_by_object[o] = jump_copies(r);
        const std::vector<uint8_t>& jump_copy = copy_by_object[o];
        const bool with_radiosity = !r.radiosity.empty();
        tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(r.vertices.size()), 64),
                          [&](const tbb::blocked_range<uint32_t>& range) {
            if (stop.load(std::memory_order_relaxed) || (progress && progress->cancelled())) {
                stop = true;
                return;
            }
            struct Plane {
                uint32_t triangle;  // the solver triangle gathered on
                Vec3f centroid_sum;
                float area = 0.0f;
                uint32_t count = 0;
                float expected = 0.0f;  // area-weighted sum of the leaves' H (largest channel)
                uint32_t leaf = 0;        // the element of its largest triangle
                float largest = -1.0f;
            };
            std::vector<Plane> planes;
            for (uint32_t v = range.begin(); v != range.end(); ++v) {
                if (cache && !jump_copy[v])
                    if (const VertexValueCache::Values* known = cache->find(o, r.vertices[v])) {
                        irradiance[o][v] = known->irradiance;
                        if (with_radiosity) radiosity[o][v] = known->radiosity;
                        cached.fetch_add(1, std::memory_order_relaxed);
                        continue;
                    }
                planes.clear();
                for (uint32_t k = adjacent.first[v]; k < adjacent.first[v + 1]; ++k) {
                    const uint32_t i = adjacent.triangles[k];
                    const uint32_t st = solution.elements.triangle(r.element[i]);
                    const Vec3f n = solver.normal[st];
                    auto same = std::find_if(planes.begin(), planes.end(), [&](const Plane& p) {
                        return dot(solver.normal[p.triangle], n) > kSamePlane;
                    });
                    if (same == planes.end()) same = planes.insert(planes.end(), Plane{st, {}});
                    const auto& t = r.triangles[i];
                    same->centroid_sum += (r.vertices[t[0]].position + r.vertices[t[1]].position +
                                           r.vertices[t[2]].position) *
                                          (1.0f / 3.0f);
                    same->area += r.area[i];
                    same->expected += r.area[i] * max_component(solution.irradiance[r.element[i]]);
                    ++same->count;
                    if (r.area[i] > same->largest) {
                        same->largest = r.area[i];
                        same->leaf = r.element[i];
                    }
                }
                if (planes.empty()) continue;  // no triangle uses it: keeps its fitted value
                Vec3f h{}, b{};
                float weight = 0.0f;
                for (size_t g = 0; g < planes.size(); ++g) {
                    const Plane& p = planes[g];
                    Vec3f x = r.vertices[v].position;
                    x = x + (p.centroid_sum * (1.0f / float(p.count)) - x) *
                                (jump_copy[v] ? kSplitInset : kInset);
                    const uint64_t index = (uint64_t(o) << 40) ^ (uint64_t(v) << 4) ^ g;
                    const float expected = p.area > 0.0f ? p.expected / p.area : 0.0f;
                    const Vec3f hg =
                        gather.irradiance(x, p.triangle, index, expected,
                                          gather.solved_element(solution.elements, p.leaf));
                    const Material& m = solver.materials[solver.material[p.triangle]];
                    const float w = planes.size() == 1 ? 1.0f : std::max(p.area, 1e-30f);
                    h += hg * w;
                    b += (m.emission * kPi + m.reflectance * hg) * w;
                    weight += w;
                }
                gathers.fetch_add(planes.size(), std::memory_order_relaxed);
                irradiance[o][v] = h * (1.0f / weight);
                if (with_radiosity) radiosity[o][v] = b * (1.0f / weight);
            }
            const size_t finished = done.fetch_add(range.size()) + range.size();
            if (progress) {
                // Batches end on several threads at once: only a count beyond the last one
                // reported is reported, so that the fraction never goes back.
                const std::lock_guard<std::mutex> lock(report_mutex);
                if (finished > reported) {
                    reported = finished;
                    progress->report("gather", share[0] + (share[1] - share[0]) *
                                                              double(finished) / double(total));
                }
            }
            if (deadline && finished < total &&
                start + (Clock::now() - start) * (double(total) / double(finished)) > *deadline) {
                out_of_time = true;
                stop = true;
            }
        });
        vertices += r.vertices.size();
    }
    if (stats) {
        stats->vertices = vertices;
        stats->gathers = gathers.load();
        stats->cached = cached.load();
    }
    if (out_of_time) return GatherEnd::kOutOfTime;
    if (stop) return GatherEnd::kCancelled;
    for (size_t o = 0; o < mesh.objects.size(); ++o) {
        RefinedObject& r = mesh.objects[o];
        if (r.irradiance.empty()) continue;
        r.irradiance = std::move(irradiance[o]);
        r.radiosity = std::move(radiosity[o]);
        if (cache)
            for (size_t v = 0; v < r.vertices.size(); ++v)
                if (!copy_by_object[o][v])
                    cache->insert(o, r.vertices[v],
                                  {r.irradiance[v], r.radiosity.empty() ? Vec3f{} : r.radiosity[v]});
    }
    return GatherEnd::kDone;
}

}  // namespace clusterbake
