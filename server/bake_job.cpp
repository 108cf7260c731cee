#include "bake_job.h"

#include <cstdio>

#include "clusterbake/log.h"

namespace clusterbake::server {
namespace {

// The report names cache files by their paths ("cache hit: /srv/cache/ab12.cbh"); a client
// needs the file's name at most, not where the server keeps its cache.
std::string without_cache_paths(std::string text, const Store& store) {
    const std::string prefix = store.where("");
    if (prefix.empty()) return text;
    for (size_t at = text.find(prefix); at != std::string::npos; at = text.find(prefix, at))
        text.replace(at, prefix.size(), "cache:");
    return text;
}

void fail_job(Job& job, const Status& status, Failing failing, const BakeContext& context) {
    if (status.code() == StatusCode::kCancelled) {
        const CancelReason reason = job.cancel_reason();
        job.fail(reason == CancelReason::kTimeout ? JobState::kFailed : JobState::kCancelled,
                 cancelled_error(reason, context.job_timeout_s));
        return;
    }
    ApiError error = error_from_status(status, failing);
    log_warning("bake " + job.id() + ": " + status.to_string());
    job.fail(JobState::kFailed, std::move(error));
}

}  // namespace

ApiError cancelled_error(CancelReason reason, double job_timeout_s) {
    switch (reason) {
        case CancelReason::kTimeout: {
            char limit[32];
            std::snprintf(limit, sizeof limit, "%g", job_timeout_s);
            return {504, "timeout",
                    std::string("the bake ran longer than the server's limit of ") + limit +
                        " s (--job-timeout-s) and was cancelled",
                    {{"job_timeout_s", job_timeout_s}}};
        }
        case CancelReason::kShutdown:
            return {503, "shutting_down", "the server is shutting down; the bake was cancelled"};
        case CancelReason::kUser:
        case CancelReason::kNone: break;
    }
    return {409, "cancelled", "the bake was cancelled"};
}

void run_bake_job(Job& job, BakeContext& context) {
    const BakeInput& input = job.input();
    BakeProgress& progress = job.progress();
    if (progress.cancelled()) {
        fail_job(job, Status(StatusCode::kCancelled, "cancelled"), Failing::kBake, context);
        return;
    }
    BakeSettings settings = input.options.settings;
    settings.preview = true;  // GET /v1/bakes/{id}/preview.png is always there

    HierarchyHandle hierarchy = input.hierarchy;
    std::string hierarchy_from = "memory";
    if (!hierarchy) {
        HierarchySettings hierarchy_settings;
        hierarchy_settings.threads = settings.threads;
        Expected<HierarchyHandle> prepared =
            prepare_hierarchy(*input.scene, hierarchy_settings, &context.store, &progress);
        if (!prepared) {
            fail_job(job, prepared.status(), Failing::kBake, context);
            return;
        }
        hierarchy = std::move(*prepared);
        const HierarchyInfo& hierarchy_info = info(*hierarchy);
        hierarchy_from = hierarchy_info.cache == "hit" ? "store" : "built";
        // A damaged cache file was rebuilt, a store could not be written: the operator's to know.
        for (const std::string& warning : hierarchy_info.warnings)
            log_warning("bake " + job.id() + ": hierarchy: " + warning);
        if (!input.scene_id.empty()) context.scenes.remember_hierarchy(input.scene_id, hierarchy);
    } else {
        context.janitor.touch(info(*hierarchy).location);
    }
    const bool reused = hierarchy_from != "built";
    context.metrics.count_hierarchy(reused);

    // Stored scenes keep their solved links: the next re-light starts from them.
    Relight relight{input.links, nullptr};
    const bool stored = !input.scene_id.empty();
    Expected<BakeResult> baked = bake(*input.scene, *hierarchy, input.options.lighting, settings,
                                      &progress, stored ? &relight : nullptr);
    if (!baked) {
        fail_job(job, baked.status(), Failing::kBake, context);
        return;
    }
    if (stored && relight.solved) context.scenes.remember_links(input.scene_id, relight.solved);
    auto output = std::make_shared<BakeOutput>();
    output->glb = std::move(baked->glb);
    output->preview_png = std::move(baked->preview_png);
    nlohmann::json report =
        nlohmann::json::parse(without_cache_paths(report_json(baked->report), context.store),
                              nullptr, false);
    if (!report.is_object()) report = nlohmann::json::object();  // never expected; keep going
    report["hierarchy_cache"] = reused ? "hit" : "miss";
    // The engine's "relight" says whether the links were reused; the service adds the
    // hierarchy's part.
    nlohmann::json& relit = report["relight"];
    if (!relit.is_object()) relit = nlohmann::json::object();
    relit["hierarchy"] = reused;
    relit["hierarchy_from"] = hierarchy_from;
    relit["links"] = baked->report.links_reused;
    report["queue_seconds"] = job.queue_seconds();
    report["run_seconds"] = job.run_seconds();
    if (!input.scene_id.empty()) report["scene_id"] = input.scene_id;
    output->report = std::move(report);
    job.finish(std::move(output));
    context.janitor.evict();
}

}  // namespace clusterbake::server
