#include "server/http_session.h"

#include <boost/beast/websocket/rfc6455.hpp>

#include <algorithm>
#include <string_view>
#include <utility>
#include <vector>

#include "api/problem.h"
#include "api/service.h"
#include "server/http_message.h"
#include "server/log.h"
#include "server/websocket_session.h"

namespace oltsm::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

namespace {

// Reading a request's first bytes goes through this much buffer at a time.
constexpr std::size_t kReadChunk = 4096;
// A body decoded as it streams in is read this much at a time.
constexpr std::size_t kBodyChunk = 64 * 1024;
// Bytes read and dropped after a last answer before the socket is closed.
constexpr std::size_t kMaxDrain = 32 * 1024 * 1024;
// A shutting-down server gives a request that is still arriving this long.
constexpr std::chrono::milliseconds kShutdownReadGrace{1000};

std::string RemoteOf(const tcp::socket& socket) {
  beast::error_code ec;
  const tcp::endpoint endpoint = socket.remote_endpoint(ec);
  if (ec) return "-";
  return endpoint.address().to_string() + ":" + std::to_string(endpoint.port());
}

// The answer to a request Beast refused while parsing it.
api::HttpResponse ParseErrorResponse(const beast::error_code& ec, std::size_t header_limit) {
  if (ec == http::error::header_limit) {
    return api::ProblemResponse(core::Status(
        core::StatusCode::kHeaderTooLarge,
        "the request line and header fields exceed " + std::to_string(header_limit) + " bytes"));
  }
  if (ec == http::error::body_limit) {
    return api::ProblemResponse(
        core::Status(core::StatusCode::kPayloadTooLarge, "the request body exceeds this route's limit"));
  }
  if (ec == http::error::multiple_content_length) {
    return api::ProblemResponse(
        core::InvalidArgument("differing Content-Length values", "content-length"));
  }
  if (ec == http::error::bad_content_length) {
    return api::ProblemResponse(core::InvalidArgument(
        "malformed Content-Length, or Content-Length with Transfer-Encoding", "content-length"));
  }
  if (ec == http::error::bad_transfer_encoding) {
    return api::ProblemResponse(core::InvalidArgument(
        "Transfer-Encoding with Content-Length, or chunked twice", "transfer-encoding"));
  }
  return api::ProblemResponse(core::InvalidArgument("malformed HTTP request: " + ec.message()));
}

bool IsHttpParseError(const beast::error_code& ec) {
  return ec.category() == beast::http::make_error_code(http::error::bad_method).category();
}

}  // namespace

HttpSession::HttpSession(tcp::socket socket, std::shared_ptr<SharedState> state)
    : stream_(std::move(socket)),
      state_(std::move(state)),
      remote_(RemoteOf(stream_.socket())),
      read_timer_(stream_.get_executor()),
      write_timer_(stream_.get_executor()) {}

HttpSession::~HttpSession() { state_->Leave(this); }

void HttpSession::Run() {
  state_->Join(this, weak_from_this());
  net::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::ReadRequest, shared_from_this()));
}

void HttpSession::Shutdown() {
  net::post(stream_.get_executor(), [self = shared_from_this()] {
    if (self->shutdown_) return;
    self->shutdown_ = true;
    self->stop_reading_ = true;
    if (self->closing_ || self->upgrade_pending_) return;
    const bool mid_request = self->reading_ && !self->awaiting_first_byte_;
    if (mid_request) {
      // Its answer (503, the server is stopping) goes out if it arrives soon.
      self->ArmReadTimer(std::min(kShutdownReadGrace, self->state_->limits().request_timeout));
      return;
    }
    if (self->queue_.empty() && !self->writing_) {
      self->CloseNow();
    }
    // Otherwise the last answer carries Connection: close (WriteNext).
  });
}

void HttpSession::ReadRequest() {
  if (stop_reading_ || closing_) return;
  const ServerLimits& limits = state_->limits();
  if (queue_.size() >= limits.max_pipelined) {
    read_paused_ = true;
    return;
  }
  read_paused_ = false;
  stream_parser_.reset();
  decoder_.reset();
  parser_.emplace();
  parser_->header_limit(static_cast<std::uint32_t>(limits.header_limit));
  // Content-Length is checked against the route's limit after the header
  // (OnHeader); Beast's own check would apply its 1 MB default first.
  parser_->body_limit(boost::none);
  reading_ = true;
  if (buffer_.size() > 0) {  // a pipelined request is already here
    request_start_ = Clock::now();
    ArmReadTimer(limits.request_timeout);
    ReadHeader();
    return;
  }
  // The first request of a connection must arrive within the request
  // deadline; later ones within the keep-alive idle timeout.
  awaiting_first_byte_ = true;
  ArmReadTimer(next_seq_ == 0 ? limits.request_timeout : limits.idle_timeout);
  stream_.async_read_some(buffer_.prepare(kReadChunk),
                          beast::bind_front_handler(&HttpSession::OnFirstBytes, shared_from_this()));
}

void HttpSession::OnFirstBytes(beast::error_code ec, std::size_t bytes) {
  awaiting_first_byte_ = false;
  if (ec) {
    reading_ = false;
    return OnReadError(ec);
  }
  buffer_.commit(bytes);
  request_start_ = Clock::now();
  // The whole request (header and body) is due within the deadline from
  // its first byte: a slow client is cut however it trickles.
  ArmReadTimer(shutdown_ ? std::min(kShutdownReadGrace, state_->limits().request_timeout)
                         : state_->limits().request_timeout);
  ReadHeader();
}

void HttpSession::ReadHeader() {
  reading_ = true;
  http::async_read_header(stream_, buffer_, *parser_,
                          beast::bind_front_handler(&HttpSession::OnHeader, shared_from_this()));
}

void HttpSession::OnHeader(beast::error_code ec, std::size_t) {
  reading_ = false;
  if (ec) return OnReadError(ec);
  auto& header = parser_->get();
  if (shutdown_) {
    return Refuse(api::ProblemResponse(core::Unavailable("the server is shutting down", 1000)));
  }
  if (core::Status framing = CheckFraming(header); !framing.ok()) {
    return Refuse(api::ProblemResponse(framing));
  }
  const std::string target(header.target());
  if (beast::websocket::is_upgrade(header) && IsStreamTarget(target)) {
    if (!parser_->is_done()) {
      return Refuse(api::ProblemResponse(core::InvalidArgument("an upgrade request has no body")));
    }
    stop_reading_ = true;
    upgrade_pending_ = true;
    ++read_timer_gen_;
    read_timer_.cancel();
    if (queue_.empty() && !writing_) Upgrade();
    return;
  }
  const std::size_t limit = api::BodyLimitFor(std::string(header.method_string()), target);
  if (const auto length = parser_->content_length(); length && *length > limit) {
    return Refuse(api::ProblemResponse(core::Status(
        core::StatusCode::kPayloadTooLarge, "the request body of " + std::to_string(*length) +
                                                " bytes exceeds this route's limit of " +
                                                std::to_string(limit) + " bytes")));
  }
  parser_->body_limit(limit);  // a chunked body is counted as it arrives
  if (parser_->is_done()) return Dispatch();
  // A route that decodes its body as it streams: what the header decides is
  // checked now (before 100 Continue), then the body is fed piece by piece.
  core::Result<std::shared_ptr<api::BodyDecoder>> decoder = std::shared_ptr<api::BodyDecoder>();
  if (api::MayStreamBody(std::string(header.method_string()), target)) {
    decoder = state_->service().BeginBody(ToApiRequestHead(header, remote_));
    if (!decoder.ok()) return Refuse(api::ProblemResponse(decoder.status()));
  }
  if (header.version() >= 11 && beast::iequals(header[http::field::expect], "100-continue")) {
    Pending interim;
    interim.seq = next_seq_++;
    interim.interim = true;
    interim.response.emplace(http::status::continue_, 11);
    queue_.push_back(std::move(interim));
    WriteNext();
  }
  if (*decoder) {
    decoder_ = std::move(*decoder);
    stream_parser_.emplace(std::move(*parser_));  // the header moves over; no body read yet
    parser_.reset();
    stream_parser_->body_limit(limit);
    chunk_.resize(kBodyChunk);
    return ReadBodyChunk();
  }
  reading_ = true;
  http::async_read(stream_, buffer_, *parser_,
                   beast::bind_front_handler(&HttpSession::OnBody, shared_from_this()));
}

void HttpSession::ReadBodyChunk() {
  reading_ = true;
  auto& body = stream_parser_->get().body();
  body.data = chunk_.data();
  body.size = chunk_.size();
  http::async_read(stream_, buffer_, *stream_parser_,
                   beast::bind_front_handler(&HttpSession::OnBodyChunk, shared_from_this()));
}

void HttpSession::OnBodyChunk(beast::error_code ec, std::size_t) {
  reading_ = false;
  if (ec == http::error::need_buffer) ec = {};  // the chunk is full
  if (ec) return OnReadError(ec);
  const std::size_t bytes = chunk_.size() - stream_parser_->get().body().size;
  if (bytes > 0) {
    if (core::Status st = decoder_->Feed(std::string_view(chunk_.data(), bytes)); !st.ok()) {
      return Refuse(api::ProblemResponse(st));  // nothing changed; the rest is not read
    }
  }
  if (!stream_parser_->is_done()) return ReadBodyChunk();
  if (shutdown_) {
    return Refuse(api::ProblemResponse(core::Unavailable("the server is shutting down", 1000)));
  }
  chunk_ = {};
  api::HttpRequest request = ToApiRequestHead(stream_parser_->get(), remote_);
  request.decoded_body = std::move(decoder_);
  const auto& message = stream_parser_->get();
  Dispatch(std::move(request), message.keep_alive(), message.version());
}

void HttpSession::OnBody(beast::error_code ec, std::size_t) {
  reading_ = false;
  if (ec) return OnReadError(ec);
  if (shutdown_) {
    return Refuse(api::ProblemResponse(core::Unavailable("the server is shutting down", 1000)));
  }
  Dispatch();
}

void HttpSession::OnReadError(beast::error_code ec) {
  if (closing_) return;
  if (ec == net::error::operation_aborted) {
    if (timed_out_) {
      Refuse(MakeProblem(408, "Request Timeout",
                     "the request was not received within " +
                         std::to_string(state_->limits().request_timeout.count()) + " ms"));
    }
    return;
  }
  if (ec == http::error::end_of_stream || ec == net::error::eof ||
      ec == http::error::partial_message || ec == net::error::connection_reset) {
    // The client is gone or half-closed: answer what was read, then close.
    stop_reading_ = true;
    ++read_timer_gen_;
    read_timer_.cancel();
    if (queue_.empty() && !writing_) CloseNow();
    return;
  }
  if (IsHttpParseError(ec)) return Refuse(ParseErrorResponse(ec, state_->limits().header_limit));
  LogLine("read failed").Str("remote", remote_).Str("error", ec.message()).Debug();
  CloseNow();
}

void HttpSession::Dispatch() {
  auto& message = parser_->get();
  api::HttpRequest request = ToApiRequest(message, remote_);
  Dispatch(std::move(request), message.keep_alive(), message.version());
}

void HttpSession::Dispatch(api::HttpRequest request, bool keep_alive, unsigned version) {
  Pending pending;
  pending.seq = next_seq_++;
  pending.close = !keep_alive;
  pending.version = version;
  pending.method = request.method;
  pending.path = RequestPath();
  pending.start = request_start_;
  const std::uint64_t seq = pending.seq;
  if (pending.close) stop_reading_ = true;
  queue_.push_back(std::move(pending));
  ++read_timer_gen_;
  read_timer_.cancel();

  // The answer may come from another thread, later (a frame waits for its
  // group commit): it is posted back onto this session's strand.
  auto executor = stream_.get_executor();
  state_->service().Handle(std::move(request),
                           [self = shared_from_this(), executor, seq](api::HttpResponse response) {
                             net::post(executor, [self, seq, response = std::move(response)]() mutable {
                               self->Deliver(seq, std::move(response));
                             });
                           });
  ReadRequest();  // the next pipelined request, if any
}

void HttpSession::Deliver(std::uint64_t seq, api::HttpResponse response) {
  for (Pending& pending : queue_) {
    if (pending.seq == seq) {
      pending.response = ToBeastResponse(std::move(response), pending.version);
      break;
    }
  }
  WriteNext();
}

void HttpSession::Refuse(const api::HttpResponse& response) {
  stop_reading_ = true;
  ++read_timer_gen_;
  read_timer_.cancel();
  Pending pending;
  pending.seq = next_seq_++;
  pending.close = true;
  if (stream_parser_ || (parser_ && parser_->is_header_done())) {
    pending.version = Head().version();
    pending.method = std::string(Head().method_string());
    pending.path = RequestPath();
  } else {
    pending.method = "-";
    pending.path = "-";
  }
  pending.start = request_start_;
  pending.response = ToBeastResponse(response, pending.version);
  queue_.push_back(std::move(pending));
  WriteNext();
}

void HttpSession::WriteNext() {
  if (writing_ || closing_) return;
  if (queue_.empty()) {
    if (upgrade_pending_) return Upgrade();
    if (stop_reading_ && (!reading_ || awaiting_first_byte_)) {
      // Everything read has been answered and nothing more will be read.
      if (reading_) {
        CloseNow();
      } else {
        CloseGracefully();
      }
    }
    return;
  }
  Pending& pending = queue_.front();
  if (!pending.response) return;  // its answer is still being computed
  if (!pending.interim) {
    pending.close = pending.close || (stop_reading_ && !upgrade_pending_ && queue_.size() == 1);
    pending.response->keep_alive(!pending.close);
    // Said explicitly in HTTP/1.0 too, where keep_alive(false) says nothing.
    if (pending.close) pending.response->set(http::field::connection, "close");
  }
  writing_ = true;
  const auto gen = ++write_timer_gen_;
  write_timer_.expires_after(state_->limits().write_timeout);
  write_timer_.async_wait([self = shared_from_this(), gen](beast::error_code ec) {
    if (ec || gen != self->write_timer_gen_ || !self->writing_) return;
    LogLine("write deadline").Str("remote", self->remote_).Info();
    self->CloseNow();
  });
  http::async_write(stream_, *pending.response,
                    beast::bind_front_handler(&HttpSession::OnWrite, shared_from_this()));
}

void HttpSession::OnWrite(beast::error_code ec, std::size_t) {
  writing_ = false;
  ++write_timer_gen_;
  write_timer_.cancel();
  if (ec) {
    if (ec != net::error::operation_aborted) {
      LogLine("write failed").Str("remote", remote_).Str("error", ec.message()).Debug();
    }
    return CloseNow();
  }
  Pending done = std::move(queue_.front());
  queue_.pop_front();
  if (!done.interim) {
    const auto micros =
        std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - done.start).count();
    LogLine("request")
        .Str("method", done.method)
        .Str("path", done.path)
        .Int("status", done.response->result_int())
        .Int("duration_us", micros)
        .Int("bytes", static_cast<std::int64_t>(done.response->body().size()))
        .Str("remote", remote_)
        .Info();
  }
  if (done.close) {
    if (reading_) return CloseNow();
    return CloseGracefully();
  }
  MaybeResumeReading();
  WriteNext();
}

void HttpSession::MaybeResumeReading() {
  if (read_paused_ && !stop_reading_ && !closing_ && queue_.size() < state_->limits().max_pipelined) {
    ReadRequest();
  }
}

void HttpSession::Upgrade() {
  upgrade_pending_ = false;
  closing_ = true;  // this object's part of the connection is over
  ++read_timer_gen_;
  ++write_timer_gen_;
  read_timer_.cancel();
  write_timer_.cancel();
  auto session = std::make_shared<WebSocketSession>(std::move(stream_), state_, remote_);
  session->Run(parser_->release());
}

void HttpSession::ArmReadTimer(std::chrono::milliseconds timeout) {
  const auto gen = ++read_timer_gen_;
  read_timer_.expires_after(timeout);
  read_timer_.async_wait([self = shared_from_this(), gen](beast::error_code ec) {
    if (ec || gen != self->read_timer_gen_) return;
    self->OnReadTimer();
  });
}

void HttpSession::OnReadTimer() {
  if (lingering_) return CloseNow();
  if (!reading_ || closing_) return;
  if (awaiting_first_byte_) return CloseNow();  // idle keep-alive ends quietly
  LogLine("request deadline").Str("remote", remote_).Info();
  if (writing_) return CloseNow();
  // Cancelling the read lets OnReadError answer 408 before closing.
  timed_out_ = true;
  beast::error_code ec;
  stream_.socket().cancel(ec);
}

void HttpSession::CloseGracefully() {
  if (closing_) return;
  closing_ = true;
  lingering_ = true;
  beast::error_code ec;
  stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  if (ec) return CloseNow();
  buffer_.consume(buffer_.size());
  ArmReadTimer(state_->limits().linger_timeout);
  Drain();
}

void HttpSession::Drain() {
  stream_.async_read_some(buffer_.prepare(kReadChunk), [self = shared_from_this()](beast::error_code ec,
                                                                                   std::size_t bytes) {
    if (ec) return self->CloseNow();
    self->drained_ += bytes;
    self->buffer_.commit(bytes);
    self->buffer_.consume(self->buffer_.size());
    if (self->drained_ > kMaxDrain) return self->CloseNow();
    self->Drain();
  });
}

void HttpSession::CloseNow() {
  closing_ = true;
  lingering_ = false;
  ++read_timer_gen_;
  ++write_timer_gen_;
  read_timer_.cancel();
  write_timer_.cancel();
  beast::error_code ec;
  stream_.socket().close(ec);
}

const http::request_header<>& HttpSession::Head() const {
  if (stream_parser_) return stream_parser_->get();
  return parser_->get();
}

std::string HttpSession::RequestPath() const { return LoggedPath(Head().target()); }

}  // namespace oltsm::server
