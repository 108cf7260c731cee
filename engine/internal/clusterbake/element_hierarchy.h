// The radiosity elements (paper section 3): the cluster tree's nodes plus the surface
// elements that refinement creates by splitting triangles.
//
// Element ids [0, tree.node_count()) are the cluster tree's nodes: an inner node is a cluster,
// a leaf is the root surface element of its input triangle. Refinement appends surface elements:
// a triangle splits into the 4 triangles of its edge midpoints (corner children 0, 1, 2 at
// corners a, b, c, and the middle child 3), children stored contiguously. The solver's state
// (radiosity, gathered irradiance) lives in arrays indexed by element id, outside this class.
// It refers to the scene and the tree it was made from, which must outlive it.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "clusterbake/cluster_tree.h"
#include "clusterbake/scene.h"

namespace clusterbake {

class ElementHierarchy {
public:
    static constexpr uint32_t kNone = 0xffffffffu;

    ElementHierarchy(const Scene& scene, const ClusterTree& tree);

    size_t size() const { return parent_.size(); }
    size_t cluster_node_count() const { return tree_->node_count(); }

    bool is_cluster(uint32_t e) const { return e < tree_->node_count() && !tree_->is_leaf(e); }
    bool is_surface(uint32_t e) const { return !is_cluster(e); }
    uint32_t parent(uint32_t e) const { return parent_[e]; }

    // Children: 2 for a cluster (its tree children), 4 for a split surface, 0 otherwise.
    uint32_t child_count(uint32_t e) const;
    uint32_t child(uint32_t e, uint32_t k) const;

    // Surfaces only: corners (front = counter-clockwise), unit normal, the input triangle.
    const std::array<Vec3f, 3>& corners(uint32_t e) const { return corners_[surface_index(e)]; }
    Vec3f normal(uint32_t e) const { return scene_->normal[triangle(e)]; }
    uint32_t triangle(uint32_t e) const { return triangle_[surface_index(e)]; }
    uint32_t material(uint32_t e) const { return scene_->material[triangle(e)]; }
    Vec3f centroid(uint32_t e) const;

    // Every element: area (m^2) and a bounding box.
    float area(uint32_t e) const;
    Bounds3f bounds(uint32_t e) const;
    // Subdivision depth below the input triangle (0 for input triangles and clusters).
    uint32_t level(uint32_t e) const { return is_cluster(e) ? 0 : level_[surface_index(e)]; }

    // Splits surface element e into its 4 midpoint children (no-op if already split) and
    // returns the first child's id.
    uint32_t subdivide(uint32_t e);

    // The root surface element (a tree leaf) of input triangle t.
    uint32_t element_of_triangle(uint32_t t) const { return element_of_triangle_[t]; }

    const Scene& scene() const { return *scene_; }
    // The same geometry with other materials or lights (re-lighting a solved hierarchy):
    // CHECKs that the triangle count matches.
    void rebind(const Scene& scene);
    const ClusterTree& tree() const { return *tree_; }

private:
    // Surface data is stored for tree leaves too; surface_index maps an element id to it.
    uint32_t surface_index(uint32_t e) const { return surface_of_[e]; }

    const Scene* scene_;
    const ClusterTree* tree_;
    std::vector<uint32_t> parent_;
    std::vector<uint32_t> first_child_;  // split surfaces: first of 4 children; else kNone
    std::vector<uint32_t> surface_of_;   // element id -> surface slot, kNone for clusters
    std::vector<uint32_t> element_of_triangle_;
    // Per surface slot.
    std::vector<std::array<Vec3f, 3>> corners_;
    std::vector<uint32_t> triangle_;
    std::vector<float> surface_area_;
    std::vector<uint8_t> level_;
};

}  // namespace clusterbake
