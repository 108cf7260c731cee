#include "sweep_links.h"

#include <cstdint>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "clusterbake/check.h"

namespace clusterbake {

void SweepLinks::build(const ElementHierarchy& elements,
                       const std::vector<std::vector<Link>>& links) {
    const size_t n = elements.size();
    ranges_.assign(n, Range{});
    entries_.clear();
    if (n == 0) return;
    // The receivers in the sweep's order (serial, but only one step per element).
    std::vector<uint32_t> order;
    order.reserve(n);
    std::vector<uint32_t> stack{0};
    while (!stack.empty()) {
        const uint32_t e = stack.back();
        stack.pop_back();
        order.push_back(e);
        // Pushed in reverse, so that child 0 is visited first, as the sweep does.
        for (uint32_t k = elements.child_count(e); k-- > 0;) stack.push_back(elements.child(e, k));
    }
    // Then, in parallel, each receiver's count of links that carry light, their offsets, and
    // the entries themselves.
    auto carries = [](const Link& l) { return l.coefficient != 0.0f; };
    std::vector<uint32_t> counts(order.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, order.size(), 512),
                      [&](const tbb::blocked_range<size_t>& range) {
                          for (size_t i = range.begin(); i < range.end(); ++i) {
                              uint32_t c = 0;
                              for (const Link& l : links[order[i]]) c += carries(l);
                              counts[i] = c;
                          }
                      });
    uint64_t total = 0;
    for (size_t i = 0; i < order.size(); ++i) {
        ranges_[order[i]].first = uint32_t(total);
        total += counts[i];
        ranges_[order[i]].end = uint32_t(total);
    }
    CB_CHECK_LE(total, uint64_t(UINT32_MAX));  // the ranges are 32-bit offsets
    entries_.resize(total);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, order.size(), 512),
                      [&](const tbb::blocked_range<size_t>& range) {
                          for (size_t i = range.begin(); i < range.end(); ++i) {
                              const uint32_t e = order[i];
                              Range& r = ranges_[e];
                              uint32_t next = r.first;
                              for (const Link& l : links[e])
                                  if (carries(l) && elements.is_surface(l.sender))
                                      entries_[next++] = {l.sender, l.coefficient};
                              r.clusters = next;
                              for (const Link& l : links[e])
                                  if (carries(l) && elements.is_cluster(l.sender))
                                      entries_[next++] = {l.sender, l.coefficient};
                          }
                      });
}

}  // namespace clusterbake
