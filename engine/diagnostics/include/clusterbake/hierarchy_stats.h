// Figures of merit for a cluster hierarchy.
#pragma once

#include <cstdint>

#include "clusterbake/cluster_tree.h"
#include "clusterbake/scene.h"

namespace clusterbake {

// The tree's SAH cost: the sum of the surface areas of all nodes (inner nodes and leaves)
// divided by the root's surface area. With one triangle per leaf this is proportional to the
// expected number of box tests of a random ray through the root (MacDonald and Booth).
double sah_cost(const ClusterTree& tree);

// How well the tree finds the scene's objects (paper 2.2: "polygons of individual objects are
// detected and clustered together"). For each object (glTF node + primitive) with at least one
// triangle: (its triangles) / (triangles under the smallest subtree holding all of them).
// 1.0 means every object is a subtree of its own.
struct ObjectCoherence {
    double mean = 1.0;            // unweighted mean over objects
    double triangle_weighted = 1.0;  // mean weighted by each object's triangle count
    uint32_t objects = 0;         // objects that took part
};
ObjectCoherence object_coherence(const Scene& scene, const ClusterTree& tree);

// The smallest node whose triangle range covers positions [first, last] of triangle_order.
uint32_t smallest_covering_node(const ClusterTree& tree, uint32_t first, uint32_t last);

}  // namespace clusterbake
