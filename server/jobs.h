// Bake jobs and the queue that runs them (DESIGN.md 7: "the job queue, behind one interface;
// in-process first"). A Job is one bake request with its progress, state and, once finished,
// its output or its error; JobQueue admits jobs up to a cap, runs them on worker threads
// through a JobRunner (bake_job.h: the engine calls), cancels them on request, on a timeout or
// at shutdown, and keeps the last finished ones with their results for their owners to fetch.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "clusterbake/clusterbake.h"
#include "errors.h"
#include "metrics.h"

namespace clusterbake::server {

enum class JobState { kQueued, kRunning, kDone, kFailed, kCancelled };
const char* job_state_name(JobState state);  // "queued", "running", "done", ...

// Who stopped a job, which decides its final state: a user's DELETE and a shutdown leave it
// cancelled, the --job-timeout-s watchdog leaves it failed with error "timeout".
enum class CancelReason { kNone, kUser, kTimeout, kShutdown };

// What a job bakes. The scene is imported before the job is queued, so a bad upload is
// refused at once with its status instead of becoming a failed job.
struct BakeInput {
    std::shared_ptr<const ImportedScene> scene;
    HierarchyHandle hierarchy;  // already prepared (a stored scene in memory); null: prepare it
    std::string scene_id;       // the stored scene's id; "" for a one-shot upload
    std::shared_ptr<const RelightLinks> links;  // the scene's last solved links, if kept
    BakeOptions options;
};

struct BakeOutput {
    std::vector<uint8_t> glb, preview_png;
    nlohmann::json report;  // the engine's report and the service's additions (bake_job.h)
    size_t bytes() const { return glb.size() + preview_png.size(); }
};

class Job {
public:
    using Clock = std::chrono::steady_clock;

    Job(std::string id, BakeInput input);
    Job(const Job&) = delete;
    Job& operator=(const Job&) = delete;

    const std::string& id() const { return id_; }
    // What to bake; only the runner reads it, and only until the job has finished.
    const BakeInput& input() const { return input_; }
    const std::string& scene_id() const { return scene_id_; }
    BakeProgress& progress() { return progress_; }

    JobState state() const;
    bool finished() const;
    // {"id", "state", "scene_id", "progress": {"stage", "fraction", "eta_s", ...},
    //  "report": {...} | null, "error": {"code", "message", "details"} | null,
    //  "queue_seconds", "run_seconds"}
    nlohmann::json status_json() const;
    std::shared_ptr<const BakeOutput> output() const;  // null unless done
    std::optional<ApiError> error() const;             // set when failed or cancelled

    // Blocks until the job has finished.
    void wait() const;
    // Asks the job to stop (the engine polls its BakeProgress); the first reason given sticks.
    void cancel(CancelReason reason);
    CancelReason cancel_reason() const;

    // Seconds waiting for a worker, and running (so far, while running).
    double queue_seconds() const;
    double run_seconds() const;
    Clock::time_point started() const;

    // The queue's and the runner's: state changes. finish()/fail() wake the waiters.
    void mark_running();
    void finish(std::shared_ptr<const BakeOutput> output);
    void fail(JobState state, ApiError error);  // state kFailed or kCancelled
    // Drops the input (the scene, its hierarchy, the options) of a finished job, which the
    // queue keeps around for its result: up to 256 imported scenes would otherwise stay too.
    void release_input();

private:
    const std::string id_;
    const std::string scene_id_;
    BakeInput input_;
    BakeProgress progress_;
    mutable std::mutex mutex_;
    mutable std::condition_variable finished_cv_;
    JobState state_ = JobState::kQueued;
    CancelReason cancel_reason_ = CancelReason::kNone;
    Clock::time_point created_, started_, ended_;
    std::shared_ptr<const BakeOutput> output_;
    std::optional<ApiError> error_;
};

// A random 128-bit job id, 32 lowercase hex digits (unguessable: ids are the only key to a
// result when the server runs without a token).
std::string new_job_id();

// Runs one job to its end: prepares, bakes and calls job.finish() or job.fail(). Called on a
// queue worker; must not throw (the queue fails the job with 500 if it does).
using JobRunner = std::function<void(Job& job)>;

enum class Admission { kAccepted, kQueueFull, kShuttingDown };

class JobQueue {
public:
    virtual ~JobQueue() = default;
    // Queues `job`, or says why not (nothing is queued then).
    virtual Admission submit(std::shared_ptr<Job> job) = 0;
    // A job, queued, running or finished and still retained; null when unknown.
    virtual std::shared_ptr<Job> find(const std::string& id) const = 0;
    // Cancels a queued job (cancelled at once) or a running one (when the engine stops);
    // drops a finished one and its result. False when the id is unknown.
    virtual bool cancel_or_forget(const std::string& id) = 0;
    // True when a submit now would be refused as full (for refusing before importing).
    virtual bool full() const = 0;
    virtual QueueGauges gauges() const = 0;
    // Stops taking jobs, cancels queued and running ones, and joins the workers.
    virtual void shutdown() = 0;
};

struct QueueSettings {
    unsigned workers = 1;
    size_t max_queue = 16;        // pending jobs, on top of one running per worker
    double job_timeout_s = 0;     // 0 = no timeout
    size_t max_retained = 256;    // finished jobs kept, oldest dropped first
    size_t max_retained_bytes = size_t(1) << 30;  // and their results' bytes (1 GiB)
};

// Worker threads in this process, a FIFO of pending jobs, and a watchdog for the timeout.
class InProcessQueue final : public JobQueue {
public:
    InProcessQueue(QueueSettings settings, JobRunner runner, Metrics* metrics);
    ~InProcessQueue() override;

    Admission submit(std::shared_ptr<Job> job) override;
    std::shared_ptr<Job> find(const std::string& id) const override;
    bool cancel_or_forget(const std::string& id) override;
    bool full() const override;
    QueueGauges gauges() const override;
    void shutdown() override;

private:
    void work();
    void watch();
    void retain(const std::shared_ptr<Job>& job);  // mutex_ held
    bool at_capacity() const;                      // mutex_ held

    const QueueSettings settings_;
    const JobRunner runner_;
    Metrics* const metrics_;
    mutable std::mutex mutex_;
    std::condition_variable work_cv_, watch_cv_;
    std::deque<std::shared_ptr<Job>> pending_;
    std::vector<std::shared_ptr<Job>> running_;
    std::map<std::string, std::shared_ptr<Job>> jobs_;  // every job not yet dropped
    std::deque<std::shared_ptr<Job>> finished_;         // oldest first
    size_t finished_bytes_ = 0;
    bool stopping_ = false;
    std::vector<std::thread> workers_;
    std::thread watchdog_;
};

}  // namespace clusterbake::server
