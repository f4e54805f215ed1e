#include "clients/load/connection.h"

#include <algorithm>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#include <nlohmann/json.hpp>

namespace oltsm::load {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

namespace {

std::int64_t Micros(Clock::duration d) { return std::chrono::duration_cast<std::chrono::microseconds>(d).count(); }

// The answer status of a robot-stream message: a problem carries its HTTP
// status, a slow_down is the stream's 429 (over the token's rate) or 503
// (past the map's capacity); anything else is a frame answer.
int WebSocketStatus(const std::string& text, bool* retry_after, bool* slow_down) {
  *retry_after = text.find("\"retry_after_ms\"") != std::string::npos;
  *slow_down = text.find("\"type\":\"slow_down\"") != std::string::npos;
  if (*slow_down) return text.find("\"reason\":\"capacity\"") != std::string::npos ? 503 : 429;
  if (text.find("\"type_of_answer\":\"problem\"") == std::string::npos) return 200;
  const std::size_t at = text.find("\"status\":");
  if (at == std::string::npos) return 500;
  return std::atoi(text.c_str() + at + 9);
}

// The integer after the first `"seq":` of an answer; -1 if none. For a
// slow_down (flat: reason, retry_after_ms, seq, type), that is its frame's seq.
std::int64_t SeqOf(const std::string& text) {
  const std::size_t at = text.find("\"seq\":");
  if (at == std::string::npos) return -1;
  return std::atoll(text.c_str() + at + 6);
}

}  // namespace

Connection::Connection(asio::io_context& io, Transport transport, Endpoint endpoint, std::vector<std::string> bodies)
    : io_(io), transport_(transport), endpoint_(std::move(endpoint)), send_timer_(io), drain_timer_(io) {
  if (transport_ == Transport::kWebSocket) {
    wire_ = std::move(bodies);
    for (const std::string& body : wire_) {
      const nlohmann::json frame = nlohmann::json::parse(body, nullptr, false);
      seqs_.push_back(frame.is_object() ? frame.value("seq", std::int64_t{-1}) : -1);
    }
    return;
  }
  // Whole HTTP requests built once, so that sending is one write.
  std::string head = "POST " + endpoint_.target + " HTTP/1.1\r\nHost: " + endpoint_.host + ":" + endpoint_.port +
                     "\r\nContent-Type: application/json\r\n";
  if (!endpoint_.token.empty()) head += "Authorization: Bearer " + endpoint_.token + "\r\n";
  wire_.reserve(bodies.size());
  for (const std::string& body : bodies) {
    wire_.push_back(head + "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body);
  }
}

void Connection::Connect(std::function<void(beast::error_code)> done) {
  auto self = shared_from_this();
  tcp::resolver resolver(io_);
  beast::error_code ec;
  auto results = resolver.resolve(endpoint_.host, endpoint_.port, ec);
  if (ec) return done(ec);
  buffer_.clear();
  if (transport_ == Transport::kHttp) {
    http_.emplace(io_);
    http_->async_connect(results, [self, done](beast::error_code e, const tcp::endpoint&) {
      if (e) return done(e);
      self->http_->socket().set_option(tcp::no_delay(true));
      self->connected_ = true;
      done({});
    });
    return;
  }
  ws_.emplace(io_);
  beast::get_lowest_layer(*ws_).async_connect(results, [self, done](beast::error_code e, const tcp::endpoint&) {
    if (e) return done(e);
    beast::get_lowest_layer(*self->ws_).socket().set_option(tcp::no_delay(true));
    const std::string token = self->endpoint_.token;
    self->ws_->set_option(websocket::stream_base::decorator([token](websocket::request_type& req) {
      if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
    }));
    self->ws_->read_message_max(1 << 20);
    self->ws_->text(true);
    self->ws_->async_handshake(self->endpoint_.host + ":" + self->endpoint_.port, self->endpoint_.target,
                               [self, done](beast::error_code he) {
                                 if (he) return done(he);
                                 self->connected_ = true;
                                 done({});
                               });
  });
}

void Connection::RunPhase(Clock::time_point first, Clock::duration period, std::size_t count,
                          Clock::time_point drain_deadline, Recorder* recorder, std::function<void()> done) {
  first_ = first;
  period_ = period;
  count_ = count;
  sent_ = 0;
  recorder_ = recorder;
  done_ = std::move(done);
  for (std::size_t i = 0; i < count_; ++i) recorder_->Scheduled();
  if (!connected_) return Fail();
  auto self = shared_from_this();
  drain_timer_.expires_at(drain_deadline);
  drain_timer_.async_wait([self](beast::error_code ec) {
    if (!ec && self->done_) self->Fail();  // still owed answers at the deadline
  });
  if (!reading_) Read();
  Arm();
}

void Connection::Arm() {
  if (sent_ >= count_ || !connected_) return;
  const Clock::time_point at = first_ + sent_ * period_;
  auto self = shared_from_this();
  send_timer_.expires_at(at);
  send_timer_.async_wait([self](beast::error_code ec) {
    if (ec || !self->connected_) return;
    self->Send();
  });
}

void Connection::Send() {
  // Every request whose time has come leaves now (several, when the timer fired late).
  const Clock::time_point now = Clock::now();
  while (sent_ < count_ && first_ + sent_ * period_ <= now) {
    const Clock::time_point scheduled = first_ + sent_ * period_;
    in_flight_.push_back({scheduled, now, seqs_.empty() ? 0 : seqs_[cursor_], !in_flight_.empty()});
    to_write_.push_back(cursor_);
    cursor_ = (cursor_ + 1) % wire_.size();
    ++sent_;
    // Lag of the client itself: how late the request is handed to the socket.
    recorder_->SendLag(Micros(now - scheduled));
  }
  WriteNext();
  Arm();
}

void Connection::WriteNext() {
  if (writing_ || to_write_.empty() || !connected_) return;
  writing_ = true;
  const std::string& text = wire_[to_write_.front()];
  to_write_.pop_front();
  auto self = shared_from_this();
  auto on_write = [self](beast::error_code ec, std::size_t) {
    self->writing_ = false;
    if (ec) return self->Fail();
    self->WriteNext();
  };
  if (transport_ == Transport::kHttp) {
    asio::async_write(*http_, asio::buffer(text), on_write);
  } else {
    ws_->async_write(asio::buffer(text), on_write);
  }
}

void Connection::Read() {
  if (!connected_) return;
  reading_ = true;
  auto self = shared_from_this();
  if (transport_ == Transport::kHttp) {
    parser_.emplace();
    parser_->body_limit(16 * 1024 * 1024);
    http::async_read(*http_, buffer_, *parser_, [self](beast::error_code ec, std::size_t) {
      self->reading_ = false;
      if (ec) return self->Fail();
      const auto& res = self->parser_->get();
      const bool keep = res.keep_alive();
      self->OnAnswer(res.result_int(), res.count(http::field::retry_after) > 0, &res.body());
      if (!keep) return self->Fail();  // the server closes after this answer
      self->Read();
    });
    return;
  }
  ws_->async_read(buffer_, [self](beast::error_code ec, std::size_t) {
    self->reading_ = false;
    if (ec) return self->Fail();
    const std::string text = beast::buffers_to_string(self->buffer_.data());
    self->buffer_.consume(self->buffer_.size());
    bool retry_after = false;
    bool slow_down = false;
    const int status = WebSocketStatus(text, &retry_after, &slow_down);
    // A slow_down (of either reason) is matched by its seq: with
    // slow_down=immediate it may overtake earlier frames' answers.
    self->OnAnswer(status, retry_after, nullptr, slow_down ? SeqOf(text) : -1);
    self->Read();
  });
}

void Connection::OnAnswer(int status, bool retry_after, const std::string* body, std::int64_t seq) {
  if (in_flight_.empty()) return;  // an answer to a request of a phase already given up
  auto it = in_flight_.begin();
  if (seq >= 0) {
    // A slow_down: its own frame, which need not be the oldest unanswered.
    it = std::find_if(in_flight_.begin(), in_flight_.end(), [seq](const InFlight& f) { return f.seq == seq; });
    if (it == in_flight_.end()) it = in_flight_.begin();
  }
  const InFlight f = *it;
  in_flight_.erase(it);
  if (recorder_ == nullptr) return MaybeFinish();
  const Clock::time_point now = Clock::now();
  recorder_->Record(status, Micros(now - f.scheduled), retry_after, f.scheduled,
                    Sent{Micros(now - f.sent), f.behind});
  // A localization's answer says where its server time went; frame answers
  // carry no "timing" and are not parsed.
  if (status == 200 && body != nullptr && body->find("\"timing\"") != std::string::npos) {
    const nlohmann::json j = nlohmann::json::parse(*body, nullptr, false);
    if (j.is_object() && j.contains("timing") && j["timing"].is_object()) {
      const nlohmann::json& t = j["timing"];
      if (t.value("queued_ms", nlohmann::json()).is_number() && t.value("compute_ms", nlohmann::json()).is_number())
        recorder_->ServerTiming(t["queued_ms"].get<double>(), t["compute_ms"].get<double>());
    }
  }
  MaybeFinish();
}

void Connection::MaybeFinish() {
  if (!done_ || sent_ < count_ || !in_flight_.empty()) return;
  drain_timer_.cancel();
  auto done = std::move(done_);
  done_ = nullptr;
  done();
}

void Connection::Fail() {
  // Whatever was owed is lost with the connection; so is the rest of the phase.
  const Clock::time_point now = Clock::now();
  if (recorder_ != nullptr) {
    for (const InFlight& f : in_flight_) recorder_->Record(kNoAnswer, Micros(now - f.scheduled), false, f.scheduled);
    for (std::size_t i = sent_; i < count_; ++i) recorder_->Record(kNoAnswer, 0, false, first_ + i * period_);
  }
  in_flight_.clear();
  to_write_.clear();
  sent_ = count_;
  Close();
  MaybeFinish();
}

void Connection::Close() {
  if (!connected_) return;
  connected_ = false;
  send_timer_.cancel();
  beast::error_code ignored;
  if (http_) http_->socket().close(ignored);
  if (ws_) beast::get_lowest_layer(*ws_).socket().close(ignored);
}

}  // namespace oltsm::load
