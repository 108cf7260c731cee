// Output coarsening: merges solver leaves back into their parents where the light over the
// parent is close to linear, so that the refined mesh (refined_mesh.h) has fewer vertices to
// gather.
//
// Why: the solver splits a receiver until its links' errors are small, which on a room lit by a
// lamp takes every wall to the minimum element area, though the light over most of a wall is a
// gentle gradient that a few vertices interpolate as well as many. Each output vertex costs a
// final gather (vertex_gather.h); the solve's resolution is kept, only the output's is chosen.
//
// A split surface below an output root is merged when each of its children already is (or is a
// leaf) and every solved leaf below it lies, in every channel, within `tolerance` of the
// area-weighted least-squares linear fit of their H over the element's plane, relative to the
// leaf's own H or to the floor (a fraction of the area-weighted mean leaf H, below which
// differences count as absolute). Output refinement (output_refinement.h) splits a merged leaf
// again where the gathered mesh still misses the light at its centroid; the children it gets
// back are the solved ones.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "clusterbake/element_hierarchy.h"
#include "clusterbake/radiosity.h"

namespace clusterbake {

struct OutputCoarseningSettings {
    double tolerance = 0.05;
    double floor = 0.01;
};

// Merges elements of `output`, a copy of solved.elements (ids and all), below `roots` (output
// root elements; kNone entries are skipped). Returns how many were merged. The result does not
// depend on the thread count (it runs on one).
size_t coarsen_for_output(ElementHierarchy& output, const RadiositySolution& solved,
                          std::span<const uint32_t> roots, const OutputCoarseningSettings& settings);

}  // namespace clusterbake
