#include "clients/client/client.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/version.hpp>
#include <boost/beast/websocket.hpp>
#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

namespace oltsm::client {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

core::Result<ServerUrl> ParseUrl(const std::string& url) {
  std::string rest;
  ServerUrl u;
  if (url.rfind("http://", 0) == 0) {
    rest = url.substr(7);
  } else if (url.rfind("ws://", 0) == 0) {
    rest = url.substr(5);
  } else {
    return core::InvalidArgument("URL must start with http:// (https is not supported): " + url, "--server");
  }
  const auto slash = rest.find('/');
  std::string authority = rest.substr(0, slash);
  if (slash != std::string::npos) u.base_path = rest.substr(slash);
  while (!u.base_path.empty() && u.base_path.back() == '/') u.base_path.pop_back();
  const auto colon = authority.rfind(':');
  if (colon != std::string::npos) {
    u.host = authority.substr(0, colon);
    u.port = authority.substr(colon + 1);
  } else {
    u.host = authority;
  }
  if (u.host.empty() || u.port.empty()) return core::InvalidArgument("URL has no host or port: " + url, "--server");
  return u;
}

namespace {

core::Status Transport(const char* what, const beast::error_code& ec) {
  return core::Unavailable(std::string(what) + ": " + ec.message());
}

}  // namespace

struct HttpClient::Impl {
  asio::io_context ioc;
  beast::tcp_stream stream{ioc};
  ServerUrl url;
  std::string token;
  std::chrono::milliseconds timeout{30000};
  bool connected = false;

  core::Status Open() {
    beast::error_code ec;
    tcp::resolver resolver(ioc);
    auto results = resolver.resolve(url.host, url.port, ec);
    if (ec) return Transport("resolve", ec);
    stream.expires_after(timeout);
    stream.connect(results, ec);
    if (ec) return Transport("connect", ec);
    stream.socket().set_option(tcp::no_delay(true), ec);
    connected = true;
    return core::Status::Ok();
  }

  void Shut() {
    beast::error_code ec;
    stream.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream.socket().close(ec);
    connected = false;
  }

  // One exchange; `retryable` is set when nothing of the answer arrived
  // (the server closed a kept-alive connection), so a resend is safe.
  core::Result<HttpResponse> Exchange(const http::request<http::string_body>& req, bool* retryable) {
    beast::error_code ec;
    *retryable = false;
    stream.expires_after(timeout);
    http::write(stream, req, ec);
    if (ec) {
      *retryable = true;
      return Transport("write", ec);
    }
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(64ULL * 1024 * 1024);
    http::read(stream, buffer, parser, ec);
    if (ec) {
      *retryable = ec == http::error::end_of_stream || ec == asio::error::connection_reset ||
                   ec == asio::error::eof;
      return Transport("read", ec);
    }
    const auto& res = parser.get();
    HttpResponse out;
    out.status = static_cast<int>(res.result_int());
    out.content_type = std::string(res[http::field::content_type]);
    out.body = res.body();
    if (!res.keep_alive()) Shut();
    return out;
  }
};

HttpClient::HttpClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
HttpClient::~HttpClient() {
  if (impl_ && impl_->connected) impl_->Shut();
}

core::Result<std::unique_ptr<HttpClient>> HttpClient::Connect(const std::string& url, const std::string& token,
                                                              double timeout_s) {
  auto parsed = ParseUrl(url);
  if (!parsed.ok()) return parsed.status();
  auto impl = std::make_unique<Impl>();
  impl->url = *parsed;
  impl->token = token;
  impl->timeout = std::chrono::milliseconds(static_cast<long>(timeout_s * 1000));
  if (core::Status st = impl->Open(); !st.ok()) return st;
  return std::unique_ptr<HttpClient>(new HttpClient(std::move(impl)));
}

core::Result<HttpResponse> HttpClient::Request(const std::string& method, const std::string& target,
                                               const std::string& body, const std::string& content_type) {
  http::request<http::string_body> req;
  req.method_string(method);
  req.target(impl_->url.base_path + target);
  req.version(11);
  req.set(http::field::host, impl_->url.host + ":" + impl_->url.port);
  req.set(http::field::user_agent, "oltsm-client/0.1");
  req.set(http::field::accept, "application/json");
  req.keep_alive(true);
  if (!impl_->token.empty()) req.set(http::field::authorization, "Bearer " + impl_->token);
  if (!body.empty() || method == "POST" || method == "PUT") {
    req.set(http::field::content_type, content_type);
    req.body() = body;
  }
  req.prepare_payload();
  for (int attempt = 0; attempt < 2; ++attempt) {
    if (!impl_->connected) {
      if (core::Status st = impl_->Open(); !st.ok()) return st;
    }
    bool retryable = false;
    auto r = impl_->Exchange(req, &retryable);
    if (r.ok()) return r;
    impl_->Shut();
    if (!retryable || attempt == 1) return r.status();
  }
  return core::Unavailable("unreachable");
}

struct WebSocketStream::Impl {
  asio::io_context ioc;
  websocket::stream<beast::tcp_stream> ws{ioc};
  beast::flat_buffer buffer;
};

WebSocketStream::WebSocketStream(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
WebSocketStream::~WebSocketStream() = default;

core::Result<std::unique_ptr<WebSocketStream>> WebSocketStream::Connect(const std::string& url,
                                                                        const std::string& target,
                                                                        const std::string& token, double timeout_s) {
  auto parsed = ParseUrl(url);
  if (!parsed.ok()) return parsed.status();
  auto impl = std::make_unique<Impl>();
  beast::error_code ec;
  tcp::resolver resolver(impl->ioc);
  auto results = resolver.resolve(parsed->host, parsed->port, ec);
  if (ec) return Transport("resolve", ec);
  auto& layer = beast::get_lowest_layer(impl->ws);
  layer.expires_after(std::chrono::milliseconds(static_cast<long>(timeout_s * 1000)));
  layer.connect(results, ec);
  if (ec) return Transport("connect", ec);
  layer.socket().set_option(tcp::no_delay(true), ec);
  impl->ws.set_option(websocket::stream_base::decorator([token](websocket::request_type& req) {
    req.set(http::field::user_agent, "oltsm-client/0.1");
    if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
  }));
  websocket::response_type res;
  impl->ws.handshake(res, parsed->host + ":" + parsed->port, parsed->base_path + target, ec);
  if (ec) {
    return core::Unavailable("websocket handshake: " + ec.message() + " (HTTP " +
                             std::to_string(res.result_int()) + ")");
  }
  layer.expires_never();
  impl->ws.set_option(websocket::stream_base::timeout::suggested(beast::role_type::client));
  impl->ws.text(true);
  return std::unique_ptr<WebSocketStream>(new WebSocketStream(std::move(impl)));
}

core::Status WebSocketStream::Send(const std::string& text) {
  beast::error_code ec;
  impl_->ws.write(asio::buffer(text), ec);
  if (ec) return Transport("websocket write", ec);
  return core::Status::Ok();
}

core::Result<std::string> WebSocketStream::Receive() {
  beast::error_code ec;
  impl_->buffer.clear();
  impl_->ws.read(impl_->buffer, ec);
  if (ec) return Transport("websocket read", ec);
  return beast::buffers_to_string(impl_->buffer.data());
}

core::Status WebSocketStream::Close() {
  beast::error_code ec;
  impl_->ws.close(websocket::close_code::normal, ec);
  if (ec) return Transport("websocket close", ec);
  return core::Status::Ok();
}

int RetryAfterMs(int http_status, const std::string& answer_body) {
  // Over HTTP the status decides: most answers are 200s, not parsed here.
  if (http_status != 0 && http_status != 429 && http_status != 503) return -1;
  const nlohmann::json a = nlohmann::json::parse(answer_body, nullptr, /*allow_exceptions=*/false);
  const bool object = a.is_object();
  int status = http_status;
  if (status == 0 && object && a.contains("status") && a["status"].is_number_integer()) status = a["status"].get<int>();
  const bool slow_down = object && a.value("type", "") == "slow_down";
  if (!slow_down && status != 429 && status != 503) return -1;
  const nlohmann::json ms = object && a.contains("retry_after_ms") ? a["retry_after_ms"] : nlohmann::json();
  return std::clamp(ms.is_number() ? static_cast<int>(ms.get<double>()) : 1000, 1, 10000);
}

core::Result<HttpResponse> PostResending(HttpClient& http, const std::string& target, const std::string& body,
                                         int max_refusals, int* refused) {
  for (int n = 0;; ++n) {
    auto r = http.Post(target, body);
    if (!r.ok()) return r;
    const int wait = RetryAfterMs(r->status, r->body);
    if (wait < 0 || n >= max_refusals) return r;
    if (refused) ++*refused;
    std::this_thread::sleep_for(std::chrono::milliseconds(wait));
  }
}

}  // namespace oltsm::client
