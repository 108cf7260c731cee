// The service's counters, for GET /metrics in the Prometheus text format (version 0.0.4).
// Thread-safe; counters only go up. Gauges that describe the present (jobs queued and running)
// are read from the job queue when scraped and passed in.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>

namespace clusterbake::server {

struct QueueGauges {
    size_t queued = 0, running = 0, retained = 0;  // retained: finished jobs kept in memory
    size_t workers = 0, max_queue = 0;
};

class Metrics {
public:
    void count_request(int status, size_t bytes_in, size_t bytes_out);
    // A finished bake by its final state ("done", "failed", "cancelled") and, when it ran,
    // its run time (hierarchy + bake).
    void count_bake(const std::string& state, double run_seconds);
    void count_rejected();  // refused because the queue was full
    void count_hierarchy(bool hit);
    void count_scene_upload();

    std::string prometheus_text(const QueueGauges& gauges) const;
    // Mean run time of the finished bakes so far (1 s before the first): for Retry-After.
    double mean_bake_seconds() const;

    // Upper bounds of the bake seconds histogram's buckets (+Inf is implicit).
    static constexpr std::array<double, 10> kBakeSecondsBuckets = {
        0.25, 0.5, 1, 2, 5, 10, 30, 60, 300, 1800};

private:
    mutable std::mutex mutex_;
    std::map<int, uint64_t> requests_by_status_;
    std::map<std::string, uint64_t> bakes_by_state_;
    std::array<uint64_t, kBakeSecondsBuckets.size()> bake_buckets_{};
    uint64_t bake_count_ = 0;
    double bake_seconds_sum_ = 0.0;
    uint64_t bytes_in_ = 0, bytes_out_ = 0;
    uint64_t rejected_ = 0, hierarchy_hits_ = 0, hierarchy_misses_ = 0, scene_uploads_ = 0;
};

}  // namespace clusterbake::server
