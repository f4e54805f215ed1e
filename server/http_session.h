#pragma once
// One HTTP/1.1 connection: reads requests (header first, then the body under
// the route's limit), hands them to api::Service, and writes the answers back
// in request order — pipelined requests are read ahead while earlier answers
// are still being computed on other threads. Upgrades to a WebSocket on a
// stream target. All state below lives on the session's strand.

#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "api/http.h"
#include "core/status.h"
#include "server/shared_state.h"

namespace oltsm::server {

class HttpSession : public Connection, public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(boost::asio::ip::tcp::socket socket, std::shared_ptr<SharedState> state);
  ~HttpSession() override;

  // Joins the shared state and starts reading. Call once.
  void Run();
  // Reads no more requests; answers those already read, then closes.
  void Shutdown() override;

 private:
  using Parser = boost::beast::http::request_parser<boost::beast::http::string_body>;
  // A body decoded as it streams in (api::Service::BeginBody): read into
  // `chunk_` a piece at a time and fed to `decoder_`.
  using StreamParser = boost::beast::http::request_parser<boost::beast::http::buffer_body>;
  using Response = boost::beast::http::response<boost::beast::http::string_body>;

  // An answer slot, in request order.
  struct Pending {
    std::uint64_t seq = 0;
    std::optional<Response> response;  // empty until the service answers
    bool close = false;                // last answer on this connection
    bool interim = false;              // 100 Continue (not logged)
    unsigned version = 11;             // the request's HTTP version
    std::string method;                // for the log line
    std::string path;                  // without the query
    std::chrono::steady_clock::time_point start;
  };

  void ReadRequest();
  void OnFirstBytes(boost::beast::error_code ec, std::size_t bytes);
  void ReadHeader();
  void OnHeader(boost::beast::error_code ec, std::size_t bytes);
  void OnBody(boost::beast::error_code ec, std::size_t bytes);
  void ReadBodyChunk();
  void OnBodyChunk(boost::beast::error_code ec, std::size_t bytes);
  void OnReadError(boost::beast::error_code ec);
  void Dispatch();
  // Queues the request's answer slot and hands the request to the service.
  void Dispatch(api::HttpRequest request, bool keep_alive, unsigned version);
  // The request header being read (whichever parser holds it).
  const boost::beast::http::request_header<>& Head() const;
  void Deliver(std::uint64_t seq, api::HttpResponse response);
  // Queues a server-made answer to the request being read and reads no more.
  void Refuse(const api::HttpResponse& response);
  void WriteNext();
  void OnWrite(boost::beast::error_code ec, std::size_t bytes);
  void Upgrade();
  void MaybeResumeReading();

  void ArmReadTimer(std::chrono::milliseconds timeout);
  void OnReadTimer();
  // Sends FIN, reads and drops what the client still sends (so that its
  // last bytes do not turn into a reset that destroys our answer), closes.
  void CloseGracefully();
  void Drain();
  void CloseNow();

  std::string RequestPath() const;

  boost::beast::tcp_stream stream_;
  const std::shared_ptr<SharedState> state_;
  const std::string remote_;
  boost::beast::flat_buffer buffer_;
  std::optional<Parser> parser_;
  std::optional<StreamParser> stream_parser_;
  std::shared_ptr<api::BodyDecoder> decoder_;
  std::vector<char> chunk_;
  boost::asio::steady_timer read_timer_;   // request / idle / linger deadline
  boost::asio::steady_timer write_timer_;  // one response written

  std::deque<Pending> queue_;
  std::uint64_t next_seq_ = 0;
  std::uint64_t read_timer_gen_ = 0;
  std::uint64_t write_timer_gen_ = 0;
  std::size_t drained_ = 0;
  std::chrono::steady_clock::time_point request_start_;
  bool reading_ = false;         // a read of a request is outstanding
  bool awaiting_first_byte_ = false;  // that read waits for a request to begin
  bool read_paused_ = false;     // too many answers outstanding: resume later
  bool stop_reading_ = false;    // no more requests on this connection
  bool writing_ = false;
  bool timed_out_ = false;       // the request deadline cancelled the read
  bool closing_ = false;         // CloseGracefully/CloseNow began
  bool lingering_ = false;       // CloseGracefully drains until EOF or the linger deadline
  bool shutdown_ = false;        // Shutdown() received
  bool upgrade_pending_ = false; // the parsed request upgrades once the queue drains
};

}  // namespace oltsm::server
