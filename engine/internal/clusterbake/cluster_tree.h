// The object-cluster hierarchy (paper section 2.2): a binary tree of bounding boxes over the
// scene's triangles, one triangle per leaf, stored flat in depth-first order.
//
// Topology is implicit, so nodes stay 32 bytes (pbrt's LinearBVHNode layout):
//   - the left child of inner node i is i + 1;
//   - a subtree over k triangles has 2k - 1 nodes, so the right child is i + 2 * |left|;
//   - node i covers triangle_order[first_triangle, first_triangle + triangle_count).
// Per-node data that only some users need (area, normal cone) lives in parallel arrays, and
// radiosity state lives with the solver, indexed by node id, never in the nodes.
#pragma once

#include <cstdint>
#include <vector>

#include "clusterbake/bounds.h"
#include "clusterbake/vec.h"

namespace clusterbake {

struct alignas(32) ClusterNode {
    Bounds3f bounds;
    uint32_t first_triangle = 0;  // first position in ClusterTree::triangle_order
    uint32_t triangle_count = 0;  // triangles below this node; 1 for a leaf
};
static_assert(sizeof(ClusterNode) == 32, "ClusterNode must stay one half cache line");

// A cone containing the (front) normals of every triangle below a node, used to bound cosines.
// cos_half_angle = -1 means "any direction".
struct NormalCone {
    Vec3f axis{0, 0, 1};
    float cos_half_angle = 1.0f;

    bool is_full() const { return cos_half_angle <= -1.0f; }
};

// The smallest cone holding both a and b (exact for two cones on the sphere).
NormalCone merge(const NormalCone& a, const NormalCone& b);

struct ClusterTree {
    std::vector<ClusterNode> nodes;        // depth-first; nodes[0] is the root
    std::vector<uint32_t> triangle_order;  // a permutation of the scene's triangle indices
    std::vector<float> area;               // per node: total triangle area below, m^2
    std::vector<NormalCone> cone;          // per node: normal cone of the triangles below

    size_t node_count() const { return nodes.size(); }
    size_t triangle_count() const { return triangle_order.size(); }
    bool empty() const { return nodes.empty(); }

    bool is_leaf(uint32_t i) const { return nodes[i].triangle_count == 1; }
    uint32_t left_child(uint32_t i) const { return i + 1; }
    uint32_t right_child(uint32_t i) const { return i + 2 * nodes[i + 1].triangle_count; }
    // The scene triangle held by leaf i.
    uint32_t leaf_triangle(uint32_t i) const { return triangle_order[nodes[i].first_triangle]; }

    // Depth of every node (root = 0), computed in one pass.
    std::vector<uint32_t> node_depths() const;
    uint32_t max_depth() const;
};

}  // namespace clusterbake
