// The solver's links packed for its sweeps (radiosity.cpp). During refinement each receiver
// keeps its links in a vector of its own, with the bounds the oracle needs; a sweep needs only
// the sender and the coefficient, and reads every link once per sweep, tens of times per round.
// Read from the per-receiver vectors, a sweep of the Cornell box's 1M links took 25 ns per link,
// waiting on memory; packed in the order the sweep visits the receivers, 8 bytes a link, it
// streams them. Each receiver's surface senders come first, then its cluster senders, so the
// sweep does not ask for every link which kind its sender is. Links that carry nothing
// (coefficient 0: kept only for later refinement) are left out.
//
// A sweep may run the subtrees below the top parallel_depth cluster levels in parallel (the
// parts; the solver uses one part for now, radiosity.cpp says why). Within its part a receiver
// reads B as the sweep updates it (Gauss-Seidel); from anywhere else, as the sweep began, so
// that the result does not depend on which part runs first or on how many threads there are.
// Each entry says which of the two it reads.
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
        uint32_t sender_and_live;  // the sender; the top bit: it is in the receiver's part
        float coefficient;

        static constexpr uint32_t kLive = 0x80000000u;
        uint32_t sender() const { return sender_and_live & ~kLive; }
        bool live() const { return (sender_and_live & kLive) != 0; }
    };

    // Packs `links` (indexed by receiver element) in the sweep's order: depth first from the
    // root element 0, a cluster's 2 children and a split surface's 4 in order. The parts are
    // the subtrees of the nodes just below the clusters of depth < parallel_depth (the root
    // has depth 0); parallel_depth 0 makes the whole hierarchy one part.
    void build(const ElementHierarchy& elements, const std::vector<std::vector<Link>>& links,
               int parallel_depth);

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
