// Irradiance probes: how tests and reports compare a bake with references (the solver issue's
// `clusterbake bake ... --probes IN.csv --probes-out OUT.csv`).
//
// A probe is a world-space point and a normal. Its value is the solved irradiance H (DESIGN.md
// section 3) of the leaf element under the closest point, over all scene triangles whose front
// normal faces the probe's normal, so that a probe placed a little off a surface (or with a
// reference renderer's slightly different geometry) still finds the surface it was meant for,
// and not the back of a wall or a perpendicular surface that happens to be as close.
//
// IN.csv: one probe per line, `x,y,z,nx,ny,nz`; lines that are blank or whose first non-blank
// character is '#' are skipped. OUT.csv: one `Hr,Hg,Hb` line per probe in input order, with 9
// significant digits (enough to round-trip a float), `nan,nan,nan` for a probe that no surface
// faces.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "clusterbake/cluster_tree.h"
#include "clusterbake/element_hierarchy.h"
#include "clusterbake/final_gather.h"
#include "clusterbake/probe.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/refined_mesh.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

// Parses probe CSV text. `name` prefixes every error, with the 1-based line number:
// "probes.csv:7: expected 6 numbers, got 5". kInvalidInput for a wrong field count, a field that
// is not a number, a non-finite value, or a normal of length zero.
Expected<std::vector<Probe>> parse_probes(std::string_view text, std::string_view name);

// Reads and parses a probe file; kIoError when it cannot be read, else as parse_probes (errors
// named by `path`).
Expected<std::vector<Probe>> read_probes_file(const std::string& path);

// The closest point to p on triangle (a, b, c), exact in double (Ericson, Real-Time Collision
// Detection 5.1.5: Voronoi regions of the vertices, then the edges, then the face).
Vec3d closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

struct FacingPoint {
    uint32_t triangle = 0;
    Vec3d point{};
    double distance = 0.0;  // from the probe's position to point
};

// Whether triangle t's front faces the probe: dot(unit normal, probe normal) > 0, in double.
// The threshold is exactly 0, not a tolerance: every surface whose front lies in the probe's
// hemisphere counts, however oblique (a probe's normal need not match the mesh's), while a
// surface perpendicular to it (a wall meeting the floor a probe lies on) or facing away (the back
// of a wall) never does. An exact predicate also keeps the tree walk and a brute-force scan in
// agreement.
bool faces_probe(const Scene& scene, uint32_t t, const Probe& probe);

// The closest point to the probe on any triangle that faces it (faces_probe), or nullopt when
// none does. A best-first branch-and-bound walk over the tree's boxes: nodes are visited in the
// order of the distance from the probe to their box (a lower bound for every triangle below),
// and the walk stops once that bound is no smaller than the best distance found. `tree` must be
// built over `scene`. Ties between equally close triangles go to whichever the walk meets first.
std::optional<FacingPoint> nearest_facing_point(const Scene& scene, const ClusterTree& tree,
                                                const Probe& probe);

// The leaf surface element of input triangle t containing `point` (a point on the triangle):
// the triangle's element subtree descended by barycentric coordinates in each split element,
// whose children 0, 1, 2 are the corner triangles at corners a, b, c and 3 the middle one
// (ElementHierarchy::subdivide). A point on a boundary between children goes to the lower child
// index; a point slightly off the triangle goes to the child nearest to it.
uint32_t leaf_element_at(const ElementHierarchy& elements, uint32_t t, const Vec3d& point);

// The solved irradiance H of that leaf element.
Vec3f probe_irradiance(const RadiositySolution& solution, uint32_t triangle, const Vec3d& point);

struct ProbeResults {
    std::vector<Vec3f> irradiance;  // per probe, in input order; NaN for a probe nothing faces
    size_t unmatched = 0;           // probes that no triangle faces
};

// Every probe's irradiance: nearest_facing_point, then probe_irradiance, or with a final gather
// (final_gather.h, built over the same scene and solution) the gathered value at the point.
ProbeResults evaluate_probes(const Scene& scene, const ClusterTree& tree,
                             const RadiositySolution& solution, const std::vector<Probe>& probes,
                             const FinalGather* gather = nullptr);

// What the baked GLB shows at each probe, for judging the product's output rather than a
// gather: the refined mesh's fitted vertex irradiance (refined_mesh.h; a fit that undershoots
// below 0 read as 0, as the bake writes it) interpolated linearly over the refined triangle
// that holds the probe's nearest facing point. That triangle is found through the solver leaf
// under the point (leaf_element_at), since each refined triangle records the leaf it shows.
// `refined` must be built from `solution` with the output sides as roots (as `bake` does).
// A probe whose nearest facing point is on a side that is not output reads the other side of
// the same surface, as a viewer shows a doubleSided material: `other_side` gives, per triangle
// of `scene`, that triangle (a twin's input triangle, an input triangle's twin, two_sided.h)
// or UINT32_MAX; a probe with no side output there gets NaN (unmatched).
ProbeResults evaluate_probes_on_refined_mesh(const Scene& scene, const ClusterTree& tree,
                                             const RadiositySolution& solution,
                                             const RefinedMesh& refined,
                                             const std::vector<Probe>& probes,
                                             std::span<const uint32_t> other_side = {});

// The irradiance `object` shows at `point` of a leaf whose refined triangles are `triangles`:
// its vertex values (below 0 read as 0) interpolated over the one that holds the point best.
// Empty when `triangles` is.
std::optional<Vec3f> refined_irradiance_at(const RefinedObject& object,
                                           std::span<const uint32_t> triangles,
                                           const Vec3d& point);

// The OUT.csv text: "Hr,Hg,Hb\n" per value with 9 significant digits; "nan,nan,nan" for a value
// with a NaN channel.
std::string format_probe_values(const std::vector<Vec3f>& irradiance);

// Writes format_probe_values to `path` (replaced atomically, so readers never see half a
// file); kIoError naming the path on failure.
Status write_probe_values(const std::string& path, const std::vector<Vec3f>& irradiance);

// `count` probes uniform by area over the output's surfaces (seeded, Pcg32 stream 1): each
// input triangle's side that the bake outputs (sides[t] == t for the front, anything else for
// the back, as output_sides in two_sided.h or BakeResult::output_side give them), and its back
// side too where back_sides[t] (empty: none) is not UINT32_MAX, each with the normal of its
// side. Emissive triangles are left out while anything else has area: a lamp's own H is near
// 0, where a relative error says nothing. Empty for a scene of no area. For the reference
// comparisons (report command, tests).
std::vector<Probe> place_probes(const Scene& scene, const std::vector<uint32_t>& sides,
                                const std::vector<uint32_t>& back_sides, int count,
                                uint64_t seed);

}  // namespace clusterbake
