#pragma once
// One WebSocket connection on a stream target, after the HTTP upgrade: the
// message limit (close 1009), text-only UTF-8 (close 1007; binary 1003),
// ping/pong keep-alive, an outgoing queue bounded per connection, and the
// application's StreamHandler behind it. All state below lives on the
// connection's strand, except what send_mutex_ guards; Send/Close/Shutdown
// are thread-safe.
//
// The outgoing queue holds at most ServerLimits::ws_queue_messages messages
// and ws_queue_bytes bytes (queued or being written). Send never blocks: over
// the limit it refuses. One slot is reserved past the limit for the sender's
// last word: after the first refusal, exactly one more Send is accepted
// whatever the queue holds (EventHub's `resync` event), then every Send is
// refused; the sender then calls Close, whose close frame follows that
// message. So a client that stops reading costs at most the limit plus one
// message, and it still learns why it is dropped once it reads again. The
// socket's unsent bytes are capped too (TCP_NOTSENT_LOWAT 4 KB), so kernel
// buffers do not stand in for the queue.

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "server/shared_state.h"
#include "server/stream.h"

namespace oltsm::server {

class WebSocketSession : public Connection, public std::enable_shared_from_this<WebSocketSession> {
 public:
  // `stream` has just carried the upgrade request; `remote` is "ip:port".
  WebSocketSession(boost::beast::tcp_stream stream, std::shared_ptr<SharedState> state, std::string remote);
  ~WebSocketSession() override;

  // Joins the shared state, asks the stream opener, then accepts the upgrade
  // (or answers the opener's refusal as problem+json and closes). Call once.
  void Run(boost::beast::http::request<boost::beast::http::string_body> upgrade);
  // Closes with 1001 going away once the queued messages are out.
  void Shutdown() override;

  // StreamSink, through a proxy that holds this session weakly. Send queues
  // `text` and returns true, or returns false (dropping it) when the queue is
  // full or the session is ending; after its first false it accepts one
  // more message over the limit (the reserved slot, see above), then none.
  bool Send(std::string text);
  void Close(int code, std::string reason);

 private:
  void Start(boost::beast::http::request<boost::beast::http::string_body> upgrade);
  void OnAccept(boost::beast::error_code ec);
  void Read();
  void OnRead(boost::beast::error_code ec, std::size_t bytes);
  void WriteNext();
  void OnWrite(boost::beast::error_code ec, std::size_t bytes);
  void StartClose();
  void OnClose(boost::beast::error_code ec);
  // Ends the session once: tells the handler, logs the summary.
  void Finish(const std::string& why);

  boost::beast::websocket::stream<boost::beast::tcp_stream> ws_;
  const boost::beast::tcp_stream::executor_type executor_;  // the strand
  const std::shared_ptr<SharedState> state_;
  const std::string remote_;
  std::string path_;  // for logs, without the query
  boost::beast::flat_buffer buffer_;
  std::unique_ptr<StreamHandler> handler_;
  std::optional<boost::beast::http::response<boost::beast::http::string_body>> refusal_;
  std::deque<std::string> queue_;  // outgoing text messages, in order
  std::chrono::steady_clock::time_point start_;
  std::uint64_t messages_in_ = 0;
  std::uint64_t messages_out_ = 0;
  int close_code_ = 1000;
  std::string close_reason_;
  bool accepted_ = false;
  bool writing_ = false;
  bool close_requested_ = false;
  bool close_started_ = false;
  bool finished_ = false;

  // Stops Send from accepting anything more (on the strand or any thread).
  void EndSends();

  std::mutex send_mutex_;  // guards the four members below
  // Messages accepted by Send and not yet written out (posted, in queue_ or
  // being written), and their bytes.
  std::size_t queued_messages_ = 0;
  std::size_t queued_bytes_ = 0;
  bool overflowed_ = false;  // a Send was refused: the reserved slot is open
  bool ended_ = false;       // no more Send accepted
};

}  // namespace oltsm::server
