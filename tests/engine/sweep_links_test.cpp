#include "sweep_links.h"

#include <gtest/gtest.h>

#include <map>
#include <utility>
#include <vector>

#include "clusterbake/cluster_build.h"
#include "clusterbake/scene_generators.h"

namespace clusterbake {
namespace {

// The receivers in the order the solver's sweep visits them: depth first from the root, children
// in order.
std::vector<uint32_t> sweep_order(const ElementHierarchy& elements) {
    std::vector<uint32_t> order;
    auto visit = [&](auto&& self, uint32_t e) -> void {
        order.push_back(e);
        for (uint32_t k = 0; k < elements.child_count(e); ++k) self(self, elements.child(e, k));
    };
    visit(visit, 0);
    return order;
}

TEST(SweepLinks, PacksTheLinksThatCarryLightSurfacesFirstInSweepOrder) {
    const Scene scene = make_cornell_box();
    Expected<ClusterTree> tree = build_cluster_tree(scene);
    ASSERT_TRUE(tree) << tree.status().to_string();
    ElementHierarchy elements(scene, *tree);
    // Split a few triangles twice, so that surface elements interleave with the tree's ids.
    for (uint32_t t = 0; t < scene.triangle_count(); t += 3) {
        const uint32_t first = elements.subdivide(elements.element_of_triangle(t));
        elements.subdivide(first + 3);
    }
    const uint32_t n = uint32_t(elements.size());
    // Every element receives from a spread of senders, clusters and surfaces mixed, and every
    // third link carries nothing.
    std::vector<std::vector<Link>> links(n);
    uint32_t count = 0;
    for (uint32_t r = 0; r < n; ++r)
        for (uint32_t k = 0; k < 1 + r % 7; ++k, ++count) {
            const uint32_t s = (r * 31 + k * 17) % n;
            links[r].push_back({s, count % 3 == 0 ? 0.0f : float(count), 0.0f, 1.0f});
        }

    SweepLinks packed;
    packed.build(elements, links);

    size_t carried = 0;
    size_t next_offset = 0;
    for (uint32_t r : sweep_order(elements)) {
        std::multimap<uint32_t, float> expected_surfaces, expected_clusters;
        for (const Link& l : links[r]) {
            if (l.coefficient == 0.0f) continue;
            ++carried;
            (elements.is_surface(l.sender) ? expected_surfaces : expected_clusters)
                .insert({l.sender, l.coefficient});
        }
        const auto all = packed.senders(r);
        const auto surfaces = packed.surface_senders(r);
        const auto clusters = packed.cluster_senders(r);
        ASSERT_EQ(all.size(), surfaces.size() + clusters.size());
        // Surfaces, then clusters, and receivers laid out one after another in sweep order.
        if (!all.empty()) {
            EXPECT_EQ(all.data(), surfaces.data());
            EXPECT_EQ(surfaces.data() + surfaces.size(), clusters.data());
        }
        EXPECT_EQ(size_t(surfaces.data() - packed.senders(0).data()), next_offset) << r;
        next_offset += all.size();
        std::multimap<uint32_t, float> got_surfaces, got_clusters;
        for (const SweepLinks::Entry& l : surfaces)
            got_surfaces.insert({l.sender, l.coefficient});
        for (const SweepLinks::Entry& l : clusters)
            got_clusters.insert({l.sender, l.coefficient});
        EXPECT_EQ(got_surfaces, expected_surfaces) << r;
        EXPECT_EQ(got_clusters, expected_clusters) << r;
    }
    EXPECT_EQ(packed.size(), carried);
    EXPECT_GT(carried, 0u);
}

}  // namespace
}  // namespace clusterbake
