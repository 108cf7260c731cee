#include "clusterbake/hierarchy_stats.h"

#include <algorithm>
#include <limits>
#include <vector>

namespace clusterbake {

double sah_cost(const ClusterTree& tree) {
    if (tree.empty()) return 0.0;
    double sum = 0.0;
    for (const ClusterNode& node : tree.nodes) sum += node.bounds.surface_area();
    const double root = tree.nodes[0].bounds.surface_area();
    return root > 0.0 ? sum / root : 0.0;
}

uint32_t smallest_covering_node(const ClusterTree& tree, uint32_t first, uint32_t last) {
    uint32_t node = 0;
    // Child ranges partition the parent's, so at most one child can cover [first, last].
    while (!tree.is_leaf(node)) {
        const uint32_t left = tree.left_child(node);
        const ClusterNode& l = tree.nodes[left];
        if (last < l.first_triangle + l.triangle_count) {
            node = left;
        } else if (first >= l.first_triangle + l.triangle_count) {
            node = tree.right_child(node);
        } else {
            break;
        }
    }
    return node;
}

ObjectCoherence object_coherence(const Scene& scene, const ClusterTree& tree) {
    ObjectCoherence result;
    if (tree.empty()) return result;
    // Where each triangle sits in the tree's order.
    std::vector<uint32_t> position(scene.triangle_count());
    for (uint32_t p = 0; p < tree.triangle_order.size(); ++p) position[tree.triangle_order[p]] = p;

    const uint32_t kNone = std::numeric_limits<uint32_t>::max();
    std::vector<uint32_t> lowest(scene.objects.size(), kNone), highest(scene.objects.size(), 0);
    std::vector<uint32_t> count(scene.objects.size(), 0);
    for (size_t t = 0; t < scene.triangle_count(); ++t) {
        const uint32_t o = scene.object[t];
        lowest[o] = std::min(lowest[o], position[t]);
        highest[o] = std::max(highest[o], position[t]);
        ++count[o];
    }
    double sum = 0.0, weighted = 0.0, weight = 0.0;
    for (size_t o = 0; o < scene.objects.size(); ++o) {
        if (count[o] == 0) continue;
        const uint32_t node = smallest_covering_node(tree, lowest[o], highest[o]);
        const double ratio = double(count[o]) / double(tree.nodes[node].triangle_count);
        sum += ratio;
        weighted += ratio * count[o];
        weight += count[o];
        ++result.objects;
    }
    if (result.objects > 0) {
        result.mean = sum / result.objects;
        result.triangle_weighted = weighted / weight;
    }
    return result;
}

}  // namespace clusterbake
