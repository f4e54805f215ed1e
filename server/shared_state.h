#pragma once
// What every connection shares (Beast chat-multi's shared_state): the
// application, the limits, the stream opener and the list of live
// connections — counted for the connection cap, walked for shutdown.

#include <atomic>
#include <chrono>
#include <cstddef>
#include <memory>
#include <mutex>
#include <unordered_map>

#include "server/stream.h"

namespace oltsm::api {
class Service;
}

namespace oltsm::server {

// The limits of DESIGN §6 that the server enforces itself (body limits per
// route come from api::BodyLimitFor).
struct ServerLimits {
  std::size_t max_connections = 256;       // beyond: 503 + Retry-After, close
  std::size_t header_limit = 8 * 1024;     // request line + fields; beyond: 431
  std::size_t max_pipelined = 16;          // requests read ahead of their answers
  std::chrono::milliseconds request_timeout{10'000};  // first byte → body read
  std::chrono::milliseconds idle_timeout{30'000};     // keep-alive wait for a next request
  std::chrono::milliseconds write_timeout{10'000};    // one response written
  std::chrono::milliseconds linger_timeout{1'000};    // reading what follows a last answer
  std::size_t ws_message_max = 64 * 1024;  // beyond: close 1009
  std::chrono::milliseconds ws_idle_timeout{30'000};  // ping at half, close at full
  std::size_t ws_queue_messages = 1024;    // outgoing queue per WebSocket
  std::size_t ws_queue_bytes = 8 * 1024 * 1024;
};

// A live connection, as the shared state sees it.
class Connection {
 public:
  virtual ~Connection() = default;
  // Finishes and closes: HTTP answers the requests it has read and reads no
  // more; WebSocket closes with 1001 going away. Thread-safe, idempotent.
  virtual void Shutdown() = 0;
};

class SharedState {
 public:
  // `service` must outlive every connection.
  SharedState(api::Service& service, StreamOpener stream_opener, ServerLimits limits);

  api::Service& service() const { return service_; }
  const ServerLimits& limits() const { return limits_; }
  const StreamOpener& stream_opener() const { return stream_opener_; }

  // Adds a connection (from its Run). When shutdown has begun the
  // connection is told to shut down at once. Thread-safe.
  void Join(Connection* connection, std::weak_ptr<Connection> weak);
  // Removes a connection (from its destructor). Thread-safe.
  void Leave(Connection* connection);
  // Live connections (HTTP and WebSocket). Thread-safe.
  std::size_t connection_count() const;

  // Begins shutdown: every live connection, and every one that joins later,
  // is told to Shutdown(). Thread-safe.
  void ShutdownAll();
  bool stopping() const { return stopping_.load(std::memory_order_acquire); }

 private:
  api::Service& service_;
  const StreamOpener stream_opener_;
  const ServerLimits limits_;
  std::atomic<bool> stopping_{false};

  mutable std::mutex mutex_;  // guards connections_
  std::unordered_map<Connection*, std::weak_ptr<Connection>> connections_;
};

}  // namespace oltsm::server
