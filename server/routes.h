// The service's routes (DESIGN.md 7): each a function from HttpRequest to HttpResponse, over
// the engine's bake API, the job queue and the scene store. No sockets here: http_adapter.h
// carries requests in and out.
//
//   GET    /healthz                       200 {"status": "ok"} (no token needed)
//   GET    /metrics                       Prometheus text
//   GET    /v1/options                    the option keys with type, default and range
//   POST   /v1/bake                       scene (+ options): waits; 200 model/gltf-binary
//   POST   /v1/bakes                      scene (+ options): 202 {"id", "status_url"}
//   GET    /v1/bakes/{id}                 state, progress, report, error
//   GET    /v1/bakes/{id}/result          the baked GLB (409 until done)
//   GET    /v1/bakes/{id}/preview.png     its preview
//   DELETE /v1/bakes/{id}                 cancels a queued or running bake; forgets a finished one
//   POST   /v1/scenes                     scene: 201 {"scene_id", "triangles", "hierarchy_cache"}
//   GET    /v1/scenes/{scene_id}          what is known of a stored scene
//   DELETE /v1/scenes/{scene_id}          forgets it
//   POST   /v1/scenes/{scene_id}/bakes    options: re-light, 202 as POST /v1/bakes
//   POST   /v1/scenes/{scene_id}/bake     options: re-light and wait, as POST /v1/bake
//
// A scene comes as the "scene" part of a multipart/form-data body (beside an "options" part:
// one JSON object of parse_bake_options keys, and an optional "sky_exr" part), or as the raw
// body (model/gltf-binary, model/gltf+json or application/octet-stream; options then in the
// query parameter "options"). Routes without a scene take the options as a JSON body.
#pragma once

#include <atomic>

#include "cache_janitor.h"
#include "clusterbake/clusterbake.h"
#include "config.h"
#include "http_adapter.h"
#include "jobs.h"
#include "metrics.h"
#include "scene_store.h"

namespace clusterbake::server {

struct ServiceContext {
    const ServerConfig& config;
    Store& store;
    SceneStore& scenes;
    JobQueue& jobs;
    Metrics& metrics;
    CacheJanitor& janitor;
    const std::atomic<bool>& stopping;  // set on SIGTERM/SIGINT: new work gets 503
};

class Routes {
public:
    explicit Routes(ServiceContext context) : context_(context) {}
    // Answers any request: every failure, unexpected ones included, is the one error shape.
    HttpResponse handle(const HttpRequest& request) const;

private:
    HttpResponse route(const HttpRequest& request) const;
    HttpResponse bake_upload(const HttpRequest& request, bool wait) const;
    HttpResponse bake_stored(const HttpRequest& request, const std::string& scene_id,
                             bool wait) const;
    HttpResponse bake_status(const std::string& id) const;
    HttpResponse bake_output(const std::string& id, bool preview) const;
    HttpResponse bake_delete(const std::string& id) const;
    HttpResponse scene_upload(const HttpRequest& request) const;
    HttpResponse scene_status(const std::string& scene_id) const;
    HttpResponse scene_delete(const std::string& scene_id) const;
    HttpResponse options_list() const;
    HttpResponse metrics_text() const;
    // 429 (queue full) or 503 (shutting down), with Retry-After.
    HttpResponse refusal(Admission admission) const;
    // Queues `input`; waits and answers with the GLB, or answers 202 at once.
    HttpResponse submit(BakeInput input, bool wait) const;
    bool authorized(const HttpRequest& request) const;

    ServiceContext context_;
};

}  // namespace clusterbake::server
