#include "clusterbake/element_hierarchy.h"

#include "clusterbake/check.h"

namespace clusterbake {

ElementHierarchy::ElementHierarchy(const Scene& scene, const ClusterTree& tree)
    : scene_(&scene), tree_(&tree) {
    CB_CHECK_EQ(tree.triangle_count(), scene.triangle_count());
    const size_t n = tree.node_count();
    parent_.assign(n, kNone);
    first_child_.assign(n, kNone);
    surface_of_.assign(n, kNone);
    element_of_triangle_.assign(scene.triangle_count(), kNone);
    for (uint32_t i = 0; i < n; ++i) {
        if (tree.is_leaf(i)) {
            const uint32_t t = tree.leaf_triangle(i);
            element_of_triangle_[t] = i;
            surface_of_[i] = uint32_t(corners_.size());
            corners_.push_back({scene.p0[t], scene.p1[t], scene.p2[t]});
            triangle_.push_back(t);
            surface_area_.push_back(scene.area[t]);
            level_.push_back(0);
        } else {
            parent_[tree.left_child(i)] = i;
            parent_[tree.right_child(i)] = i;
        }
    }
}

uint32_t ElementHierarchy::child_count(uint32_t e) const {
    if (is_cluster(e)) return 2;
    return first_child_[e] == kNone ? 0 : 4;
}

uint32_t ElementHierarchy::child(uint32_t e, uint32_t k) const {
    if (is_cluster(e)) return k == 0 ? tree_->left_child(e) : tree_->right_child(e);
    CB_DCHECK(first_child_[e] != kNone && k < 4);
    return first_child_[e] + k;
}

Vec3f ElementHierarchy::centroid(uint32_t e) const {
    if (is_cluster(e)) return tree_->nodes[e].bounds.center();
    const auto& c = corners(e);
    return (c[0] + c[1] + c[2]) * (1.0f / 3.0f);
}

float ElementHierarchy::area(uint32_t e) const {
    return is_cluster(e) ? tree_->area[e] : surface_area_[surface_index(e)];
}

Bounds3f ElementHierarchy::bounds(uint32_t e) const {
    if (e < tree_->node_count()) return tree_->nodes[e].bounds;
    Bounds3f b;
    for (const Vec3f& p : corners(e)) b.grow(p);
    return b;
}

uint32_t ElementHierarchy::subdivide(uint32_t e) {
    CB_CHECK(is_surface(e));
    if (first_child_[e] != kNone) return first_child_[e];
    const std::array<Vec3f, 3> c = corners(e);
    const uint32_t t = triangle(e);
    const float quarter = area(e) * 0.25f;
    const uint8_t depth = uint8_t(level(e) + 1);
    const Vec3f ab = (c[0] + c[1]) * 0.5f, bc = (c[1] + c[2]) * 0.5f, ca = (c[2] + c[0]) * 0.5f;
    // Corner children keep the parent's orientation; the middle one (ab, bc, ca) does too.
    const std::array<Vec3f, 3> kids[4] = {{c[0], ab, ca}, {ab, c[1], bc}, {ca, bc, c[2]}, {ab, bc, ca}};
    const uint32_t first = uint32_t(parent_.size());
    first_child_[e] = first;
    for (const auto& k : kids) {
        parent_.push_back(e);
        first_child_.push_back(kNone);
        surface_of_.push_back(uint32_t(corners_.size()));
        corners_.push_back(k);
        triangle_.push_back(t);
        surface_area_.push_back(quarter);
        level_.push_back(depth);
    }
    return first;
}

void ElementHierarchy::rebind(const Scene& scene) {
    CB_CHECK_EQ(scene.triangle_count(), scene_->triangle_count());
    scene_ = &scene;
}

}  // namespace clusterbake
