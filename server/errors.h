// The service's one error shape (DESIGN.md 7): every failure is an HTTP status and the body
//
//     {"error": {"code": "invalid_gltf", "message": "upload.glb: meshes[0]...", "details": {}}}
//
// `code` is a stable snake_case word for programs, `message` the located human-readable text
// (the engine's own where it comes from the engine), `details` an object with anything more.
// This file also maps engine Status codes to HTTP statuses, by what the failing call was.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "clusterbake/status.h"
#include "http_adapter.h"

namespace clusterbake::server {

struct ApiError {
    int status = 500;
    std::string code = "internal";
    std::string message;
    nlohmann::json details = nlohmann::json::object();

    // {"code", "message", "details"}: the inner object, as a job's "error" shows it too.
    nlohmann::json to_json() const;
};

// The response for `error`: its status and {"error": {...}} as JSON.
HttpResponse error_response(const ApiError& error);
HttpResponse error_response(int status, std::string code, std::string message,
                            nlohmann::json details = nlohmann::json::object());

// The body httplib's own failures get (a route that does not exist, a body over the payload
// cap, a malformed request), which reach us with a status and no body.
ApiError error_for_bare_status(int status);

// What a failing engine call was doing: the same StatusCode means a different HTTP status for
// an upload's glTF, the request's options, its lighting, or the bake itself.
enum class Failing { kImport, kOptions, kLighting, kBake };

// The ApiError for a failed engine call. 400 for bad input (invalid_gltf, invalid_options), 413
// over a cap, 422 for nothing to bake (no triangles, no light; details.reason says which) and
// unsupported features, 500 for I/O, damaged data and bugs. kCancelled is the caller's to map:
// it knows why the bake was cancelled; here it is 409 "cancelled".
ApiError error_from_status(const Status& status, Failing failing);

}  // namespace clusterbake::server
