#include "errors.h"

#include <string>

namespace clusterbake::server {
nlohmann::json ApiError::to_json() const {
    return {{"code", code}, {"message", message}, {"details", details}};
}

HttpResponse error_response(const ApiError& error) {
    HttpResponse response;
    response.status = error.status;
    response.content_type = "application/json";
    response.body = nlohmann::json{{"error", error.to_json()}}.dump();
    return response;
}

HttpResponse error_response(int status, std::string code, std::string message,
                            nlohmann::json details) {
    return error_response(
        ApiError{status, std::move(code), std::move(message), std::move(details)});
}

ApiError error_for_bare_status(int status) {
    switch (status) {
        case 404: return {404, "not_found", "no such route"};
        case 413:
            return {413, "payload_too_large", "the request body is over the server's upload cap"};
        case 400: return {400, "bad_request", "the request could not be read"};
        case 408: return {408, "request_timeout", "the request was not received in time"};
        case 414: return {414, "uri_too_long", "the request line is too long"};
        default: return {status, "http_error", "HTTP status " + std::to_string(status)};
    }
}

ApiError error_from_status(const Status& status, Failing failing) {
    nlohmann::json details = {{"engine_status", status_code_name(status.code())}};
    const std::string& message = status.message();
    switch (status.code()) {
        case StatusCode::kOk: return {500, "internal", "error_from_status called with ok"};
        case StatusCode::kNothingToBake:
            // 422, not 400: the file and the options are well formed, there is just nothing
            // to light (import_scene: no triangles; validate(Lighting): no light).
            details["reason"] = failing == Failing::kImport ? "no_triangles" : "no_light";
            return {422, "nothing_to_bake", message, details};
        case StatusCode::kInvalidInput:
            if (failing == Failing::kImport) return {400, "invalid_gltf", message, details};
            return {400, "invalid_options", message, details};
        case StatusCode::kUnsupported: return {422, "unsupported", message, details};
        case StatusCode::kTooLarge: return {413, "too_large", message, details};
        case StatusCode::kCancelled: return {409, "cancelled", message, details};
        case StatusCode::kIoError: return {500, "io_error", message, details};
        case StatusCode::kCorrupt:
            // Damaged bytes in an upload are the uploader's; in our cache they are ours.
            if (failing == Failing::kImport) return {400, "invalid_gltf", message, details};
            return {500, "corrupt", message, details};
        case StatusCode::kInternal: return {500, "internal", message, details};
    }
    return {500, "internal", message, details};
}

}  // namespace clusterbake::server
