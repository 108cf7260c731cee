// Internal: what a prepared hierarchy (clusterbake.h) holds. The solver's scene is the input
// with each triangle of a doubleSided material twinned (two_sided.h), so the tree, its key and
// every bake over it see the same geometry.
#pragma once

#include "clusterbake/clusterbake.h"
#include "clusterbake/cluster_tree.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/two_sided.h"

#include <memory>

namespace clusterbake {

// Made by make_shared (prepare_hierarchy), so that links solved over it can hold it.
struct Hierarchy : std::enable_shared_from_this<Hierarchy> {
    TwoSidedScene two_sided;
    ClusterTree tree;
    HierarchyInfo info;
};

// A bake's solved links (radiosity.h) and the hierarchy they point into.
struct RelightLinks {
    std::shared_ptr<const Hierarchy> hierarchy;
    std::shared_ptr<const SolvedLinks> links;
};

}  // namespace clusterbake
