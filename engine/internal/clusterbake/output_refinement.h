// Output refinement: splits solver leaves where the baked mesh would show the wrong light.
//
// A renderer interpolates the GLB's vertex values linearly over each triangle. Where the
// irradiance inside a leaf is far from linear (light that fades within centimetres into the gap
// behind a cabinet, a contact shadow) the gathered corners are right and everything between
// them is wrong: measured on the furnished room at eps 0.02, the back of a cabinet 2.5 cm from
// its wall read 0.14 in the GLB where the path tracer gives 0.032, between corners gathered at
// 0.18 and 0.011. The solver's own refinement does not see this: it bounds each link's transport,
// not the shape of the light over a receiver, which only the gathers reveal.
//
// So after the vertex gathers, each output leaf whose corner values spread by more than
// 2 x tolerance of its darkest corner (or of the floor) is a candidate; the irradiance is
// gathered at its centroid and compared with what the mesh interpolates there, and the leaf is
// split (its children keep its solved values) where the two differ by more than `tolerance` of
// the gathered value (or of the floor). The mesh is then built again and only its new vertices
// gathered (VertexValueCache). The bake splits a copy of the solution's leaves: the gathers
// keep reading the solution as solved.
//
// The tolerance and one pass are chosen by measurement (docs/output_refinement.md): a smaller
// tolerance splits on the gathers' own noise, a second pass costs more than it gains.
#pragma once

#include <cstddef>

#include "clusterbake/final_gather.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/refined_mesh.h"

namespace clusterbake {

struct OutputRefinementSettings {
    double tolerance = 0.3;
    // Below this fraction of the mesh's area-weighted mean vertex H, differences count as
    // absolute: the report leaves points darker than 1% of the mean out of its relative errors.
    double floor = 0.01;
    int passes = 1;
};

struct OutputRefinementPass {
    size_t candidates = 0;  // leaves gathered at their centroid
    size_t split = 0;       // leaves split
};

// One pass over `mesh` (its vertex values gathered): splits the leaves of solution.elements
// where the mesh misses the gathered centroid value, growing solution.radiosity and
// .irradiance for the children. The gathers run in parallel; the result does not depend on
// the thread count.
OutputRefinementPass refine_for_output(RadiositySolution& solution, const RefinedMesh& mesh,
                                       const FinalGather& gather,
                                       const OutputRefinementSettings& settings);

}  // namespace clusterbake
