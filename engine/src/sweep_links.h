// The solver's links packed for its sweeps (radiosity.cpp). During refinement each receiver
// keeps its links in a vector of its own, with the bounds the oracle needs; a sweep needs only
// the sender and the coefficient, and reads every link once per sweep, tens of times per round.
// Read from the per-receiver vectors, a sweep of the Cornell box's 1M links took 25 ns per link,
// waiting on memory; packed in the order the sweep visits the receivers, 8 bytes a link, it
// streams them. Each receiver's surface senders come first, then its cluster senders, so the
// sweep does not ask for every link which kind its sender is. Links that carry nothing
// (coefficient 0: kept only for later refinement) are left out.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "clusterbake/element_hierarchy.h"
#include "link_evaluator.h"

namespace clusterbake {

class SweepLinks {
public:
    struct Entry {
        uint32_t sender;
        float coefficient;
    };

    // Packs `links` (indexed by receiver element) in the sweep's order: depth first from the
    // root element 0, a cluster's 2 children and a split surface's 4 in order.
    void build(const ElementHierarchy& elements, const std::vector<std::vector<Link>>& links);

    std::span<const Entry> senders(uint32_t receiver) const {
        const Range& r = ranges_[receiver];
        return {entries_.data() + r.first, entries_.data() + r.end};
    }
    std::span<const Entry> surface_senders(uint32_t receiver) const {
        const Range& r = ranges_[receiver];
        return {entries_.data() + r.first, entries_.data() + r.clusters};
    }
    std::span<const Entry> cluster_senders(uint32_t receiver) const {
        const Range& r = ranges_[receiver];
        return {entries_.data() + r.clusters, entries_.data() + r.end};
    }
    size_t size() const { return entries_.size(); }

private:
    struct Range {
        uint32_t first = 0, clusters = 0, end = 0;
    };
    std::vector<Range> ranges_;  // by receiver element
    std::vector<Entry> entries_;
};

}  // namespace clusterbake
