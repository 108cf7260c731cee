// The work of one bake job, run by a queue worker (jobs.h JobRunner): prepare the hierarchy
// unless the scene's is in memory, bake with a preview, and assemble the service's report:
// the engine's report_json plus what the service knows,
//
//     "hierarchy_cache": "hit" | "miss"   reused (memory or store) or built by this bake
//     "relight": {"hierarchy": true|false, "hierarchy_from": "memory"|"store"|"built",
//                 "links": true|false, "links_reused", "reused_links", "why"}
//                 (links: whether the solve started from the scene's last solved links)
//     "queue_seconds", "run_seconds"
#pragma once

#include "cache_janitor.h"
#include "clusterbake/clusterbake.h"
#include "jobs.h"
#include "metrics.h"
#include "scene_store.h"

namespace clusterbake::server {

struct BakeContext {
    Store& store;
    SceneStore& scenes;
    CacheJanitor& janitor;
    Metrics& metrics;
    double job_timeout_s = 0;  // for the message of a timed-out job
};

void run_bake_job(Job& job, BakeContext& context);

// The error of a job the engine stopped because of `reason`: 409 "cancelled" (a DELETE),
// 504 "timeout" (--job-timeout-s), 503 "shutting_down".
ApiError cancelled_error(CancelReason reason, double job_timeout_s);

}  // namespace clusterbake::server
