// The one place that knows cpp-httplib (STYLE.md, "The HTTP layer"). The service's handlers
// take an HttpRequest and return an HttpResponse, plain values, so they are tested without
// sockets; HttpServer turns httplib's requests into those, applies the transport's limits
// (payload cap, timeouts, connection threads) and reports one AccessRecord per request.
#pragma once

#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace clusterbake::server {

struct HttpRequest {
    struct Part {  // one part of a multipart/form-data body
        std::string name, filename, content_type, content;
    };

    std::string method;  // "GET", "POST", ...
    std::string path;    // without the query string, percent-decoded by httplib
    std::multimap<std::string, std::string> query;
    std::map<std::string, std::string> headers;  // names lowercased
    std::string body;         // empty for multipart bodies: see parts
    std::vector<Part> parts;  // multipart/form-data, in the order sent
    bool multipart = false;
    std::string remote_addr;

    // The header's value, "" when absent; `name` in any case.
    std::string header(std::string_view name) const;
    // The media type of Content-Type, lowercased, without parameters ("" when absent).
    std::string media_type() const;
    const Part* part(std::string_view name) const;  // nullptr when absent
    // The first value of a query parameter, "" when absent.
    std::string query_value(std::string_view name) const;
};

struct HttpResponse {
    int status = 200;
    std::string content_type = "application/json";
    std::string body;
    std::vector<std::pair<std::string, std::string>> headers;
    std::string bake_id;  // the bake this request concerns: sent as X-Bake-Id, logged

    void set_header(std::string name, std::string value) {
        headers.emplace_back(std::move(name), std::move(value));
    }
};

using HttpHandler = std::function<HttpResponse(const HttpRequest&)>;

// What the access log and the metrics learn of each request, once it has been answered.
struct AccessRecord {
    std::string method, path, remote_addr, bake_id;
    int status = 0;
    size_t bytes_in = 0, bytes_out = 0;
    double seconds = 0.0;  // from routing to the end of the response
};

struct HttpServerSettings {
    std::string host = "127.0.0.1";
    int port = 8080;                   // 0 = any free port
    unsigned threads = 8;              // connections handled at once
    size_t payload_max_bytes = 64 << 20;  // bodies over this are refused with 413 unread
    int read_timeout_s = 30, write_timeout_s = 60;
    // Short: an idle keep-alive connection holds its thread, and a stop waits for it.
    int keep_alive_timeout_s = 2;
};

class HttpServer {
public:
    // `handler` answers every request (all methods, all paths); `on_access` is called after each
    // response has been written, also for those httplib answered itself (413, 400).
    HttpServer(HttpServerSettings settings, HttpHandler handler,
               std::function<void(const AccessRecord&)> on_access);
    ~HttpServer();
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    // Binds and listens (connections queue from then on); the bound port, or -1 on failure.
    int bind();
    // Serves until stop(); false when the server was not bound or failed.
    bool serve();
    // Any thread, also a signal-watching one; serve() returns soon after.
    void stop();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace clusterbake::server
