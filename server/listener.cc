#include "server/listener.h"

#include <boost/asio/socket_base.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <array>
#include <chrono>
#include <sstream>
#include <utility>

#include "api/problem.h"
#include "server/http_message.h"
#include "server/http_session.h"
#include "server/log.h"

namespace oltsm::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

// Pause before accepting again after an accept error (EMFILE and the like),
// so that the loop does not spin.
constexpr std::chrono::milliseconds kAcceptRetry{50};
// How long a refused connection may keep sending before it is closed.
constexpr std::chrono::milliseconds kRefusalLinger{500};

// A connection over the cap: written 503 + Retry-After as soon as it is
// accepted (no request read first), FIN sent, what the client still sends
// read and dropped briefly so that the answer is not lost to a reset.
class Refusal : public std::enable_shared_from_this<Refusal> {
 public:
  Refusal(tcp::socket socket, const std::string& wire)
      : socket_(std::move(socket)), timer_(socket_.get_executor()), wire_(wire) {}

  void Run() {
    net::async_write(socket_, net::buffer(wire_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->Close();
      beast::error_code ignored;
      self->socket_.shutdown(tcp::socket::shutdown_send, ignored);
      self->timer_.expires_after(kRefusalLinger);
      self->timer_.async_wait([self](beast::error_code timer_ec) {
        if (!timer_ec) self->Close();
      });
      self->Drain();
    });
  }

 private:
  void Drain() {
    socket_.async_read_some(net::buffer(scratch_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->Close();
      self->Drain();
    });
  }
  void Close() {
    beast::error_code ignored;
    timer_.cancel();
    socket_.close(ignored);
  }

  tcp::socket socket_;
  net::steady_timer timer_;
  const std::string& wire_;
  std::array<char, 1024> scratch_{};
};

// The serialized 503 every refused connection gets.
const std::string& RefusalWire() {
  static const std::string wire = [] {
    auto response = ToBeastResponse(
        api::ProblemResponse(core::Unavailable("too many connections; retry later", 1000)), 11);
    response.keep_alive(false);
    std::ostringstream out;
    out << response;
    return out.str();
  }();
  return wire;
}

}  // namespace

core::Result<std::shared_ptr<Listener>> Listener::Bind(std::vector<net::io_context*> contexts,
                                                       const tcp::endpoint& endpoint,
                                                       std::shared_ptr<SharedState> state) {
  tcp::acceptor acceptor(net::make_strand(*contexts.front()));
  beast::error_code ec;
  acceptor.open(endpoint.protocol(), ec);
  if (!ec) acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acceptor.bind(endpoint, ec);
  if (!ec) acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) {
    return core::Unavailable("cannot listen on " + endpoint.address().to_string() + ":" +
                             std::to_string(endpoint.port()) + ": " + ec.message());
  }
  return std::make_shared<Listener>(std::move(contexts), std::move(acceptor), std::move(state));
}

Listener::Listener(std::vector<net::io_context*> contexts, tcp::acceptor acceptor, std::shared_ptr<SharedState> state)
    : contexts_(std::move(contexts)),
      acceptor_(std::move(acceptor)),
      retry_timer_(acceptor_.get_executor()),
      local_endpoint_(acceptor_.local_endpoint()),
      state_(std::move(state)) {
  (void)RefusalWire();  // built before the first connection, off the hot path
}

void Listener::Run() {
  net::dispatch(acceptor_.get_executor(), beast::bind_front_handler(&Listener::Accept, shared_from_this()));
}

void Listener::Stop() {
  net::post(acceptor_.get_executor(), [self = shared_from_this()] {
    self->stopped_ = true;
    self->retry_timer_.cancel();
    beast::error_code ignored;
    self->acceptor_.close(ignored);
  });
}

void Listener::Accept() {
  if (stopped_) return;
  // Each connection gets its own strand, on the next I/O thread's context:
  // its handlers never run at once, and always on that thread.
  net::io_context& context = *contexts_[next_context_];
  next_context_ = (next_context_ + 1) % contexts_.size();
  acceptor_.async_accept(net::make_strand(context),
                         beast::bind_front_handler(&Listener::OnAccept, shared_from_this()));
}

void Listener::OnAccept(beast::error_code ec, tcp::socket socket) {
  if (stopped_) return;
  if (ec) {
    LogLine("accept failed").Str("error", ec.message()).Warn();
    retry_timer_.expires_after(kAcceptRetry);
    retry_timer_.async_wait([self = shared_from_this()](beast::error_code timer_ec) {
      if (!timer_ec) self->Accept();
    });
    return;
  }
  beast::error_code ignored;
  socket.set_option(tcp::no_delay(true), ignored);
  if (state_->connection_count() >= state_->limits().max_connections) {
    LogLine("connection refused")
        .Str("reason", "connection cap")
        .Int("max_connections", static_cast<std::int64_t>(state_->limits().max_connections))
        .Info();
    std::make_shared<Refusal>(std::move(socket), RefusalWire())->Run();
  } else {
    std::make_shared<HttpSession>(std::move(socket), state_)->Run();
  }
  Accept();
}

}  // namespace oltsm::server
