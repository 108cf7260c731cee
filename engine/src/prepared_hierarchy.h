// Internal: what a prepared hierarchy (clusterbake.h) holds. The solver's scene is the input
// with each triangle of a doubleSided material twinned (two_sided.h), so the tree, its key and
// every bake over it see the same geometry.
#pragma once

#include "clusterbake/clusterbake.h"
#include "clusterbake/cluster_tree.h"
#include "clusterbake/two_sided.h"

namespace clusterbake {

struct Hierarchy {
    TwoSidedScene two_sided;
    ClusterTree tree;
    HierarchyInfo info;
};

}  // namespace clusterbake
