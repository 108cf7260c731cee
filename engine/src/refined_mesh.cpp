// The refined output mesh (refined_mesh.h): balanced subdivision and anchoring after Baum,
// Mann, Smith, Winget, "Making radiosity usable: automatic preprocessing and meshing
// techniques for the generation of accurate radiosity solutions" (SIGGRAPH 1991), section 4.
//
// Every cell of the quadtree of an input triangle is a triangle of the uniform level-L grid of
// that triangle (midpoint subdivision generates exactly those), with its corners as integer
// barycentric coordinates over kOne = 2^30. Two facts of that grid do all the neighbour work:
//   - the level-L cell across an inner edge PQ of cell PQR is PQR' with R' = P + Q - R;
//   - a cell is found from any point strictly inside it (its centroid) by descending the tree,
//     each step a comparison of barycentric coordinates against 1/2.
// Edges on the input triangle's boundary continue into the triangles that share the same two
// source vertices, where the same dyadic parameters along the edge give the same grid points.
#include "clusterbake/refined_mesh.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <unordered_map>
#include <utility>

#include "clusterbake/check.h"
#include "clusterbake/vertex_fit.h"

namespace clusterbake {
namespace {

constexpr uint32_t kNone = 0xffffffffu;
constexpr int64_t kOne = int64_t(1) << kMaxRefinedLevel;

using Bary = std::array<int64_t, 3>;  // barycentric coordinates over kOne, in p0, p1, p2 order

Status invalid(std::string message) { return {StatusCode::kInvalidInput, std::move(message)}; }

Bary add(const Bary& a, const Bary& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Bary half_sum(const Bary& a, const Bary& b) {
    // Exact: below kMaxRefinedLevel every corner coordinate is a multiple of 2.
    return {(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2};
}

// Twice the signed area of XYZ in the (lambda0, lambda1) chart, over kOne^2; positive when XYZ
// turns like p0 p1 p2. Differences are < 2^31, so the products fit in int64.
int64_t orientation(const Bary& x, const Bary& y, const Bary& z) {
    return (y[0] - x[0]) * (z[1] - x[1]) - (y[1] - x[1]) * (z[0] - x[0]);
}

struct Cell {
    std::array<Bary, 3> corner;  // in the order of its element's corners a, b, c
    uint32_t first_child = kNone;
    uint32_t element = 0;        // the solver leaf whose value the cell carries
    uint32_t triangle = 0;       // object-local input triangle
    uint32_t level = 0;
};

// A point on the query side of an edge: a cell's centroid, times 3 (integers, sum 3 kOne).
struct Query {
    uint32_t triangle;  // object-local input triangle
    Bary centroid3;
};

// An identity of an output vertex (refined_mesh.h step 4).
struct VertexKey {
    uint32_t kind;  // 0: a source vertex a; 1: on the edge of sources a < b at parameter c
                    // (the weight of b); 2: inside input triangle a, at coordinates (b, c)
    uint32_t a, b, c;
    bool operator==(const VertexKey&) const = default;
};
struct VertexKeyHash {
    size_t operator()(const VertexKey& k) const {
        uint64_t h = k.kind * 0x9E3779B97F4A7C15ull;
        for (uint64_t v : {k.a, k.b, k.c}) h = (h ^ v) * 0x100000001B3ull + (h >> 29);
        return size_t(h);
    }
};

// Steps 1-4 over the triangles of one object, on the side `roots` gives (kNoBackSide: that
// triangle has no surface on this side).
class ObjectRefiner {
public:
    ObjectRefiner(const Scene& scene, const ElementHierarchy& elements,
                  std::span<const uint32_t> roots, std::span<const Vec3f> irradiance,
                  std::span<const Vec3f> radiosity, size_t object)
        : scene_(scene), elements_(elements), roots_(roots), irradiance_(irradiance),
          radiosity_(radiosity), object_(scene.objects[object]) {}

    Status build_trees() {
        const uint32_t first = object_.first_triangle;
        const uint32_t count = object_.triangle_count;
        triangles_.resize(count);
        for (uint32_t i = 0; i < count; ++i) {
            const uint32_t t = first + i;
            Triangle& tri = triangles_[i];
            tri.present = roots_[t] != kNoBackSide;
            if (!tri.present) continue;
            tri.source = scene_.source_vertices[t];
            tri.world = {to_double(scene_.p0[t]), to_double(scene_.p1[t]),
                         to_double(scene_.p2[t])};
            // Triangles with a repeated source index (e.g. hand-made scenes without indices)
            // cannot be identified with anything: their vertices are their own.
            tri.indexed = tri.source[0] != tri.source[1] && tri.source[1] != tri.source[2] &&
                          tri.source[0] != tri.source[2];
            if (Status s = copy_subtree(t, i); !s) return s;
        }
        link_edges();
        return Status::ok();
    }

    // Step 2: no leaf next to a leaf two or more levels finer. A leaf of level L >= 2 needs
    // every level-L cell across its edges to lie in a cell of level >= L - 1; where the leaf
    // there is coarser, that leaf is split (and its children are checked in turn). Splitting
    // only refines, so this reaches the unique least balanced refinement.
    size_t balance() {
        size_t splits = 0;
        std::vector<uint32_t> work;
        for (uint32_t c = 0; c < cells_.size(); ++c)
            if (cells_[c].first_child == kNone) work.push_back(c);
        std::reverse(work.begin(), work.end());
        std::vector<Query> queries;
        while (!work.empty()) {
            const uint32_t c = work.back();
            work.pop_back();
            if (cells_[c].first_child != kNone || cells_[c].level < 2) continue;
            const uint32_t level = cells_[c].level;
            for (int edge = 0; edge < 3; ++edge) {
                neighbours(c, edge, &queries);
                for (const Query& q : queries) {
                    for (;;) {
                        const uint32_t m = locate(q, level - 1);
                        if (cells_[m].level >= level - 1) break;
                        split(m, cells_[m].element);
                        ++splits;
                        for (uint32_t k = 0; k < 4; ++k) work.push_back(cells_[m].first_child + k);
                    }
                }
            }
        }
        return splits;
    }

    // Steps 3 and 4: the triangles and vertices, input triangles in order, leaves depth first.
    Status triangulate(RefinedObject* out, size_t* anchored) {
        std::vector<Query> queries;
        for (uint32_t i = 0; i < triangles_.size(); ++i) {
            if (!triangles_[i].present) continue;
            const uint32_t t = object_.first_triangle + i;
            std::vector<uint32_t> stack = {triangles_[i].root};
            size_t before = out->triangles.size();
            while (!stack.empty()) {
                const uint32_t c = stack.back();
                stack.pop_back();
                if (cells_[c].first_child != kNone) {
                    for (uint32_t k = 4; k-- > 0;) stack.push_back(cells_[c].first_child + k);
                    continue;
                }
                const Cell cell = cells_[c];
                // Edge k is opposite corner k; a hanging midpoint is there when any cell across
                // it is split (the balance allows no deeper split).
                bool mid[3] = {false, false, false};
                for (int edge = 0; edge < 3; ++edge) {
                    neighbours(c, edge, &queries);
                    for (const Query& q : queries)
                        mid[edge] =
                            mid[edge] || cells_[locate(q, cell.level + 1)].level > cell.level;
                }
                const int hanging = int(mid[0]) + int(mid[1]) + int(mid[2]);
                if (hanging > 0) ++*anchored;
                if (Status s = emit_leaf(i, t, cell, mid, hanging, out); !s) return s;
            }
            if (out->triangles.size() - before > 1) out->subdivided = true;
        }
        return Status::ok();
    }

private:
    struct Triangle {
        std::array<uint32_t, 3> source{};
        std::array<Vec3d, 3> world{};
        bool present = true;  // false: the side built has no surface here (kNoBackSide)
        bool indexed = false;
        uint32_t root = 0;                       // its root cell
        std::array<uint32_t, 3> order{};         // root cell corner k = input corner order[k]
        std::array<std::pair<uint32_t, uint32_t>, 3> edge_range{};  // into edge_refs_, per edge
    };
    struct EdgeRef {
        uint64_t key;  // the two source indices, smaller first
        uint32_t triangle;
        uint32_t opposite;  // the input corner opposite the edge
    };

    // Step 1: the element subtree as cells, checked on the way.
    Status copy_subtree(uint32_t t, uint32_t i) {
        const uint32_t root = roots_[t];
        auto loc = [&] {  // built only for a message
            return "root_element_of_triangle[" + std::to_string(t) + "] = " +
                   std::to_string(root);
        };
        if (root >= elements_.size() || !elements_.is_surface(root))
            return invalid(loc() + ": not a surface element");
        // The root's corners are the triangle's, in any order (a back-side twin may be wound
        // the other way); child k of an element sits at its corner k.
        const std::array<Vec3f, 3>& ec = elements_.corners(root);
        const Vec3f p[3] = {scene_.p0[t], scene_.p1[t], scene_.p2[t]};
        Triangle& tri = triangles_[i];
        bool used[3] = {false, false, false};
        for (uint32_t k = 0; k < 3; ++k) {
            uint32_t j = 0;
            while (j < 3 && (used[j] || !(ec[k] == p[j]))) ++j;
            if (j == 3) return invalid(loc() + ": its corners are not the triangle's");
            used[j] = true;
            tri.order[k] = j;
        }
        tri.root = uint32_t(cells_.size());
        Cell rc;
        for (int k = 0; k < 3; ++k) {
            rc.corner[size_t(k)] = {0, 0, 0};
            rc.corner[size_t(k)][tri.order[size_t(k)]] = kOne;
        }
        rc.element = root;
        rc.triangle = i;
        cells_.push_back(rc);
        std::vector<std::pair<uint32_t, uint32_t>> stack = {{root, tri.root}};  // element, cell
        while (!stack.empty()) {
            const auto [e, c] = stack.back();
            stack.pop_back();
            if (elements_.child_count(e) == 0) {
                if (!is_finite(irradiance_[e]) ||
                    (!radiosity_.empty() && !is_finite(radiosity_[e])))
                    return invalid(loc() + ": leaf element " + std::to_string(e) +
                                   " has a non-finite value");
                continue;
            }
            if (cells_[c].level >= kMaxRefinedLevel)
                return invalid(loc() + ": subdivided deeper than " +
                               std::to_string(kMaxRefinedLevel) + " levels");
            split(c, e);
            const uint32_t first = cells_[c].first_child;
            for (uint32_t k = 0; k < 4; ++k) {
                cells_[first + k].element = elements_.child(e, k);
                stack.push_back({elements_.child(e, k), first + k});
            }
        }
        return Status::ok();
    }

    // The 4 midpoint children, in the element order: corner children at a, b, c, then middle.
    void split(uint32_t c, uint32_t element) {
        const Cell parent = cells_[c];
        const Bary &a = parent.corner[0], &b = parent.corner[1], &cc = parent.corner[2];
        const Bary ab = half_sum(a, b), bc = half_sum(b, cc), ca = half_sum(cc, a);
        const std::array<Bary, 3> kids[4] = {{a, ab, ca}, {ab, b, bc}, {ca, bc, cc}, {ab, bc, ca}};
        cells_[c].first_child = uint32_t(cells_.size());
        for (const auto& k : kids) {
            Cell child;
            child.corner = k;
            child.element = element;
            child.triangle = parent.triangle;
            child.level = parent.level + 1;
            cells_.push_back(child);
        }
    }

    // The cell containing the query point: the leaf, or its ancestor at max_level.
    uint32_t locate(const Query& q, uint32_t max_level) const {
        const Triangle& tri = triangles_[q.triangle];
        uint32_t c = tri.root;
        // Coordinates relative to the current cell's corners, scaled to sum S: child k of a
        // cell holds the points with coordinate k > 1/2 (k < 3), else the middle child, and
        // the child's own coordinates follow from its corners being midpoints.
        const int64_t s = 3 * kOne;
        int64_t l0 = q.centroid3[tri.order[0]], l1 = q.centroid3[tri.order[1]],
                l2 = q.centroid3[tri.order[2]];
        while (cells_[c].first_child != kNone && cells_[c].level < max_level) {
            const uint32_t first = cells_[c].first_child;
            if (2 * l0 > s) {
                c = first, l0 = 2 * l0 - s, l1 *= 2, l2 *= 2;
            } else if (2 * l1 > s) {
                c = first + 1, l0 *= 2, l1 = 2 * l1 - s, l2 *= 2;
            } else if (2 * l2 > s) {
                c = first + 2, l0 *= 2, l1 *= 2, l2 = 2 * l2 - s;
            } else {
                const int64_t m0 = s - 2 * l2, m1 = s - 2 * l0, m2 = s - 2 * l1;
                c = first + 3, l0 = m0, l1 = m1, l2 = m2;
            }
        }
        return c;
    }

    // The points (centroids of same-level cells) across edge `edge` (opposite corner `edge`)
    // of cell c: one inside the triangle, or one per input triangle sharing the input edge.
    void neighbours(uint32_t c, int edge, std::vector<Query>* out) const {
        out->clear();
        const Cell& cell = cells_[c];
        const Bary& p = cell.corner[size_t((edge + 1) % 3)];
        const Bary& q = cell.corner[size_t((edge + 2) % 3)];
        const Bary& r = cell.corner[size_t(edge)];
        const Bary reflected = {p[0] + q[0] - r[0], p[1] + q[1] - r[1], p[2] + q[2] - r[2]};
        const uint32_t self = cell.triangle;
        if (reflected[0] >= 0 && reflected[1] >= 0 && reflected[2] >= 0) {
            out->push_back({self, add(add(p, q), reflected)});
            return;
        }
        // PQ lies on the input edge opposite corner i.
        const Triangle& tri = triangles_[self];
        if (!tri.indexed) return;
        uint32_t i = 0;
        while (!(p[i] == 0 && q[i] == 0)) ++i;
        const auto [begin, end] = tri.edge_range[i];
        for (uint32_t n = begin; n < end; ++n) {
            const EdgeRef& ref = edge_refs_[n];
            if (ref.triangle == self && ref.opposite == i) continue;
            const Triangle& other = triangles_[ref.triangle];
            // The same points in the other triangle's coordinates: weights follow the sources.
            Bary p2 = {0, 0, 0}, q2 = {0, 0, 0};
            for (uint32_t k = 0; k < 3; ++k) {
                if (k == i) continue;
                uint32_t j = 0;
                while (other.source[j] != tri.source[k]) ++j;
                p2[j] = p[k];
                q2[j] = q[k];
            }
            // The grid cell on segment UV (U nearer corner j): U - h e_j + h e_o, o opposite.
            const uint32_t o = ref.opposite, j = (o + 1) % 3;
            const Bary& u = p2[j] > q2[j] ? p2 : q2;
            const Bary& v = p2[j] > q2[j] ? q2 : p2;
            const int64_t h = u[j] - v[j];
            Bary w = u;
            w[j] -= h;
            w[o] += h;
            out->push_back({ref.triangle, add(add(u, v), w)});
        }
    }

    // Who shares each input edge: sorted (key, triangle, corner) records, grouped by key.
    void link_edges() {
        for (uint32_t i = 0; i < triangles_.size(); ++i) {
            const Triangle& tri = triangles_[i];
            if (!tri.present || !tri.indexed) continue;
            for (uint32_t k = 0; k < 3; ++k) {
                const uint32_t a = tri.source[(k + 1) % 3], b = tri.source[(k + 2) % 3];
                edge_refs_.push_back(
                    {uint64_t(std::min(a, b)) << 32 | std::max(a, b), i, k});
            }
        }
        std::sort(edge_refs_.begin(), edge_refs_.end(), [](const EdgeRef& x, const EdgeRef& y) {
            return std::tie(x.key, x.triangle, x.opposite) <
                   std::tie(y.key, y.triangle, y.opposite);
        });
        for (uint32_t n = 0; n < edge_refs_.size();) {
            uint32_t end = n;
            while (end < edge_refs_.size() && edge_refs_[end].key == edge_refs_[n].key) ++end;
            for (uint32_t m = n; m < end; ++m)
                triangles_[edge_refs_[m].triangle].edge_range[edge_refs_[m].opposite] = {n, end};
            n = end;
        }
    }

    // One leaf's output triangles (step 3), oriented like the input triangle.
    Status emit_leaf(uint32_t i, uint32_t t, const Cell& cell, const bool mid[3], int hanging,
                     RefinedObject* out) {
        const Bary& a = cell.corner[0];
        const Bary& b = cell.corner[1];
        const Bary& c = cell.corner[2];
        const Bary m[3] = {half_sum(b, c), half_sum(c, a), half_sum(a, b)};  // opposite a, b, c
        std::vector<std::array<Bary, 3>> parts;
        if (hanging == 0) {
            parts.push_back({a, b, c});
        } else if (hanging == 3) {
            parts = {{a, m[2], m[1]}, {m[2], b, m[0]}, {m[1], m[0], c}, {m[2], m[0], m[1]}};
        } else {
            // Rotate the corners to (x, y, z) so that the edges with midpoints are the ones
            // named below; rotations keep the orientation.
            const Bary* corner[3] = {&a, &b, &c};
            if (hanging == 1) {
                int k = 0;  // the edge with the midpoint is opposite corner k: call it xy, z = k
                while (!mid[k]) ++k;
                const Bary& z = *corner[k];
                const Bary& x = *corner[(k + 1) % 3];
                const Bary& y = *corner[(k + 2) % 3];
                parts = {{x, m[k], z}, {m[k], y, z}};
            } else {
                int k = 0;  // the edge without a midpoint is opposite corner k: x = k
                while (mid[k]) ++k;
                const Bary& x = *corner[k];
                const Bary& y = *corner[(k + 1) % 3];
                const Bary& z = *corner[(k + 2) % 3];
                const Bary& mxy = m[(k + 2) % 3];
                const Bary& mzx = m[(k + 1) % 3];
                parts.push_back({x, mxy, mzx});
                // The quad mxy y z mzx along its shorter diagonal (world space), the first on
                // ties: better shaped triangles for the same vertices.
                const Triangle& tri = triangles_[i];
                const double d1 = length(world(tri, mxy) - world(tri, z));
                const double d2 = length(world(tri, y) - world(tri, mzx));
                if (d1 <= d2)
                    parts.insert(parts.end(), {{mxy, y, z}, {mxy, z, mzx}});
                else
                    parts.insert(parts.end(), {{mxy, y, mzx}, {y, z, mzx}});
            }
        }
        for (std::array<Bary, 3>& p : parts) {
            int64_t o = orientation(p[0], p[1], p[2]);
            if (o < 0) std::swap(p[1], p[2]), o = -o;
            CB_CHECK_GT(o, 0);
            std::array<uint32_t, 3> v{};
            for (int k = 0; k < 3; ++k) {
                Expected<uint32_t> id = vertex(i, p[size_t(k)], out);
                if (!id) return id.status();
                v[size_t(k)] = *id;
            }
            out->triangles.push_back(v);
            out->source_triangle.push_back(t);
            out->element.push_back(cell.element);
            out->level.push_back(uint8_t(cell.level));
            // The exact fraction of the input triangle: affine maps keep area ratios.
            const double fraction = double(o) / (double(kOne) * double(kOne));
            out->area.push_back(float(double(scene_.area[t]) * fraction));
        }
        return Status::ok();
    }

    static Vec3d world(const Triangle& tri, const Bary& x) {
        const double w[3] = {double(x[0]) / double(kOne), double(x[1]) / double(kOne),
                             double(x[2]) / double(kOne)};
        return tri.world[0] * w[0] + tri.world[1] * w[1] + tri.world[2] * w[2];
    }

    Expected<uint32_t> vertex(uint32_t i, const Bary& x, RefinedObject* out) {
        const Triangle& tri = triangles_[i];
        const int zeros = int(x[0] == 0) + int(x[1] == 0) + int(x[2] == 0);
        VertexKey key{};
        RefinedVertex v;
        if (tri.indexed && zeros == 2) {
            uint32_t k = 0;
            while (x[k] != kOne) ++k;
            key = {0, tri.source[k], 0, 0};
            v.source = {tri.source[k], tri.source[k], tri.source[k]};
            v.weight = {1.0, 0.0, 0.0};
            v.position = to_float(tri.world[k]);
        } else if (tri.indexed && zeros == 1) {
            uint32_t z = 0;
            while (x[z] != 0) ++z;
            uint32_t lo = (z + 1) % 3, hi = (z + 2) % 3;
            if (tri.source[lo] > tri.source[hi]) std::swap(lo, hi);
            key = {1, tri.source[lo], tri.source[hi], uint32_t(x[hi])};
            v.source = {tri.source[lo], tri.source[hi], tri.source[lo]};
            v.weight = {double(x[lo]) / double(kOne), double(x[hi]) / double(kOne), 0.0};
            v.position = to_float(tri.world[lo] * v.weight[0] + tri.world[hi] * v.weight[1]);
        } else {
            key = {2, object_.first_triangle + i, uint32_t(x[0]), uint32_t(x[1])};
            v.source = tri.source;
            for (int k = 0; k < 3; ++k) v.weight[size_t(k)] = double(x[size_t(k)]) / double(kOne);
            v.position = to_float(world(tri, x));
        }
        const auto [it, inserted] = ids_.try_emplace(key, uint32_t(out->vertices.size()));
        if (inserted) {
            if (out->vertices.size() >= size_t(kNone))
                return Status(StatusCode::kTooLarge,
                              "scene object \"" + object_.name + "\": 2^32 refined vertices");
            out->vertices.push_back(v);
        }
        return it->second;
    }

    static Vec3f to_float(Vec3d p) { return {float(p.x), float(p.y), float(p.z)}; }

private:
    const Scene& scene_;
    const ElementHierarchy& elements_;
    std::span<const uint32_t> roots_;
    std::span<const Vec3f> irradiance_, radiosity_;
    const SceneObject& object_;
    std::vector<Triangle> triangles_;
    std::vector<Cell> cells_;
    std::vector<EdgeRef> edge_refs_;
    std::unordered_map<VertexKey, uint32_t, VertexKeyHash> ids_;
};

// Step 4, at jumps of the light: where the light jumps between the leaves around a vertex (the
// outline of a lamp hanging just below a ceiling, a contact shadow), one shared vertex blurs the
// jump over every triangle that touches it, and the L2 fit overshoots beside it (a probe on the
// ceiling 2 cm from the Cornell box's lamp read 4.9 times the reference). Such a vertex is split
// into copies at the same position, one per group of its triangles whose values are alike: sorted
// by the value's largest channel, a group ends where the next value is more than kJumpRatio times
// the last and more than the floor above it. The copies share the position bit for bit, so the mesh
// stays watertight; only the values are discontinuous there. Measured on the Cornell box of
// ../shared (report's 300 probes read off the refined mesh against a 65536-path reference, eps 0.05
// / 0.01): without splits 20.7% / 27.1% RMS; ratio 1.5: 12.8% / 8.8%; 2: 13.3% / 9.5%; 3: 13.5% /
// 9.2%; 5: 19.0% / 24.3%. At 1.5 the element outlines of the boxes' contact shadows show as teeth
// in the preview; at 3 they do not.
constexpr float kJumpRatio = 3.0f;
// The floor, relative to the area-weighted mean of the leaves' values: differences among dark
// leaves below it are noise, not edges.
constexpr float kJumpFloor = 0.05f;

float mean_leaf_value(const ElementHierarchy& elements, std::span<const Vec3f> values) {
    double sum = 0, area = 0;
    for (uint32_t e = 0; e < elements.size(); ++e)
        if (elements.is_surface(e) && elements.child_count(e) == 0) {
            sum += double(elements.area(e)) * max_component(values[e]);
            area += elements.area(e);
        }
    return area > 0 ? float(sum / area) : 0.0f;
}

// Splits the vertices of `out` at jumps of the leaf values (step 4); returns the copies made.
size_t split_vertices_at_jumps(RefinedObject& out, std::span<const Vec3f> values, float floor) {
    const size_t n = out.vertices.size();
    std::vector<uint32_t> first(n + 1, 0);
    for (const auto& tri : out.triangles)
        for (uint32_t v : tri) ++first[v + 1];
    for (size_t v = 0; v < n; ++v) first[v + 1] += first[v];
    std::vector<uint32_t> corner(first.back());  // triangle * 3 + corner slot
    std::vector<uint32_t> fill(first.begin(), first.end() - 1);
    for (uint32_t t = 0; t < out.triangles.size(); ++t)
        for (uint32_t k = 0; k < 3; ++k) corner[fill[out.triangles[t][k]]++] = t * 3 + k;
    size_t copies = 0;
    std::vector<std::pair<float, uint32_t>> around;
    for (uint32_t v = 0; v < n; ++v) {
        around.clear();
        for (uint32_t i = first[v]; i < first[v + 1]; ++i)
            around.push_back({max_component(values[out.element[corner[i] / 3]]), corner[i]});
        std::sort(around.begin(), around.end());
        uint32_t id = v;
        for (size_t i = 1; i < around.size(); ++i) {
            const float lo = around[i - 1].first, hi = around[i].first;
            if (hi - lo > floor && hi > kJumpRatio * lo) {
                id = uint32_t(out.vertices.size());
                out.vertices.push_back(out.vertices[v]);
                ++copies;
            }
            if (id != v) out.triangles[around[i].second / 3][around[i].second % 3] = id;
        }
    }
    return copies;
}

// Appends the back side `back` to `out`: its vertices marked as such, its triangles wound the
// other way, so that they face where the back side faces.
void append_back_side(RefinedObject&& back, RefinedObject& out) {
    const uint32_t offset = uint32_t(out.vertices.size());
    for (RefinedVertex& v : back.vertices) {
        v.back = true;
        out.vertices.push_back(v);
    }
    for (const std::array<uint32_t, 3>& t : back.triangles)
        out.triangles.push_back({t[0] + offset, t[2] + offset, t[1] + offset});
    auto append = [](auto& to, const auto& from) { to.insert(to.end(), from.begin(), from.end()); };
    append(out.source_triangle, back.source_triangle);
    append(out.element, back.element);
    append(out.level, back.level);
    append(out.area, back.area);
    out.subdivided = true;  // the primitive's own geometry has no back triangles
}

}  // namespace

uint32_t RefinedVertex::nearest_source() const {
    size_t best = 0;
    for (size_t k = 1; k < 3; ++k)
        if (weight[k] > weight[best]) best = k;
    return source[best];
}

bool RefinedObject::has_back_side() const {
    return std::any_of(vertices.begin(), vertices.end(),
                       [](const RefinedVertex& v) { return v.back; });
}

size_t RefinedMesh::triangle_count() const {
    size_t n = 0;
    for (const RefinedObject& o : objects) n += o.triangles.size();
    return n;
}

size_t RefinedMesh::vertex_count() const {
    size_t n = 0;
    for (const RefinedObject& o : objects) n += o.vertices.size();
    return n;
}

Expected<RefinedMesh> build_refined_mesh(const Scene& scene, const ElementHierarchy& elements,
                                         std::span<const uint32_t> root_element_of_triangle,
                                         std::span<const Vec3f> irradiance,
                                         std::span<const Vec3f> radiosity,
                                         std::span<const uint32_t> back_root_element_of_triangle) {
    if (root_element_of_triangle.size() != scene.triangle_count())
        return invalid("root_element_of_triangle: " +
                       std::to_string(root_element_of_triangle.size()) +
                       " entries for a scene of " + std::to_string(scene.triangle_count()) +
                       " triangles");
    if (std::find(root_element_of_triangle.begin(), root_element_of_triangle.end(),
                  kNoBackSide) != root_element_of_triangle.end())
        return invalid("root_element_of_triangle: every triangle needs a front side");
    if (!back_root_element_of_triangle.empty() &&
        back_root_element_of_triangle.size() != scene.triangle_count())
        return invalid("back_root_element_of_triangle: " +
                       std::to_string(back_root_element_of_triangle.size()) +
                       " entries for a scene of " + std::to_string(scene.triangle_count()) +
                       " triangles");
    if (irradiance.size() != elements.size())
        return invalid("irradiance: " + std::to_string(irradiance.size()) + " values for " +
                       std::to_string(elements.size()) + " elements");
    if (!radiosity.empty() && radiosity.size() != elements.size())
        return invalid("radiosity: " + std::to_string(radiosity.size()) + " values for " +
                       std::to_string(elements.size()) + " elements");
    if (scene.source_vertices.size() != scene.triangle_count() ||
        scene.area.size() != scene.triangle_count())
        return invalid("scene: per-triangle arrays of different sizes");
    RefinedMesh mesh;
    mesh.objects.resize(scene.objects.size());
    const float jump_floor = kJumpFloor * mean_leaf_value(elements, irradiance);
    for (size_t o = 0; o < scene.objects.size(); ++o) {
        const SceneObject& obj = scene.objects[o];
        if (uint64_t(obj.first_triangle) + obj.triangle_count > scene.triangle_count())
            return invalid("scene.objects[" + std::to_string(o) + "]: triangles out of range");
        ObjectRefiner refiner(scene, elements, root_element_of_triangle, irradiance, radiosity, o);
        if (Status s = refiner.build_trees(); !s) return s;
        mesh.balance_splits += refiner.balance();
        RefinedObject& out = mesh.objects[o];
        if (Status s = refiner.triangulate(&out, &mesh.anchored_leaves); !s) return s;
        const auto backs = back_root_element_of_triangle.empty()
                               ? back_root_element_of_triangle
                               : back_root_element_of_triangle.subspan(obj.first_triangle,
                                                                       obj.triangle_count);
        if (std::any_of(backs.begin(), backs.end(),
                        [](uint32_t e) { return e != kNoBackSide; })) {
            ObjectRefiner back(scene, elements, back_root_element_of_triangle, irradiance,
                               radiosity, o);
            if (Status s = back.build_trees(); !s) return s;
            mesh.balance_splits += back.balance();
            RefinedObject back_side;
            if (Status s = back.triangulate(&back_side, &mesh.anchored_leaves); !s) return s;
            append_back_side(std::move(back_side), out);
        }
        if (out.triangles.empty()) continue;
        if (out.subdivided)
            mesh.split_vertices += split_vertices_at_jumps(out, irradiance, jump_floor);

        // Step 5: leaf values are constant over each output triangle.
        std::vector<std::array<Vec3f, 3>> corners(out.triangles.size());
        auto fit = [&](std::span<const Vec3f> values, std::vector<Vec3f>* result) {
            for (size_t k = 0; k < corners.size(); ++k) {
                const Vec3f v = values[out.element[k]];
                corners[k] = {v, v, v};
            }
            FitStats stats;
            *result = fit_vertex_values(out.vertices.size(), out.triangles, out.area, corners,
                                        &stats);
            mesh.fit.iterations = std::max(mesh.fit.iterations, stats.iterations);
            mesh.fit.relative_residual =
                std::max(mesh.fit.relative_residual, stats.relative_residual);
        };
        fit(irradiance, &out.irradiance);
        if (!radiosity.empty()) fit(radiosity, &out.radiosity);
    }
    return mesh;
}

Expected<RefinedMesh> build_refined_mesh(const Scene& scene, const RadiositySolution& solution,
                                         std::span<const uint32_t> root_element_of_triangle,
                                         std::span<const uint32_t> back_root_element_of_triangle) {
    return build_refined_mesh(scene, solution.elements, root_element_of_triangle,
                              solution.irradiance, solution.radiosity,
                              back_root_element_of_triangle);
}

std::vector<uint32_t> root_elements(const ElementHierarchy& elements,
                                    std::span<const uint32_t> triangles) {
    std::vector<uint32_t> roots(triangles.size());
    for (size_t i = 0; i < triangles.size(); ++i)
        roots[i] = triangles[i] == kNoBackSide ? kNoBackSide
                                               : elements.element_of_triangle(triangles[i]);
    return roots;
}

RefinedWorldScene refined_world_scene(const Scene& input, const RefinedMesh& refined) {
    // A refined mesh of another scene is a caller bug.
    CB_CHECK_EQ(refined.objects.size(), input.objects.size());
    RefinedWorldScene out;
    Scene& s = out.scene;
    s.materials = input.materials;
    s.lights = input.lights;
    s.camera = input.camera;
    const size_t n = refined.triangle_count();
    s.p0.reserve(n), s.p1.reserve(n), s.p2.reserve(n), s.normal.reserve(n), s.area.reserve(n);
    s.material.reserve(n), s.object.reserve(n), s.source_vertices.reserve(n);
    for (size_t o = 0; o < refined.objects.size(); ++o) {
        const RefinedObject& ro = refined.objects[o];
        SceneObject obj = input.objects[o];
        obj.first_triangle = uint32_t(s.triangle_count());
        for (size_t k = 0; k < ro.triangles.size(); ++k) {
            const auto& tri = ro.triangles[k];
            CB_CHECK_LT(ro.source_triangle[k], input.triangle_count());
            const RefinedVertex* v[3] = {&ro.vertices[tri[0]], &ro.vertices[tri[1]],
                                         &ro.vertices[tri[2]]};
            if (!s.add_triangle(v[0]->position, v[1]->position, v[2]->position,
                                input.material[ro.source_triangle[k]], uint32_t(o), tri))
                continue;
            if (!ro.irradiance.empty())
                out.irradiance.push_back(
                    {ro.irradiance[tri[0]], ro.irradiance[tri[1]], ro.irradiance[tri[2]]});
            else
                out.irradiance.push_back({Vec3f(0.0f), Vec3f(0.0f), Vec3f(0.0f)});
            if (!ro.radiosity.empty())
                out.radiosity.push_back(
                    {ro.radiosity[tri[0]], ro.radiosity[tri[1]], ro.radiosity[tri[2]]});
        }
        obj.triangle_count = uint32_t(s.triangle_count()) - obj.first_triangle;
        s.objects.push_back(std::move(obj));
    }
    // Radiosity for every triangle or for none.
    if (out.radiosity.size() != out.irradiance.size()) out.radiosity.clear();
    return out;
}

}  // namespace clusterbake
