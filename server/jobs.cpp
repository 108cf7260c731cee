#include "jobs.h"

#include <algorithm>
#include <random>

#include "clusterbake/log.h"

namespace clusterbake::server {
namespace {

double seconds_between(Job::Clock::time_point from, Job::Clock::time_point to) {
    return std::chrono::duration<double>(to - from).count();
}

}  // namespace

const char* job_state_name(JobState state) {
    switch (state) {
        case JobState::kQueued: return "queued";
        case JobState::kRunning: return "running";
        case JobState::kDone: return "done";
        case JobState::kFailed: return "failed";
        case JobState::kCancelled: return "cancelled";
    }
    return "unknown";
}

std::string new_job_id() {
    static std::mutex mutex;
    static std::random_device device;
    static std::mt19937_64 engine = [] {
        std::seed_seq seed{device(), device(), device(), device(), device(), device()};
        return std::mt19937_64(seed);
    }();
    static constexpr char kHex[] = "0123456789abcdef";
    const std::lock_guard<std::mutex> lock(mutex);
    // The engine's state is seeded from the OS once; each id mixes in fresh OS randomness too,
    // so ids do not follow from each other.
    std::string id;
    for (int word = 0; word < 2; ++word) {
        const uint64_t bits = engine() ^ (uint64_t(device()) << 32 | device());
        for (int i = 0; i < 16; ++i) id += kHex[(bits >> (4 * i)) & 15];
    }
    return id;
}

// ---- Job ---------------------------------------------------------------------------------------

Job::Job(std::string id, BakeInput input)
    : id_(std::move(id)),
      scene_id_(input.scene_id),
      input_(std::move(input)),
      created_(Clock::now()) {}

void Job::release_input() { input_ = BakeInput{}; }

JobState Job::state() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return state_;
}

bool Job::finished() const {
    const JobState s = state();
    return s != JobState::kQueued && s != JobState::kRunning;
}

std::shared_ptr<const BakeOutput> Job::output() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return output_;
}

std::optional<ApiError> Job::error() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return error_;
}

void Job::wait() const {
    std::unique_lock<std::mutex> lock(mutex_);
    finished_cv_.wait(lock, [&] {
        return state_ != JobState::kQueued && state_ != JobState::kRunning;
    });
}

void Job::cancel(CancelReason reason) {
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        if (cancel_reason_ == CancelReason::kNone) cancel_reason_ = reason;
    }
    progress_.cancel();
}

CancelReason Job::cancel_reason() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return cancel_reason_;
}

double Job::queue_seconds() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (state_ == JobState::kQueued) return seconds_between(created_, Clock::now());
    return seconds_between(created_, started_ == Clock::time_point() ? ended_ : started_);
}

double Job::run_seconds() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (started_ == Clock::time_point()) return 0.0;
    return seconds_between(started_, state_ == JobState::kRunning ? Clock::now() : ended_);
}

Job::Clock::time_point Job::started() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return started_;
}

void Job::mark_running() {
    const std::lock_guard<std::mutex> lock(mutex_);
    state_ = JobState::kRunning;
    started_ = Clock::now();
}

void Job::finish(std::shared_ptr<const BakeOutput> output) {
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        state_ = JobState::kDone;
        ended_ = Clock::now();
        output_ = std::move(output);
    }
    finished_cv_.notify_all();
}

void Job::fail(JobState state, ApiError error) {
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        state_ = state;
        ended_ = Clock::now();
        error_ = std::move(error);
    }
    finished_cv_.notify_all();
}

nlohmann::json Job::status_json() const {
    const double queued_for = queue_seconds(), ran_for = run_seconds();
    const ProgressSnapshot snapshot = progress_.snapshot();
    const std::lock_guard<std::mutex> lock(mutex_);
    nlohmann::json progress;
    if (state_ == JobState::kQueued) {
        progress = {{"stage", "queued"}, {"detail", ""}, {"fraction", 0.0}, {"eta_s", nullptr}};
    } else if (state_ == JobState::kDone) {
        progress = {{"stage", "done"}, {"detail", ""}, {"fraction", 1.0}, {"eta_s", 0.0}};
    } else {
        progress = {{"stage", snapshot.stage},
                    {"detail", snapshot.detail},
                    {"fraction", snapshot.fraction},
                    {"eta_s", snapshot.eta_seconds < 0 ? nlohmann::json(nullptr)
                                                        : nlohmann::json(snapshot.eta_seconds)}};
    }
    progress["elapsed_s"] = ran_for;
    nlohmann::json status = {{"id", id_},
                             {"state", job_state_name(state_)},
                             {"progress", progress},
                             {"report", output_ ? output_->report : nlohmann::json(nullptr)},
                             {"error", error_ ? error_->to_json() : nlohmann::json(nullptr)},
                             {"queue_seconds", queued_for},
                             {"run_seconds", ran_for}};
    if (!scene_id_.empty()) status["scene_id"] = scene_id_;
    return status;
}

// ---- InProcessQueue ----------------------------------------------------------------------------

InProcessQueue::InProcessQueue(QueueSettings settings, JobRunner runner, Metrics* metrics)
    : settings_([&] {
          settings.workers = std::max(1u, settings.workers);
          return settings;
      }()),
      runner_(std::move(runner)),
      metrics_(metrics) {
    for (unsigned i = 0; i < settings_.workers; ++i)
        workers_.emplace_back([this] { work(); });
    watchdog_ = std::thread([this] { watch(); });
}

InProcessQueue::~InProcessQueue() { shutdown(); }

Admission InProcessQueue::submit(std::shared_ptr<Job> job) {
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        if (stopping_) return Admission::kShuttingDown;
        if (at_capacity()) {
            if (metrics_) metrics_->count_rejected();
            return Admission::kQueueFull;
        }
        jobs_[job->id()] = job;
        pending_.push_back(std::move(job));
    }
    work_cv_.notify_one();
    return Admission::kAccepted;
}

std::shared_ptr<Job> InProcessQueue::find(const std::string& id) const {
    const std::lock_guard<std::mutex> lock(mutex_);
    auto it = jobs_.find(id);
    return it == jobs_.end() ? nullptr : it->second;
}

bool InProcessQueue::cancel_or_forget(const std::string& id) {
    std::shared_ptr<Job> job;
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        auto it = jobs_.find(id);
        if (it == jobs_.end()) return false;
        job = it->second;
        auto queued = std::find(pending_.begin(), pending_.end(), job);
        if (queued != pending_.end()) {
            // Never started: cancelled now, no worker involved.
            pending_.erase(queued);
            job->cancel(CancelReason::kUser);
            job->fail(JobState::kCancelled, {409, "cancelled", "cancelled before it started"});
            if (metrics_) metrics_->count_bake("cancelled", 0.0);
            retain(job);
            return true;
        }
        if (job->finished()) {
            auto kept = std::find(finished_.begin(), finished_.end(), job);
            if (kept != finished_.end()) {
                if (auto output = job->output()) finished_bytes_ -= output->bytes();
                finished_.erase(kept);
            }
            jobs_.erase(it);
            return true;
        }
    }
    job->cancel(CancelReason::kUser);  // running: the engine stops within a second
    return true;
}

bool InProcessQueue::full() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return at_capacity();
}

bool InProcessQueue::at_capacity() const {
    // Counting the running jobs too means --max-queue 0 still runs a job when a worker is
    // idle, and a job just taken by a worker frees its queue slot at once.
    return pending_.size() + running_.size() >= settings_.max_queue + settings_.workers;
}

QueueGauges InProcessQueue::gauges() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return {pending_.size(), running_.size(), finished_.size(), settings_.workers,
            settings_.max_queue};
}

void InProcessQueue::shutdown() {
    std::vector<std::shared_ptr<Job>> cancelled;
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        if (stopping_ && workers_.empty()) return;
        stopping_ = true;
        for (const auto& job : running_) job->cancel(CancelReason::kShutdown);
        cancelled.assign(pending_.begin(), pending_.end());
        pending_.clear();
        for (const auto& job : cancelled) {
            job->cancel(CancelReason::kShutdown);
            job->fail(JobState::kCancelled,
                      {503, "shutting_down", "the server is shutting down"});
            retain(job);
        }
    }
    work_cv_.notify_all();
    watch_cv_.notify_all();
    for (std::thread& worker : workers_) worker.join();
    workers_.clear();
    if (watchdog_.joinable()) watchdog_.join();
}

void InProcessQueue::work() {
    for (;;) {
        std::shared_ptr<Job> job;
        {
            std::unique_lock<std::mutex> lock(mutex_);
            work_cv_.wait(lock, [&] { return stopping_ || !pending_.empty(); });
            if (stopping_) return;  // shutdown() has cancelled what was pending
            job = std::move(pending_.front());
            pending_.pop_front();
            running_.push_back(job);
            job->mark_running();
        }
        try {
            runner_(*job);
        } catch (const std::exception& e) {
            job->fail(JobState::kFailed, {500, "internal", std::string("unexpected: ") + e.what()});
        } catch (...) {
            job->fail(JobState::kFailed, {500, "internal", "unexpected exception"});
        }
        if (!job->finished())
            job->fail(JobState::kFailed, {500, "internal", "the job ended without a result"});
        if (metrics_) metrics_->count_bake(job_state_name(job->state()), job->run_seconds());
        const std::lock_guard<std::mutex> lock(mutex_);
        running_.erase(std::find(running_.begin(), running_.end(), job));
        retain(job);
    }
}

void InProcessQueue::watch() {
    if (settings_.job_timeout_s <= 0) return;
    const auto limit = std::chrono::duration_cast<Job::Clock::duration>(
        std::chrono::duration<double>(settings_.job_timeout_s));
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stopping_) {
        watch_cv_.wait_for(lock, std::chrono::milliseconds(100));
        const Job::Clock::time_point now = Job::Clock::now();
        for (const auto& job : running_)
            if (now - job->started() > limit && job->cancel_reason() == CancelReason::kNone) {
                log_warning("bake " + job->id() + ": over --job-timeout-s, cancelling");
                job->cancel(CancelReason::kTimeout);
            }
    }
}

void InProcessQueue::retain(const std::shared_ptr<Job>& job) {
    job->release_input();  // finished: no worker reads it any more
    finished_.push_back(job);
    if (auto output = job->output()) finished_bytes_ += output->bytes();
    while (finished_.size() > settings_.max_retained ||
           (finished_bytes_ > settings_.max_retained_bytes && finished_.size() > 1)) {
        const std::shared_ptr<Job> oldest = finished_.front();
        finished_.pop_front();
        if (auto output = oldest->output()) finished_bytes_ -= output->bytes();
        jobs_.erase(oldest->id());
    }
}

}  // namespace clusterbake::server
