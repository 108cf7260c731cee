// The paper's hierarchy builder (section 2.2): full-sweep SAH over presorted centroid lists.
//
// Triangle box centres are sorted once on x, y and z. At each node every split position on all
// three axes is evaluated with boxes grown incrementally from both ends, and the split that
// minimises C = S(L)/S(H) * |L| + S(R)/S(H) * |R| is taken; the three sorted lists are then
// partitioned stably, so no list is ever re-sorted. Leaves hold exactly one triangle. O(n log n)
// on average. Subtrees above a size cutoff are built in parallel with TBB; the result does not
// depend on the thread count (ties break on axis, then position, and node ids are implied by
// subtree sizes).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "clusterbake/bounds.h"
#include "clusterbake/cluster_tree.h"
#include "clusterbake/progress.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"

namespace clusterbake {

struct BuildSettings {
    // Worker threads for the build; 0 = all hardware threads. Does not change the result.
    unsigned threads = 0;
    // Subtrees with at least this many triangles are split off as parallel tasks. Range [2, inf).
    // Does not change the result.
    size_t parallel_cutoff = 4096;

    Status validate() const;
};

// Builds the tree topology and node bounds over arbitrary boxes (one per primitive), without
// area or cones. Used directly by benchmarks and tests that compare against other builders.
Expected<ClusterTree> build_cluster_topology(std::span<const Bounds3f> boxes,
                                             const BuildSettings& settings = {},
                                             const Progress* progress = nullptr);

// The full hierarchy of a scene: topology over the triangle boxes, then per-node area and
// normal cones. Fails with kInvalidInput on an empty scene.
Expected<ClusterTree> build_cluster_tree(const Scene& scene, const BuildSettings& settings = {},
                                         const Progress* progress = nullptr);

// Fills tree.area and tree.cone bottom-up from the scene's triangles.
void compute_node_attributes(const Scene& scene, ClusterTree& tree);

}  // namespace clusterbake
