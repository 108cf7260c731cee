#include "routes.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <functional>
#include <optional>
#include <string_view>
#include <vector>

#include "clusterbake/log.h"
#include "errors.h"
#include "sha256.h"

namespace clusterbake::server {
namespace {

constexpr std::string_view kGlbType = "model/gltf-binary";

// ---- matching ----------------------------------------------------------------------------------

std::vector<std::string> split_path(std::string_view path) {
    std::vector<std::string> segments;
    size_t start = 0;
    while (start <= path.size()) {
        const size_t slash = path.find('/', start);
        const size_t end = slash == std::string_view::npos ? path.size() : slash;
        if (end > start) segments.emplace_back(path.substr(start, end - start));
        if (slash == std::string_view::npos) break;
        start = slash + 1;
    }
    return segments;
}

// True when `path` fits `pattern` ("/v1/bakes/{}"), with the {} segments in `captures`.
bool match(std::string_view pattern, const std::vector<std::string>& path,
           std::vector<std::string>* captures) {
    const std::vector<std::string> want = split_path(pattern);
    if (want.size() != path.size()) return false;
    captures->clear();
    for (size_t i = 0; i < want.size(); ++i) {
        if (want[i] == "{}")
            captures->push_back(path[i]);
        else if (want[i] != path[i])
            return false;
    }
    return true;
}

// ---- bodies ------------------------------------------------------------------------------------

HttpResponse json_response(int status, const nlohmann::json& body) {
    HttpResponse response;
    response.status = status;
    response.content_type = "application/json";
    response.body = body.dump();
    return response;
}

HttpResponse bytes_response(std::string_view content_type, const std::vector<uint8_t>& bytes) {
    HttpResponse response;
    response.content_type = std::string(content_type);
    response.body.assign(bytes.begin(), bytes.end());
    return response;
}

// What a glTF upload looks like: a GLB's magic, or a JSON object (after white space and a
// UTF-8 byte order mark). Anything else is not ours to parse: 415, not 400.
bool looks_like_gltf(std::string_view bytes) {
    if (bytes.size() >= 4 && bytes.substr(0, 4) == "glTF") return true;
    size_t i = bytes.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0;
    while (i < bytes.size() && (bytes[i] == ' ' || bytes[i] == '\t' || bytes[i] == '\r' ||
                                bytes[i] == '\n'))
        ++i;
    return i < bytes.size() && bytes[i] == '{';
}

// A name for messages and the report: the upload's file name, reduced to harmless characters.
std::string upload_name(std::string_view filename, std::string_view bytes) {
    std::string name;
    for (char c : filename.substr(filename.find_last_of("/\\") + 1))
        if (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_')
            name += c;
    if (name.size() > 64) name.resize(64);
    if (name.empty() || name == "." || name == "..")
        name = bytes.substr(0, 4) == "glTF" ? "upload.glb" : "upload.gltf";
    return name;
}

struct SceneUpload {
    std::string bytes;
    std::string name;
    std::string options;  // JSON text, "" when none were sent
    std::vector<uint8_t> sky_exr;
};

ApiError too_large(size_t bytes, size_t cap) {
    return {413, "payload_too_large",
            "the upload is " + std::to_string(bytes) + " bytes, over the server's cap of " +
                std::to_string(cap) + " bytes (--max-upload-mb)",
            {{"bytes", bytes}, {"max_bytes", cap}}};
}

// The scene (and options) of a request that must carry one.
std::optional<ApiError> read_scene_upload(const HttpRequest& request, size_t max_bytes,
                                          bool options_allowed, SceneUpload* out) {
    const std::string type = request.media_type();
    if (request.multipart) {
        for (const HttpRequest::Part& part : request.parts) {
            const bool option_part = part.name == "options" || part.name == "sky_exr";
            const bool known = part.name == "scene" || (options_allowed && option_part);
            if (!known)
                return ApiError{400, "unknown_part",
                                "multipart part '" + part.name + "' is not one of " +
                                    (options_allowed ? "scene, options, sky_exr" : "scene"),
                                {{"part", part.name}}};
        }
        const HttpRequest::Part* scene = request.part("scene");
        if (!scene)
            return ApiError{400, "missing_scene",
                            "the multipart body has no 'scene' part (a .glb, or a .gltf with "
                            "data: URIs)"};
        out->bytes = scene->content;
        out->name = upload_name(scene->filename, scene->content);
        if (const HttpRequest::Part* options = request.part("options"))
            out->options = options->content;
        else if (options_allowed)
            out->options = request.query_value("options");
        if (const HttpRequest::Part* sky = request.part("sky_exr"))
            out->sky_exr.assign(sky->content.begin(), sky->content.end());
    } else if (type == "model/gltf-binary" || type == "model/gltf+json" ||
               type == "application/octet-stream") {
        out->bytes = request.body;
        out->name = upload_name("", request.body);
        if (options_allowed) out->options = request.query_value("options");
    } else {
        return ApiError{415, "unsupported_media_type",
                        "Content-Type '" + type +
                            "' is not a scene upload: send multipart/form-data with a 'scene' "
                            "part, or the scene as model/gltf-binary or model/gltf+json",
                        {{"content_type", type}}};
    }
    if (out->bytes.size() > max_bytes) return too_large(out->bytes.size(), max_bytes);
    if (out->bytes.empty()) return ApiError{400, "missing_scene", "the scene is empty"};
    if (!looks_like_gltf(out->bytes))
        return ApiError{415, "not_gltf",
                        "the scene is not a glTF: neither a GLB (magic \"glTF\") nor a .gltf "
                        "JSON document"};
    return std::nullopt;
}

// The options of a request without a scene: the JSON body itself (or none).
std::optional<ApiError> read_options_body(const HttpRequest& request, std::string* out) {
    const std::string type = request.media_type();
    if (!request.body.empty() && type != "application/json" && !type.empty())
        return ApiError{415, "unsupported_media_type",
                        "Content-Type '" + type + "': send the options as application/json",
                        {{"content_type", type}}};
    if (request.multipart)
        return ApiError{415, "unsupported_media_type",
                        "send the options as an application/json body, not multipart"};
    *out = request.body;
    return std::nullopt;
}

std::optional<ApiError> parse_options(const std::string& text, std::vector<uint8_t> sky_exr,
                                      BakeOptions* out) {
    const bool blank = std::all_of(text.begin(), text.end(), [](char c) {
        return c == ' ' || c == '\t' || c == '\r' || c == '\n';
    });
    std::string key;
    Expected<BakeOptions> options =
        parse_bake_options(blank ? std::string_view("{}") : text, &key);
    if (!options) {
        ApiError error = error_from_status(options.status(), Failing::kOptions);
        error.details["key"] = key;
        return error;
    }
    *out = std::move(*options);
    if (!sky_exr.empty()) out->lighting.sky_exr = std::move(sky_exr);
    return std::nullopt;
}

ImportSettings import_settings(const ServerConfig& config, std::string name) {
    ImportSettings settings;
    settings.name = std::move(name);
    settings.untrusted = true;
    settings.max_bytes = config.max_upload_bytes();
    settings.max_triangles = config.max_triangles;
    return settings;
}

Expected<ImportedScene> import_upload(const ServerConfig& config, const SceneUpload& upload) {
    std::vector<uint8_t> bytes(upload.bytes.begin(), upload.bytes.end());
    return import_scene(std::move(bytes), import_settings(config, upload.name));
}

// Compares secrets in time independent of where they differ, and of their lengths: both sides
// are hashed to 32 bytes first.
bool same_secret(std::string_view a, std::string_view b) {
    const auto ha = sha256({reinterpret_cast<const uint8_t*>(a.data()), a.size()});
    const auto hb = sha256({reinterpret_cast<const uint8_t*>(b.data()), b.size()});
    uint8_t difference = 0;
    for (size_t i = 0; i < ha.size(); ++i) difference |= uint8_t(ha[i] ^ hb[i]);
    return difference == 0;
}

ApiError not_found(const std::string& what, const std::string& id) {
    return {404, "not_found", "no " + what + " '" + id + "'", {{"id", id}}};
}

}  // namespace

// ---- the table ---------------------------------------------------------------------------------

HttpResponse Routes::handle(const HttpRequest& request) const {
    try {
        if (!authorized(request)) {
            HttpResponse response = error_response(
                401, "unauthorized", "this route needs the header 'Authorization: Bearer TOKEN'");
            response.set_header("WWW-Authenticate", "Bearer");
            return response;
        }
        return route(request);
    } catch (const std::bad_alloc&) {
        return error_response(503, "out_of_memory", "the server ran out of memory");
    } catch (const std::exception& e) {
        log_error(std::string("unexpected exception in ") + request.method + " " + request.path +
                  ": " + e.what());
        return error_response(500, "internal", std::string("unexpected: ") + e.what());
    } catch (...) {
        return error_response(500, "internal", "unexpected exception");
    }
}

bool Routes::authorized(const HttpRequest& request) const {
    if (context_.config.token.empty() || request.path == "/healthz") return true;
    const std::string header = request.header("authorization");
    constexpr std::string_view kScheme = "Bearer ";
    if (header.size() < kScheme.size() || header.compare(0, kScheme.size(), kScheme) != 0)
        return false;
    return same_secret(std::string_view(header).substr(kScheme.size()), context_.config.token);
}

HttpResponse Routes::route(const HttpRequest& request) const {
    struct Route {
        std::string_view method, pattern;
        std::function<HttpResponse(const std::vector<std::string>&)> run;
    };
    const Route routes[] = {
        {"GET", "/healthz", [](const auto&) { return json_response(200, {{"status", "ok"}}); }},
        {"GET", "/metrics", [&](const auto&) { return metrics_text(); }},
        {"GET", "/v1/options", [&](const auto&) { return options_list(); }},
        {"POST", "/v1/bake", [&](const auto&) { return bake_upload(request, true); }},
        {"POST", "/v1/bakes", [&](const auto&) { return bake_upload(request, false); }},
        {"GET", "/v1/bakes/{}", [&](const auto& id) { return bake_status(id[0]); }},
        {"DELETE", "/v1/bakes/{}", [&](const auto& id) { return bake_delete(id[0]); }},
        {"GET", "/v1/bakes/{}/result", [&](const auto& id) { return bake_output(id[0], false); }},
        {"GET", "/v1/bakes/{}/preview.png",
         [&](const auto& id) { return bake_output(id[0], true); }},
        {"POST", "/v1/scenes", [&](const auto&) { return scene_upload(request); }},
        {"GET", "/v1/scenes/{}", [&](const auto& id) { return scene_status(id[0]); }},
        {"DELETE", "/v1/scenes/{}", [&](const auto& id) { return scene_delete(id[0]); }},
        {"POST", "/v1/scenes/{}/bakes",
         [&](const auto& id) { return bake_stored(request, id[0], false); }},
        {"POST", "/v1/scenes/{}/bake",
         [&](const auto& id) { return bake_stored(request, id[0], true); }},
    };
    const std::vector<std::string> path = split_path(request.path);
    // httplib answers HEAD with the GET handler's headers.
    const std::string method = request.method == "HEAD" ? "GET" : request.method;
    std::vector<std::string> captures, allowed;
    for (const Route& route : routes) {
        if (!match(route.pattern, path, &captures)) continue;
        if (route.method == method) return route.run(captures);
        allowed.emplace_back(route.method);
    }
    if (allowed.empty())
        return error_response(404, "not_found", "no route " + request.path,
                              {{"path", request.path}});
    std::string allow;
    for (const std::string& m : allowed) allow += (allow.empty() ? "" : ", ") + m;
    HttpResponse response =
        error_response(405, "method_not_allowed",
                       request.method + " is not allowed on " + request.path + " (allowed: " +
                           allow + ")",
                       {{"allowed", allowed}});
    response.set_header("Allow", allow);
    return response;
}

// ---- bakes -------------------------------------------------------------------------------------

HttpResponse Routes::refusal(Admission admission) const {
    const QueueGauges gauges = context_.jobs.gauges();
    // Roughly when a slot frees: the queue ahead, shared by the workers, at the mean bake.
    const double wait_s = context_.metrics.mean_bake_seconds() * double(gauges.queued + 1) /
                          double(std::max<size_t>(1, gauges.workers));
    const long retry_after = std::clamp(long(std::ceil(wait_s)), 1L, 300L);
    HttpResponse response =
        admission == Admission::kShuttingDown
            ? error_response(503, "shutting_down", "the server is shutting down")
            : error_response(429, "queue_full",
                             "the bake queue is full (" + std::to_string(gauges.queued) +
                                 " waiting, --max-queue " + std::to_string(gauges.max_queue) +
                                 "); retry later",
                             {{"queued", gauges.queued}, {"retry_after_s", retry_after}});
    response.set_header("Retry-After", std::to_string(retry_after));
    return response;
}

HttpResponse Routes::submit(BakeInput input, bool wait) const {
    auto job = std::make_shared<Job>(new_job_id(), std::move(input));
    const Admission admission = context_.jobs.submit(job);
    if (admission != Admission::kAccepted) return refusal(admission);
    if (!wait) {
        HttpResponse response = json_response(
            202, {{"id", job->id()},
                  {"state", job_state_name(job->state())},
                  {"status_url", "/v1/bakes/" + job->id()},
                  {"result_url", "/v1/bakes/" + job->id() + "/result"},
                  {"preview_url", "/v1/bakes/" + job->id() + "/preview.png"}});
        response.set_header("Location", "/v1/bakes/" + job->id());
        response.bake_id = job->id();
        return response;
    }
    job->wait();
    HttpResponse response;
    if (std::shared_ptr<const BakeOutput> output = job->output()) {
        response = bytes_response(kGlbType, output->glb);
    } else {
        ApiError error = job->error().value_or(ApiError{500, "internal", "no result"});
        error.details["bake_id"] = job->id();
        response = error_response(error);
    }
    response.bake_id = job->id();
    return response;
}

HttpResponse Routes::bake_upload(const HttpRequest& request, bool wait) const {
    if (context_.stopping) return refusal(Admission::kShuttingDown);
    if (request.body.size() > context_.config.max_upload_bytes())
        return error_response(too_large(request.body.size(), context_.config.max_upload_bytes()));
    // Refused before the import's work when it could not be queued anyway.
    if (context_.jobs.full()) return refusal(Admission::kQueueFull);

    SceneUpload upload;
    if (auto error = read_scene_upload(request, context_.config.max_upload_bytes(), true, &upload))
        return error_response(*error);
    BakeOptions options;
    if (auto error = parse_options(upload.options, std::move(upload.sky_exr), &options))
        return error_response(*error);
    Expected<ImportedScene> imported = import_upload(context_.config, upload);
    if (!imported) return error_response(error_from_status(imported.status(), Failing::kImport));
    if (Status s = validate(options.lighting, imported->scene); !s)
        return error_response(error_from_status(s, Failing::kLighting));
    BakeInput input;
    input.scene = std::make_shared<const ImportedScene>(std::move(*imported));
    input.options = std::move(options);
    return submit(std::move(input), wait);
}

HttpResponse Routes::bake_stored(const HttpRequest& request, const std::string& scene_id,
                                 bool wait) const {
    if (context_.stopping) return refusal(Admission::kShuttingDown);
    if (!SceneStore::is_id(scene_id)) return error_response(not_found("scene", scene_id));
    if (context_.jobs.full()) return refusal(Admission::kQueueFull);
    std::string text;
    if (auto error = read_options_body(request, &text)) return error_response(*error);
    BakeOptions options;
    if (auto error = parse_options(text, {}, &options)) return error_response(*error);
    Expected<std::optional<SceneStore::Entry>> entry = context_.scenes.find(scene_id);
    if (!entry) return error_response(error_from_status(entry.status(), Failing::kImport));
    if (!*entry) return error_response(not_found("scene", scene_id));
    if (Status s = validate(options.lighting, (*entry)->scene->scene); !s)
        return error_response(error_from_status(s, Failing::kLighting));
    BakeInput input;
    input.scene = (*entry)->scene;
    input.hierarchy = (*entry)->hierarchy;
    input.links = (*entry)->links;
    input.scene_id = scene_id;
    input.options = std::move(options);
    return submit(std::move(input), wait);
}

HttpResponse Routes::bake_status(const std::string& id) const {
    std::shared_ptr<Job> job = context_.jobs.find(id);
    if (!job) return error_response(not_found("bake", id));
    HttpResponse response = json_response(200, job->status_json());
    response.bake_id = id;
    return response;
}

HttpResponse Routes::bake_output(const std::string& id, bool preview) const {
    std::shared_ptr<Job> job = context_.jobs.find(id);
    if (!job) return error_response(not_found("bake", id));
    HttpResponse response;
    const JobState state = job->state();
    if (std::shared_ptr<const BakeOutput> output = job->output()) {
        if (!preview) {
            response = bytes_response(kGlbType, output->glb);
        } else if (!output->preview_png.empty()) {
            response = bytes_response("image/png", output->preview_png);
        } else {
            response = error_response(404, "no_preview", "the bake rendered no preview");
        }
    } else if (state == JobState::kQueued || state == JobState::kRunning) {
        response = error_response(409, "not_done",
                                  std::string("the bake is ") + job_state_name(state) +
                                      "; poll /v1/bakes/" + id + " until it is done",
                                  {{"state", job_state_name(state)}});
    } else {
        const std::optional<ApiError> error = job->error();
        response = error_response(
            409, "no_result",
            std::string("the bake ") + job_state_name(state) + ": " +
                (error ? error->message : std::string("no result")),
            {{"state", job_state_name(state)},
             {"error", error ? error->to_json() : nlohmann::json(nullptr)}});
    }
    response.bake_id = id;
    return response;
}

HttpResponse Routes::bake_delete(const std::string& id) const {
    std::shared_ptr<Job> job = context_.jobs.find(id);
    if (!job) return error_response(not_found("bake", id));
    const bool was_finished = job->finished();
    context_.jobs.cancel_or_forget(id);
    HttpResponse response =
        was_finished ? json_response(200, {{"id", id}, {"deleted", true}})
                     : json_response(202, {{"id", id},
                                           {"state", job_state_name(job->state())},
                                           {"cancel_requested", true}});
    response.bake_id = id;
    return response;
}

// ---- scenes ------------------------------------------------------------------------------------

HttpResponse Routes::scene_upload(const HttpRequest& request) const {
    if (context_.stopping) return refusal(Admission::kShuttingDown);
    if (request.body.size() > context_.config.max_upload_bytes())
        return error_response(too_large(request.body.size(), context_.config.max_upload_bytes()));
    SceneUpload upload;
    if (auto error =
            read_scene_upload(request, context_.config.max_upload_bytes(), false, &upload))
        return error_response(*error);
    const std::string id = SceneStore::id_of(
        {reinterpret_cast<const uint8_t*>(upload.bytes.data()), upload.bytes.size()});
    context_.metrics.count_scene_upload();

    std::optional<SceneStore::Entry> entry = context_.scenes.cached(id);
    std::string cache = "hit";
    if (!entry || !entry->hierarchy) {
        std::shared_ptr<const ImportedScene> scene;
        if (entry) {
            scene = entry->scene;
        } else {
            Expected<ImportedScene> imported = import_upload(context_.config, upload);
            if (!imported)
                return error_response(error_from_status(imported.status(), Failing::kImport));
            scene = std::make_shared<const ImportedScene>(std::move(*imported));
        }
        // Prepared now, on this connection's thread: the upload's answer says whether the
        // hierarchy was in the store, and every re-light after it starts solving at once.
        Expected<HierarchyHandle> hierarchy =
            prepare_hierarchy(*scene, HierarchySettings{}, &context_.store, nullptr);
        if (!hierarchy)
            return error_response(error_from_status(hierarchy.status(), Failing::kBake));
        for (const std::string& warning : info(**hierarchy).warnings)
            log_warning("scene " + id + ": hierarchy: " + warning);
        cache = info(**hierarchy).cache;
        context_.metrics.count_hierarchy(cache == "hit");
        if (Status s = context_.scenes.add(id, scene, *hierarchy); !s)
            return error_response(error_from_status(s, Failing::kBake));
        entry = SceneStore::Entry{id, scene, *hierarchy, nullptr};
        context_.janitor.evict();
    }
    const ImportedScene& scene = *entry->scene;
    HttpResponse response =
        json_response(201, {{"scene_id", id},
                            {"triangles", scene.scene.triangle_count()},
                            {"dropped_triangles", scene.dropped_triangles},
                            {"hierarchy_cache", cache},
                            {"warnings", scene.warnings},
                            {"bakes_url", "/v1/scenes/" + id + "/bakes"}});
    response.set_header("Location", "/v1/scenes/" + id);
    return response;
}

HttpResponse Routes::scene_status(const std::string& scene_id) const {
    Expected<std::optional<SceneStore::Entry>> entry = context_.scenes.find(scene_id);
    if (!entry) return error_response(error_from_status(entry.status(), Failing::kImport));
    if (!*entry) return error_response(not_found("scene", scene_id));
    const ImportedScene& scene = *(*entry)->scene;
    return json_response(200, {{"scene_id", scene_id},
                               {"triangles", scene.scene.triangle_count()},
                               {"dropped_triangles", scene.dropped_triangles},
                               {"hierarchy_in_memory", (*entry)->hierarchy != nullptr},
                               {"warnings", scene.warnings}});
}

HttpResponse Routes::scene_delete(const std::string& scene_id) const {
    Expected<bool> removed = context_.scenes.remove(scene_id);
    if (!removed) return error_response(error_from_status(removed.status(), Failing::kBake));
    if (!*removed) return error_response(not_found("scene", scene_id));
    return json_response(200, {{"scene_id", scene_id}, {"deleted", true}});
}

// ---- the rest ----------------------------------------------------------------------------------

HttpResponse Routes::options_list() const {
    nlohmann::json keys = nlohmann::json::array();
    for (const SettingKey& key : bake_setting_keys()) {
        nlohmann::json fallback = nlohmann::json::parse(key.fallback, nullptr, false);
        if (fallback.is_discarded()) fallback = std::string(key.fallback);
        keys.push_back({{"key", key.key},
                        {"type", key.type},
                        {"default", fallback},
                        {"range", key.range}});
    }
    return json_response(200, {{"options", keys}});
}

HttpResponse Routes::metrics_text() const {
    HttpResponse response;
    response.content_type = "text/plain; version=0.0.4";
    response.body = context_.metrics.prometheus_text(context_.jobs.gauges());
    return response;
}

}  // namespace clusterbake::server
