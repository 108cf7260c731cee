#include "clusterbake/refined_mesh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <tuple>
#include <utility>
#include <vector>

#include "clusterbake/cluster_build.h"
#include "clusterbake/two_sided.h"

namespace clusterbake {
namespace {

// A scene, its cluster tree and the element hierarchy over them, built in place (the hierarchy
// points at the other two).
struct Bake {
    Scene scene;
    ClusterTree tree;
    std::unique_ptr<ElementHierarchy> elements;

    Bake(const Bake&) = delete;
    Bake() = default;

    void build() {
        Expected<ClusterTree> t = build_cluster_tree(scene);
        ASSERT_TRUE(t) << t.status().to_string();
        tree = std::move(*t);
        elements = std::make_unique<ElementHierarchy>(scene, tree);
    }
    uint32_t root(uint32_t t) const { return elements->element_of_triangle(t); }
    std::vector<uint32_t> roots() const {
        std::vector<uint32_t> r(scene.triangle_count());
        for (uint32_t t = 0; t < r.size(); ++t) r[t] = root(t);
        return r;
    }
    Expected<RefinedMesh> refine(const std::vector<Vec3f>& h,
                                 const std::vector<Vec3f>& b = {}) const {
        return build_refined_mesh(scene, *elements, roots(), h, b);
    }
};

// Adds an indexed mesh as one object: positions and triangles of vertex indices.
void add_mesh(Scene& s, const std::vector<Vec3f>& v,
              const std::vector<std::array<uint32_t, 3>>& tris, uint32_t material = 0) {
    if (s.materials.empty()) s.materials.push_back(Material{});
    SceneObject o;
    o.node = int(s.objects.size());
    o.first_triangle = uint32_t(s.triangle_count());
    for (const auto& t : tris)
        ASSERT_TRUE(s.add_triangle(v[t[0]], v[t[1]], v[t[2]], material,
                                   uint32_t(s.objects.size()), t));
    o.triangle_count = uint32_t(s.triangle_count()) - o.first_triangle;
    s.objects.push_back(o);
}

// The unit square as two triangles sharing the diagonal 0-2.
void add_square(Scene& s) {
    add_mesh(s, {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}});
}

// A unit cube on 8 shared vertices, 12 outward-facing triangles: a closed surface.
void add_cube(Scene& s) {
    const std::vector<Vec3f> v = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                  {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
    add_mesh(s, v,
             {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
              {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}});
}

void subdivide_uniform(ElementHierarchy& el, uint32_t e, int depth) {
    if (depth == 0) return;
    const uint32_t first = el.subdivide(e);
    for (uint32_t k = 0; k < 4; ++k) subdivide_uniform(el, first + k, depth - 1);
}

// Splits along a path of child indices; returns the last element.
uint32_t subdivide_path(ElementHierarchy& el, uint32_t e, const std::vector<uint32_t>& path) {
    for (uint32_t k : path) e = el.subdivide(e) + k;
    return e;
}

std::vector<Vec3f> constant_values(const ElementHierarchy& el, Vec3f v) {
    return std::vector<Vec3f>(el.size(), v);
}

using Edge = std::pair<uint32_t, uint32_t>;
std::map<Edge, int> edge_uses(const RefinedObject& o) {
    std::map<Edge, int> uses;
    for (const auto& t : o.triangles)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = t[size_t(k)], b = t[size_t((k + 1) % 3)];
            ++uses[{std::min(a, b), std::max(a, b)}];
        }
    return uses;
}

double triangle_area(Vec3f a, Vec3f b, Vec3f c) {
    const Vec3d n = cross(to_double(b) - to_double(a), to_double(c) - to_double(a));
    return 0.5 * length(n);
}

double input_area(const Scene& s, const SceneObject& o) {
    double a = 0;
    for (uint32_t t = o.first_triangle; t < o.first_triangle + o.triangle_count; ++t)
        a += s.area[t];
    return a;
}

// No vertex strictly inside another output edge (a T-vertex), in world space.
void expect_no_t_vertices(const RefinedObject& o) {
    for (const auto& [edge, uses] : edge_uses(o)) {
        const Vec3d a = to_double(o.vertices[edge.first].position);
        const Vec3d b = to_double(o.vertices[edge.second].position);
        const Vec3d ab = b - a;
        const double len2 = dot(ab, ab);
        for (uint32_t v = 0; v < o.vertices.size(); ++v) {
            if (v == edge.first || v == edge.second) continue;
            const Vec3d p = to_double(o.vertices[v].position);
            const double t = dot(p - a, ab) / len2;
            if (t <= 1e-6 || t >= 1 - 1e-6) continue;
            const Vec3d off = p - (a + ab * t);
            // 1e-6 of the edge length: float positions, exact dyadic parameters.
            EXPECT_GT(dot(off, off), 1e-12 * len2)
                << "vertex " << v << " lies on edge " << edge.first << "-" << edge.second;
        }
    }
}

// Output triangles sharing an edge come from leaves at most one level apart.
void expect_balanced(const RefinedObject& o) {
    std::map<Edge, std::vector<uint8_t>> levels;
    for (size_t t = 0; t < o.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = o.triangles[t][size_t(k)], b = o.triangles[t][size_t((k + 1) % 3)];
            levels[{std::min(a, b), std::max(a, b)}].push_back(o.level[t]);
        }
    for (const auto& [edge, l] : levels) {
        const auto [lo, hi] = std::minmax_element(l.begin(), l.end());
        EXPECT_LE(*hi - *lo, 1) << "edge " << edge.first << "-" << edge.second;
    }
}

// Area and orientation: every output triangle faces like its input triangle, the areas add up.
void expect_geometry(const Scene& s, const SceneObject& so, const RefinedObject& o) {
    double total = 0, recomputed = 0;
    for (size_t t = 0; t < o.triangles.size(); ++t) {
        const auto& tri = o.triangles[t];
        const Vec3f a = o.vertices[tri[0]].position, b = o.vertices[tri[1]].position,
                    c = o.vertices[tri[2]].position;
        total += o.area[t];
        recomputed += triangle_area(a, b, c);
        const Vec3f n = cross(b - a, c - a);
        EXPECT_GT(dot(n, s.normal[o.source_triangle[t]]), 0.0f) << "triangle " << t;
    }
    const double want = input_area(s, so);
    EXPECT_NEAR(total, want, 1e-5 * want);       // relative 1e-5
    EXPECT_NEAR(recomputed, want, 1e-5 * want);  // from the float corner positions
    // Each vertex is the combination of its sources' world positions that it says it is.
    std::map<uint32_t, Vec3f> world;
    for (uint32_t t = so.first_triangle; t < so.first_triangle + so.triangle_count; ++t) {
        world[s.source_vertices[t][0]] = s.p0[t];
        world[s.source_vertices[t][1]] = s.p1[t];
        world[s.source_vertices[t][2]] = s.p2[t];
    }
    for (const RefinedVertex& v : o.vertices) {
        Vec3d p{};
        double sum = 0;
        for (int k = 0; k < 3; ++k) {
            p = p + to_double(world.at(v.source[size_t(k)])) * v.weight[size_t(k)];
            sum += v.weight[size_t(k)];
        }
        EXPECT_EQ(sum, 1.0);  // dyadic weights add exactly
        EXPECT_NEAR(p.x, v.position.x, 1e-6);
        EXPECT_NEAR(p.y, v.position.y, 1e-6);
        EXPECT_NEAR(p.z, v.position.z, 1e-6);
    }
}

TEST(RefinedMesh, NearestSourceIsTheLargestWeightFirstOnTies) {
    RefinedVertex v;
    v.source = {7, 3, 5};
    v.weight = {0.25, 0.75, 0.0};
    EXPECT_EQ(v.nearest_source(), 3u);
    v.weight = {0.375, 0.25, 0.375};
    EXPECT_EQ(v.nearest_source(), 7u);
    v.weight = {0.0, 0.5, 0.5};
    EXPECT_EQ(v.nearest_source(), 3u);
}

TEST(RefinedMesh, UnrefinedObjectKeepsItsTriangles) {
    Bake k;
    add_square(k.scene);
    k.build();
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(1, 2, 3)));
    ASSERT_TRUE(m) << m.status().to_string();
    ASSERT_EQ(m->objects.size(), 1u);
    const RefinedObject& o = m->objects[0];
    EXPECT_FALSE(o.subdivided);
    EXPECT_EQ(o.triangles.size(), 2u);
    EXPECT_EQ(o.vertices.size(), 4u);  // the diagonal's ends are shared
    for (const RefinedVertex& v : o.vertices) EXPECT_EQ(v.weight[0], 1.0);
    EXPECT_EQ(m->balance_splits, 0u);
    EXPECT_EQ(m->anchored_leaves, 0u);
    for (const Vec3f& h : o.irradiance) {
        EXPECT_NEAR(h.x, 1, 1e-6);
        EXPECT_NEAR(h.z, 3, 1e-6);
    }
}

TEST(RefinedMesh, SharedEdgeIsConformingAndBalanced) {
    // The square's first triangle refined 3 levels deep, the second not at all: the second
    // must be split next to the diagonal (balance) and anchored around its hanging vertices.
    Bake k;
    add_square(k.scene);
    k.build();
    subdivide_uniform(*k.elements, k.root(0), 3);
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(0.5f)));
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    EXPECT_TRUE(o.subdivided);
    EXPECT_GT(m->balance_splits, 0u);
    EXPECT_GT(m->anchored_leaves, 0u);
    // The diagonal carries 7 inner vertices from the refined side; each is used by both.
    size_t on_diagonal = 0;
    for (const RefinedVertex& v : o.vertices)
        if (v.weight[0] > 0 && v.weight[0] < 1 && v.weight[2] == 0 && v.source[0] == 0 &&
            v.source[1] == 2)
            ++on_diagonal;
    EXPECT_EQ(on_diagonal, 7u);
    // Every edge inside the square used twice, every boundary edge once.
    for (const auto& [edge, uses] : edge_uses(o)) {
        const Vec3f a = o.vertices[edge.first].position, b = o.vertices[edge.second].position;
        const bool boundary = (a.x == b.x && (a.x == 0 || a.x == 1)) ||
                              (a.y == b.y && (a.y == 0 || a.y == 1));
        EXPECT_EQ(uses, boundary ? 1 : 2) << a << " - " << b;
    }
    expect_no_t_vertices(o);
    expect_balanced(o);
    expect_geometry(k.scene, k.scene.objects[0], o);
}

TEST(RefinedMesh, ClosedCubeStaysClosedUnderUnevenRefinement) {
    Bake k;
    add_cube(k.scene);
    k.build();
    // Deep at one corner of one face, uniform on another, a middle child on a third.
    subdivide_path(*k.elements, k.root(0), {0, 0, 1, 2});
    subdivide_uniform(*k.elements, k.root(6), 2);
    subdivide_path(*k.elements, k.root(9), {3, 3, 0});
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(2, 3, 4)));
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    for (const auto& [edge, uses] : edge_uses(o))
        EXPECT_EQ(uses, 2) << "edge " << edge.first << "-" << edge.second;
    // Closed and consistently oriented: each directed edge once, its reverse once.
    std::map<Edge, int> directed;
    for (const auto& t : o.triangles)
        for (int i = 0; i < 3; ++i) ++directed[{t[size_t(i)], t[size_t((i + 1) % 3)]}];
    for (const auto& [edge, uses] : directed) {
        EXPECT_EQ(uses, 1);
        EXPECT_EQ(directed.count({edge.second, edge.first}), 1u);
    }
    // Euler characteristic of a sphere: V - E + F = 2.
    EXPECT_EQ(int64_t(o.vertices.size()) - int64_t(edge_uses(o).size()) +
                  int64_t(o.triangles.size()),
              2);
    expect_no_t_vertices(o);
    expect_balanced(o);
    expect_geometry(k.scene, k.scene.objects[0], o);
    // A constant field stays that constant at every vertex (relative 1e-5).
    for (const Vec3f& h : o.irradiance) {
        EXPECT_NEAR(h.x, 2, 2e-5);
        EXPECT_NEAR(h.y, 3, 3e-5);
        EXPECT_NEAR(h.z, 4, 4e-5);
    }
}

TEST(RefinedMesh, BalanceSplitsCascadeAcrossTriangles) {
    // 6 levels at the corner of triangle 0 that touches triangle 1 across the diagonal: the
    // levels must step down by one per cell through both triangles.
    Bake k;
    add_square(k.scene);
    k.build();
    subdivide_path(*k.elements, k.root(0), {2, 2, 2, 2, 2, 2});  // towards p2 = vertex 2
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(1.0f)));
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    expect_balanced(o);
    expect_no_t_vertices(o);
    expect_geometry(k.scene, k.scene.objects[0], o);
    uint8_t deepest_other = 0;
    for (size_t t = 0; t < o.triangles.size(); ++t)
        if (o.source_triangle[t] == 1) deepest_other = std::max(deepest_other, o.level[t]);
    EXPECT_GE(deepest_other, 5);  // the level-6 cells at vertex 2 touch triangle 1
    for (const auto& [edge, uses] : edge_uses(o)) EXPECT_LE(uses, 2);
}

TEST(RefinedMesh, NonManifoldEdgeConformsOnEverySheet) {
    // Three triangles on the edge 0-1 (a fin): all three are neighbours across it.
    Bake k;
    add_mesh(k.scene, {{0, 0, 0}, {1, 0, 0}, {0.5f, 1, 0}, {0.5f, -1, 0}, {0.5f, 0, 1}},
             {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}});
    k.build();
    subdivide_uniform(*k.elements, k.root(0), 3);
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(1.0f)));
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    std::map<Edge, int> uses = edge_uses(o);
    size_t on_fin = 0;
    for (const auto& [edge, n] : uses) {
        const Vec3f a = o.vertices[edge.first].position, b = o.vertices[edge.second].position;
        const bool fin = a.y == 0 && b.y == 0 && a.z == 0 && b.z == 0;
        EXPECT_EQ(n, fin ? 3 : (n == 1 ? 1 : 2));
        on_fin += fin;
    }
    EXPECT_EQ(on_fin, 8u);  // the 7 inner vertices of the deep side, shared by all three
    expect_balanced(o);
    expect_no_t_vertices(o);
    expect_geometry(k.scene, k.scene.objects[0], o);
}

TEST(RefinedMesh, HardEdgesNeedNotConform) {
    // The same square with the diagonal's vertices duplicated (different indices, same
    // positions): two surfaces, so the unrefined triangle stays one triangle.
    Bake k;
    add_mesh(k.scene, {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 0}, {1, 1, 0}},
             {{0, 1, 2}, {4, 5, 3}});
    k.build();
    subdivide_uniform(*k.elements, k.root(0), 3);
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(1.0f)));
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    EXPECT_EQ(m->balance_splits, 0u);
    EXPECT_EQ(m->anchored_leaves, 0u);
    size_t second = 0;
    for (uint32_t t : o.source_triangle) second += t == 1;
    EXPECT_EQ(second, 1u);
    EXPECT_EQ(o.triangles.size(), 64u + 1u);
    expect_geometry(k.scene, k.scene.objects[0], o);
}

TEST(RefinedMesh, ObjectsAreIndependent) {
    // Two objects with the same vertex indices do not share vertices or balance.
    Bake k;
    add_square(k.scene);
    add_mesh(k.scene, {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}}, {{0, 1, 2}, {0, 2, 3}});
    k.build();
    subdivide_uniform(*k.elements, k.root(0), 3);
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(1.0f)));
    ASSERT_TRUE(m) << m.status().to_string();
    EXPECT_TRUE(m->objects[0].subdivided);
    EXPECT_FALSE(m->objects[1].subdivided);
    EXPECT_EQ(m->objects[1].triangles.size(), 2u);
    EXPECT_EQ(m->triangle_count(), m->objects[0].triangles.size() + 2);
}

// The unit square's two triangles each split once, their leaves at h0 and h1; with `bright`, a
// second square beside it at H = 1 (unsplit), which raises the mean the jump floor scales with.
Expected<RefinedMesh> two_valued_square(Bake& k, float h0, float h1, bool bright = false) {
    add_square(k.scene);
    if (bright)
        add_mesh(k.scene, {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}}, {{0, 1, 2}, {0, 2, 3}});
    k.build();
    subdivide_uniform(*k.elements, k.root(0), 1);
    subdivide_uniform(*k.elements, k.root(1), 1);
    std::vector<Vec3f> h = constant_values(*k.elements, Vec3f(1.0f));
    for (uint32_t e = 0; e < h.size(); ++e)
        if (k.elements->is_surface(e) && k.elements->triangle(e) < 2)
            h[e] = Vec3f(k.elements->triangle(e) == 0 ? h0 : h1);
    return k.refine(h);
}

TEST(RefinedMesh, JumpsOfLightSplitTheVerticesBetweenThem) {
    // H = 10 on one triangle, 1 on the other: the diagonal's 3 vertices (its ends and its
    // midpoint) get a copy each, and every corner shows its own triangle's value exactly,
    // where shared vertices would blur the two (and the fit overshoot beside them).
    Bake k;
    Expected<RefinedMesh> m = two_valued_square(k, 10.0f, 1.0f);
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    EXPECT_EQ(m->split_vertices, 3u);
    EXPECT_EQ(o.vertices.size(), 9u + 3u);
    for (size_t t = 0; t < o.triangles.size(); ++t) {
        const float want = o.source_triangle[t] == 0 ? 10.0f : 1.0f;
        for (uint32_t v : o.triangles[t]) EXPECT_NEAR(o.irradiance[v].x, want, 1e-4f * want);
    }
    // The copies sit exactly on their originals: 9 distinct positions, no crack.
    std::map<std::tuple<float, float, float>, int> positions;
    for (const RefinedVertex& v : o.vertices) ++positions[{v.position.x, v.position.y, v.position.z}];
    EXPECT_EQ(positions.size(), 9u);
    expect_no_t_vertices(o);
    expect_geometry(k.scene, k.scene.objects[0], o);
}

TEST(RefinedMesh, GentleChangesAndDarkNoiseKeepTheVerticesShared) {
    {  // a factor of 2 is a gradient, not a jump (kJumpRatio 3)
        Bake k;
        Expected<RefinedMesh> m = two_valued_square(k, 2.0f, 1.0f);
        ASSERT_TRUE(m) << m.status().to_string();
        EXPECT_EQ(m->split_vertices, 0u);
        EXPECT_EQ(m->objects[0].vertices.size(), 9u);
    }
    {  // 0 against 0.02 is a jump on a square alone ...
        Bake k;
        Expected<RefinedMesh> m = two_valued_square(k, 0.02f, 0.0f);
        ASSERT_TRUE(m) << m.status().to_string();
        EXPECT_EQ(m->split_vertices, 3u);
    }
    {  // ... but noise beside a square at 1: below 5% of the mean (0.025)
        Bake k;
        Expected<RefinedMesh> m = two_valued_square(k, 0.02f, 0.0f, true);
        ASSERT_TRUE(m) << m.status().to_string();
        EXPECT_EQ(m->split_vertices, 0u);
        EXPECT_EQ(m->objects[0].vertices.size(), 9u);
    }
}

TEST(RefinedMesh, FitKeepsTheIntegralOfAPiecewiseConstantField) {
    // Leaf values vary; the L2 fit onto the refined vertices keeps the field's integral (the
    // basis sums to 1), up to the conjugate gradients' residual (relative 1e-5 here).
    Bake k;
    add_cube(k.scene);
    k.build();
    subdivide_uniform(*k.elements, k.root(2), 3);
    subdivide_path(*k.elements, k.root(7), {1, 3, 2});
    std::vector<Vec3f> h(k.elements->size()), b(k.elements->size());
    for (uint32_t e = 0; e < h.size(); ++e) {
        if (!k.elements->is_surface(e)) continue;
        const Vec3f c = k.elements->centroid(e);
        h[e] = Vec3f(1.0f + c.x, 2.0f + c.y * c.y, c.z < 0.5f ? 0.0f : 4.0f);
        b[e] = h[e] * 0.5f + Vec3f(0.1f);
    }
    Expected<RefinedMesh> m = k.refine(h, b);
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    ASSERT_EQ(o.radiosity.size(), o.vertices.size());
    EXPECT_LT(m->fit.relative_residual, 1e-6);
    for (int c = 0; c < 3; ++c) {
        double f = 0, g = 0, fb = 0, gb = 0;
        for (size_t t = 0; t < o.triangles.size(); ++t) {
            const auto& tri = o.triangles[t];
            f += o.area[t] * h[o.element[t]][c];
            fb += o.area[t] * b[o.element[t]][c];
            g += o.area[t] / 3.0 *
                 (o.irradiance[tri[0]][c] + o.irradiance[tri[1]][c] + o.irradiance[tri[2]][c]);
            gb += o.area[t] / 3.0 *
                  (o.radiosity[tri[0]][c] + o.radiosity[tri[1]][c] + o.radiosity[tri[2]][c]);
        }
        EXPECT_NEAR(g, f, 1e-5 * std::fabs(f) + 1e-9) << "channel " << c;
        EXPECT_NEAR(gb, fb, 1e-5 * std::fabs(fb) + 1e-9) << "channel " << c;
    }
    // Every output triangle shows a leaf of its own input triangle.
    for (size_t t = 0; t < o.triangles.size(); ++t) {
        EXPECT_EQ(k.elements->child_count(o.element[t]), 0u);
        EXPECT_EQ(k.elements->triangle(o.element[t]), o.source_triangle[t]);
    }
}

TEST(RefinedMesh, TwinRootWoundTheOtherWayFollowsTheScene) {
    // The solver's back-side twin of a triangle has the corners in the other order; the
    // refined mesh maps the subtree onto the scene's triangle and keeps the scene's winding.
    Bake k;
    add_square(k.scene);
    k.build();
    Bake twin;
    twin.scene.materials.push_back(Material{});
    for (uint32_t t = 0; t < 2; ++t)
        twin.scene.add_triangle(k.scene.p0[t], k.scene.p2[t], k.scene.p1[t], 0, 0);
    twin.scene.objects.push_back({0, 0, 0, "twin", 0, 2});
    twin.build();
    // Twin corner b is the scene's p2 = (1, 1, 0): its child 1 is the scene's corner child 2.
    subdivide_path(*twin.elements, twin.root(0), {1, 3});
    Expected<RefinedMesh> m =
        build_refined_mesh(k.scene, *twin.elements, twin.roots(),
                           constant_values(*twin.elements, Vec3f(1.0f)));
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    expect_geometry(k.scene, k.scene.objects[0], o);  // orientation follows the scene
    expect_balanced(o);
    expect_no_t_vertices(o);
    // The level-2 cells lie in the scene's corner child at p2 (barycentric weight of p2, here
    // y, at least 1/2).
    size_t deep = 0;
    for (size_t t = 0; t < o.triangles.size(); ++t) {
        if (o.level[t] < 2) continue;
        ++deep;
        EXPECT_EQ(o.source_triangle[t], 0u);
        for (uint32_t v : o.triangles[t]) EXPECT_GE(o.vertices[v].position.y, 0.5f);
    }
    EXPECT_GE(deep, 4u);
}

TEST(RefinedMesh, BackSidesAreTheirOwnOppositelyWoundSurface) {
    // A double-sided square: the front subdivided one way, the back (its twins, built by
    // make_two_sided_scene) another, and triangle 1's back not output.
    Scene input;
    add_square(input);
    input.materials[0].double_sided = true;
    const TwoSidedScene two_sided = make_two_sided_scene(input);
    ASSERT_EQ(two_sided.twins(), 2u);
    Bake k;
    k.scene = two_sided.scene;
    k.build();
    subdivide_uniform(*k.elements, k.root(0), 1);
    subdivide_path(*k.elements, k.root(two_sided.twin[0]), {2, 0});
    const std::vector<uint32_t> fronts = {k.root(0), k.root(1)};
    const std::vector<uint32_t> backs = {k.root(two_sided.twin[0]), kNoBackSide};
    // H 1 on the front's leaves, 5 on the back's: no vertex may blend the two.
    std::vector<Vec3f> h(k.elements->size(), Vec3f(1.0f));
    for (uint32_t e = 0; e < k.elements->size(); ++e)
        if (k.elements->is_surface(e) && k.elements->triangle(e) >= 2) h[e] = Vec3f(5.0f);
    Expected<RefinedMesh> m = build_refined_mesh(input, *k.elements, fronts, h, {}, backs);
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    EXPECT_TRUE(o.subdivided);
    EXPECT_TRUE(o.has_back_side());

    RefinedObject front, back;  // each side alone, for the checks of one surface
    std::map<uint32_t, uint32_t> front_index, back_index;
    double front_area = 0, back_area = 0;
    for (size_t t = 0; t < o.triangles.size(); ++t) {
        const auto& tri = o.triangles[t];
        const bool is_back = o.vertices[tri[0]].back;
        RefinedObject& side = is_back ? back : front;
        std::map<uint32_t, uint32_t>& index = is_back ? back_index : front_index;
        std::array<uint32_t, 3> local{};
        for (int c = 0; c < 3; ++c) {
            const RefinedVertex& v = o.vertices[tri[size_t(c)]];
            EXPECT_EQ(v.back, is_back) << "triangle " << t << " mixes the sides";
            EXPECT_FLOAT_EQ(o.irradiance[tri[size_t(c)]].x, is_back ? 5.0f : 1.0f);
            const auto [it, added] = index.try_emplace(tri[size_t(c)], uint32_t(index.size()));
            if (added) side.vertices.push_back(v);
            local[size_t(c)] = it->second;
        }
        side.triangles.push_back(local);
        side.level.push_back(o.level[t]);
        // The back faces away from the input triangle's normal; its leaf is the twin's.
        const Vec3f n = cross(o.vertices[tri[1]].position - o.vertices[tri[0]].position,
                              o.vertices[tri[2]].position - o.vertices[tri[0]].position);
        const float facing = dot(n, input.normal[o.source_triangle[t]]);
        EXPECT_TRUE(is_back ? facing < 0.0f : facing > 0.0f) << "triangle " << t;
        const uint32_t solver_triangle = k.elements->triangle(o.element[t]);
        EXPECT_EQ(solver_triangle, is_back ? two_sided.twin[o.source_triangle[t]]
                                           : o.source_triangle[t]);
        (is_back ? back_area : front_area) += o.area[t];
    }
    EXPECT_NEAR(front_area, 1.0, 1e-6);
    EXPECT_NEAR(back_area, 0.5, 1e-6);  // triangle 0 alone
    // The back's path {2, 0} reaches level 2; its balance and anchoring are its own.
    EXPECT_EQ(*std::max_element(back.level.begin(), back.level.end()), 2);
    expect_balanced(front);
    expect_balanced(back);
    expect_no_t_vertices(front);
    expect_no_t_vertices(back);
}

TEST(RefinedMesh, TrianglesWithoutIndicesGetTheirOwnVertices) {
    // Scene::add_triangle's default source {0, 0, 0}: nothing can be shared, nothing breaks.
    Bake k;
    k.scene.materials.push_back(Material{});
    k.scene.add_triangle({0, 0, 0}, {1, 0, 0}, {1, 1, 0}, 0, 0);
    k.scene.add_triangle({0, 0, 0}, {1, 1, 0}, {0, 1, 0}, 0, 0);
    k.scene.objects.push_back({0, 0, 0, "plain", 0, 2});
    k.build();
    subdivide_uniform(*k.elements, k.root(0), 2);
    Expected<RefinedMesh> m = k.refine(constant_values(*k.elements, Vec3f(1.0f)));
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedObject& o = m->objects[0];
    EXPECT_EQ(o.triangles.size(), 16u + 1u);
    EXPECT_EQ(o.vertices.size(), 15u + 3u);
    expect_balanced(o);
}

TEST(RefinedMesh, IsDeterministic) {
    Bake k;
    add_cube(k.scene);
    k.build();
    subdivide_path(*k.elements, k.root(3), {0, 3, 1, 2});
    subdivide_uniform(*k.elements, k.root(10), 2);
    const std::vector<Vec3f> h = constant_values(*k.elements, Vec3f(1.0f));
    Expected<RefinedMesh> a = k.refine(h), b = k.refine(h);
    ASSERT_TRUE(a && b);
    const RefinedObject &x = a->objects[0], &y = b->objects[0];
    EXPECT_EQ(x.triangles, y.triangles);
    ASSERT_EQ(x.vertices.size(), y.vertices.size());
    for (size_t i = 0; i < x.vertices.size(); ++i) {
        EXPECT_EQ(x.vertices[i].source, y.vertices[i].source);
        EXPECT_EQ(x.vertices[i].weight, y.vertices[i].weight);
    }
}

TEST(RefinedMesh, WorldSceneCarriesTheRefinedTrianglesAndValues) {
    Bake k;
    add_square(k.scene);
    add_cube(k.scene);
    k.scene.materials.push_back(Material{"second", Vec3f(0.2f), Vec3f(0.0f), false, 1});
    for (uint32_t t = 2; t < k.scene.triangle_count(); ++t) k.scene.material[t] = 1;
    k.build();
    subdivide_uniform(*k.elements, k.root(1), 2);
    subdivide_uniform(*k.elements, k.root(4), 1);
    std::vector<Vec3f> h(k.elements->size());
    for (uint32_t e = 0; e < h.size(); ++e) h[e] = Vec3f(float(e % 5), 1.0f, 2.0f);
    Expected<RefinedMesh> m = k.refine(h, h);
    ASSERT_TRUE(m) << m.status().to_string();
    const RefinedWorldScene w = refined_world_scene(k.scene, *m);
    ASSERT_EQ(w.scene.triangle_count(), m->triangle_count());
    ASSERT_EQ(w.irradiance.size(), m->triangle_count());
    ASSERT_EQ(w.radiosity.size(), m->triangle_count());
    ASSERT_EQ(w.scene.objects.size(), 2u);
    EXPECT_EQ(w.scene.materials.size(), 2u);
    double area = 0, want = 0;
    for (float a : w.scene.area) area += a;
    for (float a : k.scene.area) want += a;
    EXPECT_NEAR(area, want, 1e-5 * want);
    for (size_t o = 0; o < 2; ++o) {
        const SceneObject& so = w.scene.objects[o];
        const RefinedObject& ro = m->objects[o];
        EXPECT_EQ(so.triangle_count, ro.triangles.size());
        for (uint32_t i = 0; i < so.triangle_count; ++i) {
            const uint32_t t = so.first_triangle + i;
            EXPECT_EQ(w.scene.material[t], o == 0 ? 0u : 1u);
            EXPECT_EQ(w.scene.p1[t], ro.vertices[ro.triangles[i][1]].position);
            EXPECT_EQ(w.irradiance[t][2], ro.irradiance[ro.triangles[i][2]]);
        }
    }
}

TEST(RefinedMesh, BadInputsAreErrors) {
    Bake k;
    add_square(k.scene);
    k.build();
    const std::vector<Vec3f> h = constant_values(*k.elements, Vec3f(1.0f));
    std::vector<uint32_t> roots = k.roots();
    auto code = [&](std::span<const uint32_t> r, std::span<const Vec3f> hv,
                    std::span<const Vec3f> bv = {}) {
        Expected<RefinedMesh> m = build_refined_mesh(k.scene, *k.elements, r, hv, bv);
        return m ? StatusCode::kOk : m.status().code();
    };
    EXPECT_EQ(code(roots, h), StatusCode::kOk);
    EXPECT_EQ(code(std::span(roots).first(1), h), StatusCode::kInvalidInput);
    EXPECT_EQ(code(roots, std::span(h).first(2)), StatusCode::kInvalidInput);
    EXPECT_EQ(code(roots, h, std::span(h).first(1)), StatusCode::kInvalidInput);
    std::vector<uint32_t> cluster = roots;
    cluster[0] = 0;  // the root cluster
    EXPECT_EQ(code(cluster, h), StatusCode::kInvalidInput);
    std::vector<uint32_t> swapped = {roots[1], roots[0]};  // another triangle's element
    EXPECT_EQ(code(swapped, h), StatusCode::kInvalidInput);
    std::vector<Vec3f> bad = h;
    bad[roots[1]] = Vec3f(NAN);
    EXPECT_EQ(code(roots, bad), StatusCode::kInvalidInput);

    // Deeper than the dyadic coordinates can hold.
    Bake deep;
    add_square(deep.scene);
    deep.build();
    subdivide_path(*deep.elements, deep.root(0),
                   std::vector<uint32_t>(kMaxRefinedLevel + 1, 3));
    Expected<RefinedMesh> m = deep.refine(constant_values(*deep.elements, Vec3f(1.0f)));
    ASSERT_FALSE(m);
    EXPECT_EQ(m.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(m.status().message().find("deeper than 30 levels"), std::string::npos)
        << m.status().message();
}

}  // namespace
}  // namespace clusterbake
