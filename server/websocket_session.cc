#include "server/websocket_session.h"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <netinet/in.h>
#include <netinet/tcp.h>

#include <utility>

#include "api/problem.h"
#include "server/http_message.h"
#include "server/log.h"

namespace oltsm::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using Clock = std::chrono::steady_clock;

namespace {

// Opening and closing handshakes must complete within this.
constexpr std::chrono::seconds kHandshakeTimeout{3};

// Unsent bytes the kernel may hold for a stream socket (TCP_NOTSENT_LOWAT).
// Without it the send buffer, autotuned to megabytes on loopback, would
// hide a client that stopped reading from the bounded queue for thousands
// of messages. Bytes in flight are not counted, so throughput is not capped:
// the connection just takes smaller refills more often.
constexpr int kNotSentLowWatermark = 4 * 1024;
using NotSentLowWatermark = net::detail::socket_option::integer<IPPROTO_TCP, TCP_NOTSENT_LOWAT>;

// The sink handed to the application: holds the session weakly, so that a
// handler owned by the session does not keep it alive.
class SinkProxy final : public StreamSink {
 public:
  explicit SinkProxy(std::weak_ptr<WebSocketSession> session) : session_(std::move(session)) {}
  bool Send(std::string text) override {
    auto session = session_.lock();
    return session && session->Send(std::move(text));
  }
  void Close(int code, std::string reason) override {
    if (auto session = session_.lock()) session->Close(code, std::move(reason));
  }

 private:
  const std::weak_ptr<WebSocketSession> session_;
};

}  // namespace

WebSocketSession::WebSocketSession(beast::tcp_stream stream, std::shared_ptr<SharedState> state,
                                   std::string remote)
    : ws_(std::move(stream)),
      executor_(ws_.get_executor()),
      state_(std::move(state)),
      remote_(std::move(remote)),
      start_(Clock::now()) {}

WebSocketSession::~WebSocketSession() {
  Finish("gone");
  state_->Leave(this);
}

void WebSocketSession::Run(http::request<http::string_body> upgrade) {
  state_->Join(this, weak_from_this());
  net::dispatch(executor_, [self = shared_from_this(), upgrade = std::move(upgrade)]() mutable {
    self->Start(std::move(upgrade));
  });
}

void WebSocketSession::Start(http::request<http::string_body> upgrade) {
  path_ = LoggedPath(upgrade.target());
  const api::HttpRequest request = ToApiRequest(upgrade, remote_);
  auto opened = state_->stream_opener()(request, std::make_shared<SinkProxy>(weak_from_this()));
  if (!opened.ok()) {
    // Refused before the upgrade: an ordinary HTTP answer, then close.
    EndSends();
    finished_ = true;
    refusal_ = ToBeastResponse(api::ProblemResponse(opened.error()), upgrade.version());
    refusal_->keep_alive(false);
    LogLine("request")
        .Str("method", "GET")
        .Str("path", path_)
        .Int("status", refusal_->result_int())
        .Int("duration_us", 0)
        .Int("bytes", static_cast<std::int64_t>(refusal_->body().size()))
        .Str("remote", remote_)
        .Info();
    http::async_write(ws_.next_layer(), *refusal_, [self = shared_from_this()](beast::error_code, std::size_t) {
      beast::error_code ignored;
      self->ws_.next_layer().socket().shutdown(net::ip::tcp::socket::shutdown_send, ignored);
      self->ws_.next_layer().socket().close(ignored);
    });
    return;
  }
  handler_ = std::move(opened).value();
  beast::error_code ignored;  // without it the bound is only weaker
  ws_.next_layer().socket().set_option(NotSentLowWatermark(kNotSentLowWatermark), ignored);

  const ServerLimits& limits = state_->limits();
  websocket::stream_base::timeout timeout;
  timeout.handshake_timeout = kHandshakeTimeout;
  timeout.idle_timeout = limits.ws_idle_timeout;  // a ping goes out at half of it
  timeout.keep_alive_pings = true;
  ws_.set_option(timeout);
  ws_.read_message_max(limits.ws_message_max);
  ws_.async_accept(upgrade, beast::bind_front_handler(&WebSocketSession::OnAccept, shared_from_this()));
}

void WebSocketSession::OnAccept(beast::error_code ec) {
  if (ec) return Finish("handshake: " + ec.message());
  accepted_ = true;
  LogLine("stream open").Str("path", path_).Str("remote", remote_).Info();
  if (close_requested_) {
    WriteNext();  // flushes anything queued, then closes
    return;
  }
  Read();
  WriteNext();
}

void WebSocketSession::Read() {
  ws_.async_read(buffer_, beast::bind_front_handler(&WebSocketSession::OnRead, shared_from_this()));
}

void WebSocketSession::OnRead(beast::error_code ec, std::size_t) {
  if (ec) {
    // Beast has already sent the close frame for a protocol fault:
    // 1009 for a message over the limit, 1007 for invalid UTF-8 in text.
    if (ec == websocket::error::closed) {
      return Finish("client closed (" + std::to_string(ws_.reason().code) + ")");
    }
    return Finish(ec.message());
  }
  if (close_started_) return;
  if (!ws_.got_text()) {
    buffer_.consume(buffer_.size());
    Close(websocket::close_code::unknown_data, "binary messages are not accepted");
    return;
  }
  std::string text = beast::buffers_to_string(buffer_.data());
  buffer_.consume(buffer_.size());
  ++messages_in_;
  handler_->OnMessage(std::move(text));
  if (!close_requested_) Read();
}

bool WebSocketSession::Send(std::string text) {
  {
    std::lock_guard lock(send_mutex_);
    if (ended_) return false;
    const ServerLimits& limits = state_->limits();
    const bool fits = queued_messages_ + 1 <= limits.ws_queue_messages &&
                      queued_bytes_ + text.size() <= limits.ws_queue_bytes;
    if (overflowed_) {
      ended_ = true;  // this message takes the reserved slot; nothing after it
    } else if (!fits) {
      overflowed_ = true;
      return false;
    }
    ++queued_messages_;
    queued_bytes_ += text.size();
  }
  net::post(executor_, [self = shared_from_this(), text = std::move(text)]() mutable {
    self->queue_.push_back(std::move(text));
    self->WriteNext();
  });
  return true;
}

void WebSocketSession::EndSends() {
  std::lock_guard lock(send_mutex_);
  ended_ = true;
}

void WebSocketSession::Close(int code, std::string reason) {
  net::post(executor_, [self = shared_from_this(), code, reason = std::move(reason)]() mutable {
    if (self->close_requested_) return;
    self->close_requested_ = true;
    self->close_code_ = code;
    self->close_reason_ = std::move(reason);
    self->WriteNext();
  });
}

void WebSocketSession::Shutdown() { Close(websocket::close_code::going_away, "server shutting down"); }

void WebSocketSession::WriteNext() {
  if (!accepted_ || writing_ || close_started_ || finished_) return;
  if (queue_.empty()) {
    if (close_requested_) StartClose();
    return;
  }
  writing_ = true;
  ws_.text(true);
  ws_.async_write(net::buffer(queue_.front()),
                  beast::bind_front_handler(&WebSocketSession::OnWrite, shared_from_this()));
}

void WebSocketSession::OnWrite(beast::error_code ec, std::size_t) {
  writing_ = false;
  {
    std::lock_guard lock(send_mutex_);
    queued_bytes_ -= queue_.front().size();
    --queued_messages_;
  }
  queue_.pop_front();
  ++messages_out_;
  if (ec) return Finish("write: " + ec.message());
  WriteNext();
}

void WebSocketSession::StartClose() {
  close_started_ = true;
  EndSends();
  ws_.async_close(websocket::close_reason(static_cast<websocket::close_code>(close_code_), close_reason_),
                  beast::bind_front_handler(&WebSocketSession::OnClose, shared_from_this()));
}

void WebSocketSession::OnClose(beast::error_code ec) {
  Finish(ec ? "close: " + ec.message() : "server closed (" + std::to_string(close_code_) + ")");
}

void WebSocketSession::Finish(const std::string& why) {
  if (finished_) return;
  finished_ = true;
  EndSends();
  if (handler_) handler_->OnClose();
  const auto micros = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - start_).count();
  LogLine("stream closed")
      .Str("path", path_)
      .Str("remote", remote_)
      .Str("why", why)
      .Int("messages_in", static_cast<std::int64_t>(messages_in_))
      .Int("messages_out", static_cast<std::int64_t>(messages_out_))
      .Int("duration_us", micros)
      .Info();
}

}  // namespace oltsm::server
