#include "metrics.h"

#include <sstream>

namespace clusterbake::server {

void Metrics::count_request(int status, size_t bytes_in, size_t bytes_out) {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++requests_by_status_[status];
    bytes_in_ += bytes_in;
    bytes_out_ += bytes_out;
}

void Metrics::count_bake(const std::string& state, double run_seconds) {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++bakes_by_state_[state];
    if (run_seconds <= 0) return;
    // Buckets are cumulative in the exposition; here each observation lands in its first.
    for (size_t i = 0; i < kBakeSecondsBuckets.size(); ++i)
        if (run_seconds <= kBakeSecondsBuckets[i]) {
            ++bake_buckets_[i];
            break;
        }
    ++bake_count_;
    bake_seconds_sum_ += run_seconds;
}

void Metrics::count_rejected() {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++rejected_;
}

void Metrics::count_hierarchy(bool hit) {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++(hit ? hierarchy_hits_ : hierarchy_misses_);
}

void Metrics::count_scene_upload() {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++scene_uploads_;
}

double Metrics::mean_bake_seconds() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return bake_count_ == 0 ? 1.0 : bake_seconds_sum_ / double(bake_count_);
}

std::string Metrics::prometheus_text(const QueueGauges& gauges) const {
    const std::lock_guard<std::mutex> lock(mutex_);
    std::ostringstream out;
    out.precision(17);
    out << "# HELP clusterbake_bakes_total Bakes finished, by final state.\n"
           "# TYPE clusterbake_bakes_total counter\n";
    for (const char* state : {"done", "failed", "cancelled"}) {
        auto it = bakes_by_state_.find(state);
        out << "clusterbake_bakes_total{state=\"" << state << "\"} "
            << (it == bakes_by_state_.end() ? 0 : it->second) << "\n";
    }
    out << "# HELP clusterbake_bakes Bakes not finished yet, by state.\n"
           "# TYPE clusterbake_bakes gauge\n"
        << "clusterbake_bakes{state=\"queued\"} " << gauges.queued << "\n"
        << "clusterbake_bakes{state=\"running\"} " << gauges.running << "\n"
        << "# HELP clusterbake_queue_length Bakes waiting for a worker.\n"
           "# TYPE clusterbake_queue_length gauge\n"
        << "clusterbake_queue_length " << gauges.queued << "\n"
        << "# HELP clusterbake_queue_capacity The queue's cap (--max-queue).\n"
           "# TYPE clusterbake_queue_capacity gauge\n"
        << "clusterbake_queue_capacity " << gauges.max_queue << "\n"
        << "# HELP clusterbake_workers Bake worker threads (--workers).\n"
           "# TYPE clusterbake_workers gauge\n"
        << "clusterbake_workers " << gauges.workers << "\n"
        << "# HELP clusterbake_jobs_retained Finished jobs kept in memory with their results.\n"
           "# TYPE clusterbake_jobs_retained gauge\n"
        << "clusterbake_jobs_retained " << gauges.retained << "\n"
        << "# HELP clusterbake_bakes_rejected_total Bakes refused because the queue was full.\n"
           "# TYPE clusterbake_bakes_rejected_total counter\n"
        << "clusterbake_bakes_rejected_total " << rejected_ << "\n"
        << "# HELP clusterbake_hierarchy_cache_total Hierarchies reused (hit) or built (miss).\n"
           "# TYPE clusterbake_hierarchy_cache_total counter\n"
        << "clusterbake_hierarchy_cache_total{result=\"hit\"} " << hierarchy_hits_ << "\n"
        << "clusterbake_hierarchy_cache_total{result=\"miss\"} " << hierarchy_misses_ << "\n"
        << "# HELP clusterbake_scene_uploads_total Scenes uploaded to POST /v1/scenes.\n"
           "# TYPE clusterbake_scene_uploads_total counter\n"
        << "clusterbake_scene_uploads_total " << scene_uploads_ << "\n";

    out << "# HELP clusterbake_bake_seconds Run time of finished bakes (hierarchy + bake).\n"
           "# TYPE clusterbake_bake_seconds histogram\n";
    uint64_t cumulative = 0;
    for (size_t i = 0; i < kBakeSecondsBuckets.size(); ++i) {
        cumulative += bake_buckets_[i];
        out << "clusterbake_bake_seconds_bucket{le=\"" << kBakeSecondsBuckets[i] << "\"} "
            << cumulative << "\n";
    }
    out << "clusterbake_bake_seconds_bucket{le=\"+Inf\"} " << bake_count_ << "\n"
        << "clusterbake_bake_seconds_sum " << bake_seconds_sum_ << "\n"
        << "clusterbake_bake_seconds_count " << bake_count_ << "\n";

    out << "# HELP clusterbake_http_requests_total Requests answered, by status.\n"
           "# TYPE clusterbake_http_requests_total counter\n";
    for (const auto& [status, count] : requests_by_status_)
        out << "clusterbake_http_requests_total{code=\"" << status << "\"} " << count << "\n";
    out << "# HELP clusterbake_http_received_bytes_total Request body bytes received.\n"
           "# TYPE clusterbake_http_received_bytes_total counter\n"
        << "clusterbake_http_received_bytes_total " << bytes_in_ << "\n"
        << "# HELP clusterbake_http_sent_bytes_total Response body bytes sent.\n"
           "# TYPE clusterbake_http_sent_bytes_total counter\n"
        << "clusterbake_http_sent_bytes_total " << bytes_out_ << "\n";
    return out.str();
}

}  // namespace clusterbake::server
