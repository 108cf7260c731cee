// The refined output mesh (DESIGN.md section 2, "vertex output"; the `refined` mesh mode of
// gltf_export.h): the solver's leaf elements become the triangles, made crack-free as Baum et
// al. 1991 do it, and the element values are fitted onto its vertices.
//
// Per Scene object (one glTF node + primitive):
//   1. Each input triangle's element subtree (root_element_of_triangle) is copied into a
//      triangle quadtree: cell k of a split cell is the element's child k (corner children 0,
//      1, 2 at the corners a, b, c, the middle child 3), each cell's corners kept as dyadic
//      barycentric coordinates of the input triangle (integers over 2^kMaxRefinedLevel).
//   2. Balance: leaves that share an edge differ by at most one level, inside a triangle and
//      across the edges it shares with other input triangles of the same object. Two triangles
//      share an edge when they use the same two source vertex indices (the same smooth
//      surface); triangles that only share positions (a hard edge: split normals or UVs) are
//      different surfaces and are left independent. Where a leaf is two or more levels coarser
//      than a neighbour it is split; the new cells carry the value of the leaf they came from.
//   3. Anchoring: a leaf next to finer leaves has their corners as hanging midpoints on its
//      edges (at most one per edge, by the balance); it is triangulated with them, 1 midpoint:
//      2 triangles, 2: 3 (the quad cut along its shorter diagonal), 3: the regular 4-split. No
//      T-vertex remains, so the mesh has no cracks (and no pinholes in a rasterizer).
//   4. Vertices are shared by identity, not by position: an original corner is its source
//      vertex index; a vertex on an input edge is (the unordered pair of source vertex indices,
//      the dyadic parameter along the edge), so every triangle on that edge finds the same one;
//      any other vertex belongs to one input triangle. Each vertex is a dyadic combination of at
//      most three source vertices, so any vertex attribute (position in the mesh's local space,
//      normal, UV) is the same combination of the source attributes.
//      Except where the light jumps: a vertex whose triangles' leaf values fall apart into
//      groups (each more than 3 times the last, refined_mesh.cpp says how it was chosen) gets
//      one copy per group, at the same position, so the jump stays sharp instead of being
//      blurred over its triangles and overshot by the fit. Only in objects that were
//      subdivided: the others keep their primitive's own vertices (RefinedObject::subdivided).
//   5. Values: the L2 fit (fit_vertex_values, vertex_fit.h) of the leaf values, constant per
//      leaf, onto the piecewise-linear basis of the new vertices, with world-space areas.
//   Back sides: where a double-sided triangle's back side is output too (two_sided.h), its
//   subtree goes through steps 1-4 on its own, as a second surface of the object, and its
//   triangles follow the front's in the object with their own vertices (RefinedVertex::back),
//   wound to face the other way. A viewer that culls back faces then shows each side's light.
//
// The result is a function of the inputs only (no thread count, no hash order).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <tuple>
#include <vector>

#include "clusterbake/element_hierarchy.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"
#include "clusterbake/vertex_fit.h"

namespace clusterbake {

// The deepest subdivision below an input triangle that the refined mesh represents (cell
// corners are integers over 2^30). Far below what float geometry can resolve.
inline constexpr uint32_t kMaxRefinedLevel = 30;

// In a list of back sides per triangle: this triangle's back side is not output.
inline constexpr uint32_t kNoBackSide = 0xffffffffu;

// One output vertex: a combination of the primitive's source vertices.
struct RefinedVertex {
    // Vertex indices in the primitive (the numbering of Scene::source_vertices). An original
    // corner uses slot 0 only; a vertex on an input edge slots 0 and 1 (the smaller index
    // first); an inner vertex the three corners of its input triangle in p0, p1, p2 order.
    // Unused slots repeat source[0] with weight 0.
    std::array<uint32_t, 3> source{};
    // Barycentric weights, dyadic (exact in double), >= 0, summing to 1.
    std::array<double, 3> weight{};
    // World space: the same combination of the Scene's corner positions.
    Vec3f position;
    // A vertex of a back side: it faces against the source vertices' normals, so its normal
    // (and tangent) is their combination negated.
    bool back = false;

    // The source with the largest weight, the first one on ties: the "nearest corner" whose
    // discrete attributes (JOINTS_n, WEIGHTS_n, TANGENT.w) the vertex takes.
    uint32_t nearest_source() const;
    // What a rebuild of the mesh keeps for the same vertex: its sources, weights and side (the
    // copies made where the light jumps share it; a hard edge's vertices do not).
    auto identity() const { return std::tie(source, weight, back); }
};

struct RefinedObject {
    std::vector<RefinedVertex> vertices;
    // Indices into vertices, counter-clockwise seen from the front in world space (the Scene's
    // winding; the exporter re-winds for mirrored nodes).
    std::vector<std::array<uint32_t, 3>> triangles;
    std::vector<uint32_t> source_triangle;  // per triangle: the Scene triangle it lies in
    std::vector<uint32_t> element;          // per triangle: the solver leaf whose value it shows
    std::vector<uint8_t> level;             // per triangle: its leaf's depth below the input
                                            // triangle (balance splits included)
    std::vector<float> area;                // per triangle, world space, m^2
    std::vector<Vec3f> irradiance;          // per vertex: the L2 fit of H, W/m^2
    std::vector<Vec3f> radiosity;           // per vertex: the fit of B; empty when not given
    // false when no input triangle was split and no back side is output: the triangles are the
    // input triangles and the vertices their corners, so an exporter may keep the primitive's
    // geometry.
    bool subdivided = false;

    bool has_back_side() const;  // whether any vertex is a back side's
};

struct RefinedMesh {
    std::vector<RefinedObject> objects;  // one per Scene object, in order
    size_t balance_splits = 0;   // leaves split by the balance (step 2)
    size_t anchored_leaves = 0;  // leaves triangulated around hanging midpoints (step 3)
    size_t split_vertices = 0;   // vertex copies where the light jumps (step 4)
    FitStats fit;                // the worst over the objects and quantities

    size_t triangle_count() const;
    size_t vertex_count() const;
};

// Builds the refined mesh. root_element_of_triangle has one entry per Scene triangle: the
// surface element whose subtree covers that triangle (for one-sided twins of a double-sided
// surface, the side to output); its corners must be the triangle's p0, p1, p2 (in any order).
// irradiance is H per element id (size elements.size()); radiosity likewise, or empty.
// Leaves' values are used; inner elements' are ignored. back_root_element_of_triangle, when
// not empty, has one entry per Scene triangle too: the element of the back side to output
// (its twin's), or kNoBackSide.
// Errors (kInvalidInput): sizes that do not match, a root that is not a surface element or
// whose corners are not its triangle's, a non-finite leaf value, a subtree deeper than
// kMaxRefinedLevel; kTooLarge when an object would get 2^32 vertices or more.
Expected<RefinedMesh> build_refined_mesh(const Scene& scene, const ElementHierarchy& elements,
                                         std::span<const uint32_t> root_element_of_triangle,
                                         std::span<const Vec3f> irradiance,
                                         std::span<const Vec3f> radiosity = {},
                                         std::span<const uint32_t> back_root_element_of_triangle = {});

// Per entry of `triangles` (triangles of the solved scene, such as output_sides() in
// two_sided.h gives per input triangle), the element whose subtree covers it: the
// root_element_of_triangle that build_refined_mesh takes. kNoBackSide entries stay so.
std::vector<uint32_t> root_elements(const ElementHierarchy& elements,
                                    std::span<const uint32_t> triangles);

// The same from a solution: its elements, irradiance and radiosity.
Expected<RefinedMesh> build_refined_mesh(const Scene& scene, const RadiositySolution& solution,
                                         std::span<const uint32_t> root_element_of_triangle,
                                         std::span<const uint32_t> back_root_element_of_triangle = {});

// The refined triangles of the whole scene in world space, for a preview of exactly what the
// refined GLB carries (render_bake_preview in bake_preview.h takes `scene` and a corner-value
// array). `scene` has the input's materials, lights and camera, and one object per input
// object (same node, mesh, primitive, name; its triangle range over the refined triangles;
// source_vertices are the refined object's vertex indices). irradiance / radiosity hold per
// triangle the fitted value at p0, p1, p2 (radiosity empty when the mesh has none). Triangles
// that are degenerate in float world space (Scene::add_triangle refuses them) are left out.
struct RefinedWorldScene {
    Scene scene;
    std::vector<std::array<Vec3f, 3>> irradiance;
    std::vector<std::array<Vec3f, 3>> radiosity;
};
RefinedWorldScene refined_world_scene(const Scene& input, const RefinedMesh& refined);

}  // namespace clusterbake
