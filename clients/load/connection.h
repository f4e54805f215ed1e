#pragma once
// One simulated robot's connection (docs/LOAD.md): HTTP/1.1 keep-alive with
// one frame per POST, or a WebSocket robot stream with one frame per text
// message. Requests leave at their scheduled times whatever the answers do
// (open loop: HTTP requests are pipelined when an answer is late), answers
// are matched in order (a stream's slow_down by its seq: with
// slow_down=immediate it may overtake earlier frames' answers), and each
// latency is measured from the scheduled time. All handlers run on the run's
// single I/O thread.

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "clients/load/recorder.h"

namespace oltsm::load {

using Clock = std::chrono::steady_clock;

enum class Transport { kHttp, kWebSocket };

struct Endpoint {
  std::string host;
  std::string port;
  std::string target;  // HTTP request target, or the WebSocket upgrade target
  std::string token;   // bearer token; empty = none
};

class Connection : public std::enable_shared_from_this<Connection> {
 public:
  // `bodies` are sent in order, across phases, from the first; when a phase
  // asks for more than remain they are sent again from the first.
  Connection(boost::asio::io_context& io, Transport transport, Endpoint endpoint, std::vector<std::string> bodies);

  // Connects (and upgrades, for a WebSocket); `done` gets the error, if any.
  void Connect(std::function<void(boost::beast::error_code)> done);

  // Sends `count` requests, the i-th at first + i·period; records each answer
  // in `recorder` (which must outlive the phase). `done` runs once, after the
  // last answer, or at `drain_deadline` (the connection then closes and
  // unanswered requests are recorded as kNoAnswer; the next Connect reopens
  // it), or after a connection error (likewise).
  void RunPhase(Clock::time_point first, Clock::duration period, std::size_t count, Clock::time_point drain_deadline,
                Recorder* recorder, std::function<void()> done);

  bool connected() const { return connected_; }
  void Close();

 private:
  void Arm();
  void Send();
  void WriteNext();
  void Read();
  // `body`: the HTTP answer's body (null for a WebSocket answer).
  // `seq`: a stream slow_down's frame seq (matched by it), else -1 (the oldest).
  void OnAnswer(int status, bool retry_after, const std::string* body = nullptr, std::int64_t seq = -1);
  void Fail();
  void MaybeFinish();

  boost::asio::io_context& io_;
  const Transport transport_;
  const Endpoint endpoint_;
  std::vector<std::string> wire_;  // HTTP: whole requests; WebSocket: message texts
  std::vector<std::int64_t> seqs_;  // WebSocket: each message's frame seq

  std::optional<boost::beast::tcp_stream> http_;
  std::optional<boost::beast::websocket::stream<boost::beast::tcp_stream>> ws_;
  boost::beast::flat_buffer buffer_;
  std::optional<boost::beast::http::response_parser<boost::beast::http::string_body>> parser_;
  boost::asio::steady_timer send_timer_;
  boost::asio::steady_timer drain_timer_;
  bool connected_ = false;

  // The phase in progress.
  Clock::time_point first_;
  Clock::duration period_{};
  std::size_t count_ = 0;
  std::size_t sent_ = 0;
  std::size_t cursor_ = 0;  // next index into wire_
  Recorder* recorder_ = nullptr;
  std::function<void()> done_;
  struct InFlight {
    Clock::time_point scheduled;
    Clock::time_point sent;  // handed to the socket
    std::int64_t seq = 0;    // WebSocket only
    bool behind = false;     // sent while an earlier request was unanswered
  };
  std::deque<InFlight> in_flight_;  // unanswered requests, in send order
  std::deque<std::size_t> to_write_;
  bool writing_ = false;
  bool reading_ = false;
};

}  // namespace oltsm::load
