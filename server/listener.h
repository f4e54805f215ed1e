#pragma once
// Accepts connections (Beast chat-multi's listener): each on its own strand
// of the next I/O context in turn (one context per I/O thread,
// server/server.cc), TCP_NODELAY set, handed to an HttpSession — or, past
// the connection cap, answered 503 with Retry-After at once and closed.

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core/error.hpp>

#include <memory>
#include <vector>

#include "core/status.h"
#include "server/shared_state.h"

namespace oltsm::server {

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  // Binds and listens on `endpoint` (port 0: the kernel picks one), the
  // acceptor on the first of `contexts` (not empty; they outlive the
  // listener); connections go to each context in turn. Unavailable when the
  // address cannot be bound.
  static core::Result<std::shared_ptr<Listener>> Bind(std::vector<boost::asio::io_context*> contexts,
                                                      const boost::asio::ip::tcp::endpoint& endpoint,
                                                      std::shared_ptr<SharedState> state);

  // The bound address (with the chosen port).
  boost::asio::ip::tcp::endpoint local_endpoint() const { return local_endpoint_; }

  // Starts accepting. Call once.
  void Run();
  // Stops accepting and closes the listening socket. Thread-safe.
  void Stop();

  Listener(std::vector<boost::asio::io_context*> contexts, boost::asio::ip::tcp::acceptor acceptor,
           std::shared_ptr<SharedState> state);

 private:
  void Accept();
  void OnAccept(boost::beast::error_code ec, boost::asio::ip::tcp::socket socket);

  const std::vector<boost::asio::io_context*> contexts_;
  std::size_t next_context_ = 0;  // the context the next connection goes to (on the acceptor's strand)
  boost::asio::ip::tcp::acceptor acceptor_;  // on its own strand: serializes Accept/Stop
  boost::asio::steady_timer retry_timer_;  // after a failed accept (e.g. out of descriptors)
  const boost::asio::ip::tcp::endpoint local_endpoint_;
  const std::shared_ptr<SharedState> state_;
  bool stopped_ = false;
};

}  // namespace oltsm::server
