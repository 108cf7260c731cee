#include "http_adapter.h"

#include <httplib.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <exception>

#include "errors.h"

namespace clusterbake::server {
namespace {

using Clock = std::chrono::steady_clock;

std::string lowercase(std::string_view text) {
    std::string out(text);
    std::transform(out.begin(), out.end(), out.begin(),
                   [](unsigned char c) { return char(std::tolower(c)); });
    return out;
}

// httplib handles one request on one thread from routing to the logger, so the start of the
// request being answered on this thread is a thread-local, set by the pre-routing handler.
thread_local Clock::time_point t_request_start;
thread_local bool t_request_started = false;

HttpRequest to_request(const httplib::Request& in) {
    HttpRequest out;
    out.method = in.method;
    out.path = in.path;
    out.remote_addr = in.remote_addr;
    for (const auto& [name, value] : in.params) out.query.emplace(name, value);
    for (const auto& [name, value] : in.headers) out.headers.emplace(lowercase(name), value);
    // httplib's Request is a non-const local of its connection loop, handed to handlers as
    // const&, and nothing reads the body after the handler: moving it out saves a copy of
    // every upload (up to --max-upload-mb) instead of holding it twice.
    auto& owned = const_cast<httplib::Request&>(in);
    out.body = std::move(owned.body);
    out.multipart = in.is_multipart_form_data();
    for (auto& [name, file] : owned.files)
        out.parts.push_back({name, file.filename, file.content_type, std::move(file.content)});
    return out;
}

void write_response(HttpResponse&& in, httplib::Response& out) {
    out.status = in.status;
    for (auto& [name, value] : in.headers) out.set_header(name, value);
    if (!in.bake_id.empty()) out.set_header("X-Bake-Id", in.bake_id);
    out.set_content(std::move(in.body), in.content_type);
}

void set_error(httplib::Response& out, const ApiError& error) {
    HttpResponse response = error_response(error);
    out.set_content(std::move(response.body), response.content_type);
}

}  // namespace

std::string HttpRequest::header(std::string_view name) const {
    auto it = headers.find(lowercase(name));
    return it == headers.end() ? std::string() : it->second;
}

std::string HttpRequest::media_type() const {
    std::string type = header("content-type");
    type = type.substr(0, type.find(';'));
    while (!type.empty() && std::isspace(static_cast<unsigned char>(type.back()))) type.pop_back();
    while (!type.empty() && std::isspace(static_cast<unsigned char>(type.front())))
        type.erase(type.begin());
    return lowercase(type);
}

const HttpRequest::Part* HttpRequest::part(std::string_view name) const {
    for (const Part& p : parts)
        if (p.name == name) return &p;
    return nullptr;
}

std::string HttpRequest::query_value(std::string_view name) const {
    auto it = query.find(std::string(name));
    return it == query.end() ? std::string() : it->second;
}

struct HttpServer::Impl {
    HttpServerSettings settings;
    HttpHandler handler;
    std::function<void(const AccessRecord&)> on_access;
    httplib::Server server;
    bool bound = false;
};

HttpServer::HttpServer(HttpServerSettings settings, HttpHandler handler,
                       std::function<void(const AccessRecord&)> on_access)
    : impl_(std::make_unique<Impl>()) {
    impl_->settings = std::move(settings);
    impl_->handler = std::move(handler);
    impl_->on_access = std::move(on_access);
    httplib::Server& server = impl_->server;
    const unsigned threads = std::max(1u, impl_->settings.threads);
    server.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    // httplib's defaults: no payload cap, 5 s timeouts; both are set here on purpose.
    server.set_payload_max_length(impl_->settings.payload_max_bytes);
    server.set_read_timeout(impl_->settings.read_timeout_s, 0);
    server.set_write_timeout(impl_->settings.write_timeout_s, 0);
    server.set_keep_alive_timeout(impl_->settings.keep_alive_timeout_s);

    server.set_pre_routing_handler([](const httplib::Request&, httplib::Response&) {
        t_request_start = Clock::now();
        t_request_started = true;
        return httplib::Server::HandlerResponse::Unhandled;
    });
    // A client that asks before sending its body (Expect: 100-continue, as curl does for large
    // uploads) is told 413 before it sends a byte of one over the cap.
    server.set_expect_100_continue_handler(
        [max = impl_->settings.payload_max_bytes](const httplib::Request& in,
                                                  httplib::Response& out) {
            if (in.get_header_value<uint64_t>("Content-Length") <= max) return 100;
            out.status = 413;
            return 413;
        });
    const auto dispatch = [impl = impl_.get()](const httplib::Request& in,
                                               httplib::Response& out) {
        HttpResponse response;
        try {
            response = impl->handler(to_request(in));
        } catch (const std::exception& e) {
            response = error_response(500, "internal", std::string("unexpected: ") + e.what());
        } catch (...) {
            response = error_response(500, "internal", "unexpected exception");
        }
        write_response(std::move(response), out);
    };
    // Every method and path goes to the one handler, which routes itself (and so can tell a
    // 405 from a 404).
    server.Get(".*", dispatch);
    server.Post(".*", dispatch);
    server.Put(".*", dispatch);
    server.Patch(".*", dispatch);
    server.Delete(".*", dispatch);
    server.Options(".*", dispatch);

    // httplib calls this for every status >= 400, our own JSON errors included: it may only
    // fill in a body where there is none, i.e. where httplib answered itself (an unrouted path,
    // a body over the payload cap, a request it could not parse).
    server.set_error_handler(httplib::Server::HandlerWithResponse(
        [](const httplib::Request&, httplib::Response& out) {
            if (!out.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
            set_error(out, error_for_bare_status(out.status));
            return httplib::Server::HandlerResponse::Handled;
        }));
    server.set_exception_handler(
        [](const httplib::Request&, httplib::Response& out, std::exception_ptr) {
            out.status = 500;
            set_error(out, {500, "internal", "unexpected exception"});
        });
    server.set_logger([impl = impl_.get()](const httplib::Request& in,
                                           const httplib::Response& out) {
        if (!impl->on_access) return;
        AccessRecord record;
        record.method = in.method;
        record.path = in.path;
        record.remote_addr = in.remote_addr;
        record.status = out.status;
        record.bake_id = out.get_header_value("X-Bake-Id");
        // The body was moved out; what came over the wire is what Content-Length announced.
        record.bytes_in = size_t(in.get_header_value<uint64_t>("Content-Length"));
        record.bytes_out = out.body.size();
        record.seconds =
            t_request_started
                ? std::chrono::duration<double>(Clock::now() - t_request_start).count()
                : 0.0;
        t_request_started = false;
        impl->on_access(record);
    });
}

HttpServer::~HttpServer() = default;

int HttpServer::bind() {
    httplib::Server& server = impl_->server;
    int port = impl_->settings.port;
    if (port == 0) {
        port = server.bind_to_any_port(impl_->settings.host);
    } else if (!server.bind_to_port(impl_->settings.host, port)) {
        port = -1;
    }
    impl_->bound = port > 0;
    return port;
}

bool HttpServer::serve() { return impl_->bound && impl_->server.listen_after_bind(); }

void HttpServer::stop() { impl_->server.stop(); }

}  // namespace clusterbake::server
