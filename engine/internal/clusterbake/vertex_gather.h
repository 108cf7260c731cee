// The refined mesh's vertex values gathered at the vertices themselves (final_gather.h), instead
// of the L2 fit of the leaves' area averages (vertex_fit.h).
//
// Why: a renderer interpolates vertex values linearly, so what the GLB shows at a point is a
// blend of the values at its triangle's corners. The fit of piecewise-constant leaf values
// flattens every peak and every gradient to the leaves' averages and overshoots beside jumps
// (measured on the Cornell box of ../shared: 4.7% RMS at the default eps where the same solve
// gathered at the probes gives 1.4%); a gather at the vertex is the irradiance of that very
// point, with exact geometry, and only the interpolation between vertices is left as error,
// which the refinement keeps small where the light varies.
//
// Per vertex, its adjacent triangles are grouped by the plane of their solver triangle (a vertex
// on a crease, or on a box's corner shared by three faces, belongs to several); each group is
// gathered once on its own plane, and the vertex takes the area-weighted mean, as the fit would
// weigh the sides. Each is gathered a little inside the group's triangles (1% of the way to
// their centroid): at a room's edge the vertex lies in the wall's plane, where no shadow ray can
// tell whether the wall is seen. A vertex copy made where the light jumps (refined_mesh.h,
// step 4) goes a quarter of the way, so that each copy keeps its side's light. B = pi Le + rho H
// with the group's material.
//
// Each vertex is seeded by (object, vertex), so the values are the same for any thread count.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <tuple>
#include <unordered_map>
#include <vector>

#include "clusterbake/final_gather.h"
#include "clusterbake/progress.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/scene.h"

namespace clusterbake {

// The final gather's settings for vertices: `rays` shadow rays a point, each point walking from
// its leaf's `links` (FinalGatherSettings::links; vertex_gather.cpp says what was measured).
FinalGatherSettings vertex_gather_settings(int rays, const SolvedLinks* links);

struct VertexGatherStats {
    size_t vertices = 0;  // vertices given gathered values
    size_t gathers = 0;   // point gathers (a vertex on several planes takes one per plane)
    size_t cached = 0;    // vertices whose values came from a VertexValueCache
};

// Gathered vertex values kept across refined meshes built over the same input (output
// refinement, output_refinement.h, rebuilds the mesh after splitting a few leaves): a vertex is
// identified by its source vertices, dyadic weights and side (RefinedVertex), which a rebuild
// keeps, so only new vertices are gathered again. Copies made where the light jumps share their
// identity with each other and are always gathered.
class VertexValueCache {
public:
    struct Values {
        Vec3f irradiance, radiosity;
    };
    const Values* find(size_t object, const RefinedVertex& v) const;
    void insert(size_t object, const RefinedVertex& v, const Values& values);

private:
    // RefinedVertex::identity(), held by value.
    using Key = std::tuple<std::array<uint32_t, 3>, std::array<double, 3>, bool>;
    struct KeyHash {
        size_t operator()(const Key& k) const;
    };
    static Key key(const RefinedVertex& v) { return v.identity(); }
    std::vector<std::unordered_map<Key, Values, KeyHash>> objects_;
};

enum class GatherEnd { kDone, kCancelled, kOutOfTime };

// Replaces each object's irradiance (and radiosity, when the object has it) with values
// gathered at its vertices, each on the planes of the solver triangles its triangles' leaves
// lie in (a back side's on its twin's); normals and materials are those of the solved scene
// (solution.elements.scene(), with its twins).
// `progress` (may be null) hears "gather" with the fraction of the vertices done, mapped onto
// `share` of the stage (a bake gathers more than once), and is polled for a cancel between
// batches. With a `deadline`, the gathers stop as soon as the rate measured
// so far says they would end after it, or at once when it has passed (kOutOfTime). Unless
// kDone, the mesh is left as it was. With a `cache`, vertices found there take its values, and
// once kDone the others' values are added to it.
GatherEnd gather_vertex_values(
    const RadiositySolution& solution, const FinalGather& gather, RefinedMesh& mesh,
    const Progress* progress,
    VertexGatherStats* stats = nullptr,
    std::optional<std::chrono::steady_clock::time_point> deadline = std::nullopt,
    VertexValueCache* cache = nullptr, std::array<double, 2> share = {0.0, 1.0});

}  // namespace clusterbake
