#pragma once
// oltsm_client: a small client of the OLTSM server (DESIGN §6), speaking
// HTTP/1.1 with keep-alive and WebSocket over Boost.Beast. Synchronous, one
// connection per object; not thread-safe (one per thread or robot).
//
//   auto c = HttpClient::Connect("http://127.0.0.1:8080", token);
//   auto r = c->Post("/v1/maps/demo/frames", body);   // r->status, r->body
//
// Transport failures are Unavailable; an HTTP answer of any status is a
// value (the caller decides what a 4xx means).

#include <memory>
#include <string>

#include "core/status.h"

namespace oltsm::client {

struct ServerUrl {
  std::string host;
  std::string port = "80";
  std::string base_path;  // "" or "/prefix" without trailing '/'
};

// Parses "http://host[:port][/path]" (also "ws://"). InvalidArgument otherwise.
[[nodiscard]] core::Result<ServerUrl> ParseUrl(const std::string& url);

struct HttpResponse {
  int status = 0;
  std::string content_type;
  std::string body;
  bool ok() const { return status >= 200 && status < 300; }
};

class HttpClient {
 public:
  // Resolves and connects. `token` (may be empty) is sent as
  // "Authorization: Bearer <token>" on every request.
  [[nodiscard]] static core::Result<std::unique_ptr<HttpClient>> Connect(const std::string& url,
                                                                         const std::string& token,
                                                                         double timeout_s = 30.0);
  ~HttpClient();
  HttpClient(const HttpClient&) = delete;
  HttpClient& operator=(const HttpClient&) = delete;

  // One request on the kept-alive connection; reconnects once if the server
  // closed it in between. `target` is the path and query ("/v1/maps").
  [[nodiscard]] core::Result<HttpResponse> Request(const std::string& method, const std::string& target,
                                                   const std::string& body = {},
                                                   const std::string& content_type = "application/json");
  [[nodiscard]] core::Result<HttpResponse> Get(const std::string& target) { return Request("GET", target); }
  [[nodiscard]] core::Result<HttpResponse> Post(const std::string& target, const std::string& json_body) {
    return Request("POST", target, json_body);
  }

 private:
  struct Impl;
  explicit HttpClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// A refusal that means "come back later": over the token's rate (429), past
// the map's capacity (503: admission, a full writer queue, shutting down),
// or on the robot stream a slow_down or a problem with status 429/503.
// Nothing of the request was applied. Returns how long to wait before
// sending it again — the answer's retry_after_ms (1 s without one, clamped
// to 1 ms–10 s) — or -1 for any other answer. `http_status` 0 for a stream
// message.
[[nodiscard]] int RetryAfterMs(int http_status, const std::string& answer_body);

// POST `body`, sent again after every refusal RetryAfterMs accepts, at most
// `max_refusals` times (then the last refusal is returned); `*refused` (may
// be null) counts the refusals.
[[nodiscard]] core::Result<HttpResponse> PostResending(HttpClient& http, const std::string& target,
                                                       const std::string& body, int max_refusals, int* refused);

// A WebSocket (text messages) to `target` on the server, e.g.
// "/v1/maps/demo/stream?robot=r1", with the bearer token in the upgrade.
class WebSocketStream {
 public:
  [[nodiscard]] static core::Result<std::unique_ptr<WebSocketStream>> Connect(const std::string& url,
                                                                              const std::string& target,
                                                                              const std::string& token,
                                                                              double timeout_s = 30.0);
  ~WebSocketStream();
  WebSocketStream(const WebSocketStream&) = delete;
  WebSocketStream& operator=(const WebSocketStream&) = delete;

  [[nodiscard]] core::Status Send(const std::string& text);
  // The next message; Unavailable when the connection closes.
  [[nodiscard]] core::Result<std::string> Receive();
  // Sends a close frame (normal closure) and waits for the server's.
  core::Status Close();

 private:
  struct Impl;
  explicit WebSocketStream(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace oltsm::client
