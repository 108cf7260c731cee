#include "clusterbake/probes.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <queue>
#include <span>
#include <utility>

#include <tbb/parallel_for.h>

#include "atomic_write.h"
#include "clusterbake/sampling.h"
#include "clusterbake/visibility.h"

namespace clusterbake {
namespace {

double distance2(const Vec3d& a, const Vec3d& b) { return dot(a - b, a - b); }

std::string_view trim(std::string_view s) {
    // '\r' too, so that files written on Windows parse.
    const char* kBlank = " \t\r";
    const size_t first = s.find_first_not_of(kBlank);
    if (first == std::string_view::npos) return {};
    return s.substr(first, s.find_last_not_of(kBlank) - first + 1);
}

// Squared distance from p to box b (0 inside); the box is of float corners, exact in double.
double box_distance2(const Vec3d& p, const Bounds3f& b) {
    double d2 = 0.0;
    for (int k = 0; k < 3; ++k) {
        const double lo = b.lower[k], hi = b.upper[k];
        const double d = p[k] < lo ? lo - p[k] : (p[k] > hi ? p[k] - hi : 0.0);
        d2 += d * d;
    }
    return d2;
}

// Barycentric coordinates of p (on or near the plane of a, b, c) with respect to them, in
// double: the least-squares solution, so a point slightly off the plane projects onto it.
std::array<double, 3> barycentric(const Vec3d& p, const Vec3d& a, const Vec3d& b,
                                  const Vec3d& c) {
    const Vec3d v0 = b - a, v1 = c - a, v2 = p - a;
    const double d00 = dot(v0, v0), d01 = dot(v0, v1), d11 = dot(v1, v1);
    const double d20 = dot(v2, v0), d21 = dot(v2, v1);
    const double denom = d00 * d11 - d01 * d01;
    if (!(denom > 0.0)) return {1.0, 0.0, 0.0};  // degenerate element: any child will do
    const double v = (d11 * d20 - d01 * d21) / denom;
    const double w = (d00 * d21 - d01 * d20) / denom;
    return {1.0 - v - w, v, w};
}

}  // namespace

Expected<std::vector<Probe>> parse_probes(std::string_view text, std::string_view name) {
    std::vector<Probe> probes;
    size_t line_number = 0;
    size_t start = 0;
    while (start < text.size()) {
        const size_t end = std::min(text.find('\n', start), text.size());
        const std::string_view line = trim(text.substr(start, end - start));
        start = end + 1;
        ++line_number;
        if (line.empty() || line.front() == '#') continue;
        auto error = [&](const std::string& what) {
            return Status(StatusCode::kInvalidInput,
                          std::string(name) + ":" + std::to_string(line_number) + ": " + what);
        };
        std::vector<std::string_view> fields;
        for (size_t at = 0;;) {
            const size_t comma = line.find(',', at);
            fields.push_back(trim(line.substr(at, comma == std::string_view::npos
                                                      ? std::string_view::npos
                                                      : comma - at)));
            if (comma == std::string_view::npos) break;
            at = comma + 1;
        }
        if (fields.size() != 6)
            return error("expected 6 numbers, got " + std::to_string(fields.size()));
        double v[6];
        for (size_t i = 0; i < 6; ++i) {
            const std::string_view f = fields[i];
            // from_chars rejects a leading '+', which hand-written files may well have.
            const std::string_view digits = f.starts_with('+') ? f.substr(1) : f;
            const auto [ptr, ec] =
                std::from_chars(digits.data(), digits.data() + digits.size(), v[i]);
            if (digits.empty() || ec != std::errc() || ptr != digits.data() + digits.size())
                return error("field " + std::to_string(i + 1) + ": expected a number, got '" +
                             std::string(f) + "'");
            if (!std::isfinite(v[i]))
                return error("field " + std::to_string(i + 1) + ": not finite: '" +
                             std::string(f) + "'");
        }
        Probe p;
        p.position = {v[0], v[1], v[2]};
        const double len = std::sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5]);
        // len can also overflow to inf for huge finite components; neither gives a direction.
        if (!(len > 0.0) || !std::isfinite(len))
            return error("the normal (" + std::string(fields[3]) + ", " +
                         std::string(fields[4]) + ", " + std::string(fields[5]) +
                         ") has no direction");
        p.normal = {v[3] / len, v[4] / len, v[5] / len};
        probes.push_back(p);
    }
    return probes;
}

Expected<std::vector<Probe>> read_probes_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Status(StatusCode::kIoError, path + ": cannot open");
    const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    if (in.bad()) return Status(StatusCode::kIoError, path + ": read error");
    return parse_probes(text, path);
}

Vec3d closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    const Vec3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) return a;  // vertex region a

    const Vec3d bp = p - b;
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) return b;  // vertex region b

    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + ab * (d1 / (d1 - d3));  // edge ab

    const Vec3d cp = p - c;
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) return c;  // vertex region c

    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + ac * (d2 / (d2 - d6));  // edge ac

    const double va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0)  // edge bc
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));

    // Inside the face.
    const double denom = 1.0 / (va + vb + vc);
    const double v = vb * denom, w = vc * denom;
    return a + ab * v + ac * w;
}

bool faces_probe(const Scene& scene, uint32_t t, const Probe& probe) {
    return dot(to_double(scene.normal[t]), probe.normal) > 0.0;
}

std::optional<FacingPoint> nearest_facing_point(const Scene& scene, const ClusterTree& tree,
                                                const Probe& probe) {
    if (tree.empty()) return std::nullopt;
    std::optional<FacingPoint> best;
    double best_d2 = std::numeric_limits<double>::infinity();
    using Entry = std::pair<double, uint32_t>;  // (squared box distance, node)
    std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
    open.push({box_distance2(probe.position, tree.nodes[0].bounds), 0});
    while (!open.empty()) {
        const auto [d2, node] = open.top();
        open.pop();
        // Every node still open is at least this far: nothing closer remains.
        if (d2 >= best_d2) break;
        if (tree.is_leaf(node)) {
            const uint32_t t = tree.leaf_triangle(node);
            if (!faces_probe(scene, t, probe)) continue;
            const Vec3d q =
                closest_point_on_triangle(probe.position, to_double(scene.p0[t]),
                                          to_double(scene.p1[t]), to_double(scene.p2[t]));
            const double q2 = distance2(probe.position, q);
            if (q2 < best_d2) {
                best_d2 = q2;
                best = FacingPoint{t, q, 0.0};
            }
            continue;
        }
        for (const uint32_t child : {tree.left_child(node), tree.right_child(node)}) {
            const double c2 = box_distance2(probe.position, tree.nodes[child].bounds);
            if (c2 < best_d2) open.push({c2, child});
        }
    }
    if (best) best->distance = std::sqrt(best_d2);
    return best;
}

uint32_t leaf_element_at(const ElementHierarchy& elements, uint32_t t, const Vec3d& point) {
    uint32_t e = elements.element_of_triangle(t);
    while (elements.child_count(e) == 4) {
        const std::array<Vec3f, 3>& c = elements.corners(e);
        const std::array<double, 3> l =
            barycentric(point, to_double(c[0]), to_double(c[1]), to_double(c[2]));
        // Corner child k is where the weight of corner k is at least 1/2; the middle child is
        // where all three are below. When none reaches 1/2 yet the point is outside the middle
        // (off the triangle by rounding), the largest weight still picks the nearest child.
        uint32_t k = 3;
        for (uint32_t i = 0; i < 3; ++i)
            if (l[i] >= 0.5) {
                k = i;
                break;
            }
        if (k == 3 && (l[0] < 0.0 || l[1] < 0.0 || l[2] < 0.0)) {
            k = 0;
            for (uint32_t i = 1; i < 3; ++i)
                if (l[i] > l[k]) k = i;
        }
        e = elements.child(e, k);
    }
    return e;
}

Vec3f probe_irradiance(const RadiositySolution& solution, uint32_t triangle, const Vec3d& point) {
    return solution.irradiance[leaf_element_at(solution.elements, triangle, point)];
}

namespace {

// Each probe's nearest facing point, then value(i, point) for it: an optional, empty when the
// probe has no value there. Probes without one are NaN and counted as unmatched. Each probe is
// independent (and a gather seeds by its index): the same values on any thread count.
template <class Value>
ProbeResults at_facing_points(const Scene& scene, const ClusterTree& tree,
                              const std::vector<Probe>& probes, const Value& value) {
    ProbeResults out;
    out.irradiance.assign(probes.size(), Vec3f(std::numeric_limits<float>::quiet_NaN()));
    std::vector<uint8_t> matched(probes.size(), 0);
    tbb::parallel_for(size_t(0), probes.size(), [&](size_t i) {
        const std::optional<FacingPoint> hit = nearest_facing_point(scene, tree, probes[i]);
        if (!hit) return;
        const std::optional<Vec3f> h = value(i, *hit);
        if (!h) return;
        matched[i] = 1;
        out.irradiance[i] = *h;
    });
    out.unmatched = size_t(std::count(matched.begin(), matched.end(), uint8_t(0)));
    return out;
}

}  // namespace

ProbeResults evaluate_probes(const Scene& scene, const ClusterTree& tree,
                             const RadiositySolution& solution, const std::vector<Probe>& probes,
                             const FinalGather* gather) {
    return at_facing_points(scene, tree, probes, [&](size_t i, const FacingPoint& hit) {
        const Vec3f x{float(hit.point.x), float(hit.point.y), float(hit.point.z)};
        return std::optional<Vec3f>(gather ? gather->irradiance(x, hit.triangle, i)
                                           : probe_irradiance(solution, hit.triangle, hit.point));
    });
}

ProbeResults evaluate_probes_on_refined_mesh(const Scene& scene, const ClusterTree& tree,
                                             const RadiositySolution& solution,
                                             const RefinedMesh& refined,
                                             const std::vector<Probe>& probes,
                                             std::span<const uint32_t> other_side) {
    // Refined triangles by the leaf they show, in CSR form; a leaf lies in one input triangle,
    // so in one object.
    const size_t element_count = solution.elements.size();
    std::vector<uint32_t> first(element_count + 1, 0), object_of(element_count, 0);
    for (uint32_t o = 0; o < refined.objects.size(); ++o)
        for (uint32_t e : refined.objects[o].element)
            if (e < element_count) {
                ++first[e + 1];
                object_of[e] = o;
            }
    for (size_t e = 0; e < element_count; ++e) first[e + 1] += first[e];
    std::vector<uint32_t> shown(first.back());
    std::vector<uint32_t> fill(first.begin(), first.end() - 1);
    for (const RefinedObject& object : refined.objects)
        for (uint32_t t = 0; t < object.element.size(); ++t)
            if (object.element[t] < element_count) shown[fill[object.element[t]]++] = t;

    return at_facing_points(scene, tree, probes, [&](size_t, const FacingPoint& hit) {
        uint32_t leaf = leaf_element_at(solution.elements, hit.triangle, hit.point);
        if (first[leaf] == first[leaf + 1] && hit.triangle < other_side.size() &&
            other_side[hit.triangle] != kNoTriangle)
            leaf = leaf_element_at(solution.elements, other_side[hit.triangle], hit.point);
        return refined_irradiance_at(
            refined.objects[object_of[leaf]],
            std::span(shown).subspan(first[leaf], first[leaf + 1] - first[leaf]), hit.point);
    });
}

std::optional<Vec3f> refined_irradiance_at(const RefinedObject& object,
                                           std::span<const uint32_t> triangles,
                                           const Vec3d& point) {
    // The triangle that holds the point best: the largest smallest barycentric coordinate
    // (inside if >= 0; the nearest when rounding puts it outside).
    double best = -INFINITY;
    Vec3f value{};
    for (const uint32_t t : triangles) {
        const std::array<uint32_t, 3>& v = object.triangles[t];
        const auto corner = [&](int c) { return to_double(object.vertices[v[c]].position); };
        std::array<double, 3> w = barycentric(point, corner(0), corner(1), corner(2));
        const double inside = std::min({w[0], w[1], w[2]});
        if (!(inside > best)) continue;
        best = inside;
        for (double& x : w) x = std::clamp(x, 0.0, 1.0);
        const double sum = w[0] + w[1] + w[2];
        value = {};
        for (int c = 0; c < 3; ++c)
            value += max(object.irradiance[v[c]], Vec3f{}) * float(w[c] / sum);
    }
    return best == -INFINITY ? std::nullopt : std::optional<Vec3f>(value);
}

std::string format_probe_values(const std::vector<Vec3f>& irradiance) {
    std::string text;
    char line[96];
    for (const Vec3f& h : irradiance) {
        // printf may spell NaN "-nan"; the contract is one spelling.
        if (std::isnan(h.x) || std::isnan(h.y) || std::isnan(h.z)) {
            text += "nan,nan,nan\n";
            continue;
        }
        std::snprintf(line, sizeof line, "%.9g,%.9g,%.9g\n", double(h.x), double(h.y),
                      double(h.z));
        text += line;
    }
    return text;
}

Status write_probe_values(const std::string& path, const std::vector<Vec3f>& irradiance) {
    const std::string text = format_probe_values(irradiance);
    return detail::write_file_atomic(
        path, std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
}

std::vector<Probe> place_probes(const Scene& scene, const std::vector<uint32_t>& sides,
                                const std::vector<uint32_t>& back_sides, int count,
                                uint64_t seed) {
    // Entries [0, n) are the output sides, [n, 2n) the back sides also output: with no back
    // side output, the draws are those over the first n alone.
    const size_t n = scene.triangle_count();
    std::vector<double> cumulative(2 * n);
    double total = 0.0;
    for (int pass = 0; pass < 2 && !(total > 0.0); ++pass) {
        total = 0.0;
        for (size_t i = 0; i < cumulative.size(); ++i) {
            const size_t t = i % n;
            const bool present =
                i < n || (!back_sides.empty() && back_sides[t] != kNoBackSide);
            const Vec3f le = scene.materials[scene.material[t]].emission;
            const bool emissive = std::max({le.x, le.y, le.z}) > 0.0f;
            cumulative[i] = total +=
                (!present || (pass == 0 && emissive)) ? 0.0 : double(scene.area[t]);
        }
    }
    std::vector<Probe> probes;
    if (!(total > 0.0)) return probes;
    Pcg32 rng(seed, /*stream=*/1);
    while (int(probes.size()) < count) {
        const double u = rng.next_double() * total;
        const size_t i =
            std::min<size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), u) -
                                 cumulative.begin(),
                             cumulative.size() - 1);
        const uint32_t t = uint32_t(i % n);
        const TriangleSample w = uniform_triangle_sample(rng.next_double(), rng.next_double());
        const Triangle tri{scene.p0[t], scene.p1[t], scene.p2[t]};
        const Vec3f x = tri.point(w.w0, w.w1, w.w2);
        const bool front = i < n && sides[t] == t;
        const Vec3f normal = front ? scene.normal[t] : -scene.normal[t];
        probes.push_back({to_double(x), to_double(normal)});
    }
    return probes;
}

}  // namespace clusterbake
