#include "server/shared_state.h"

#include <utility>
#include <vector>

namespace oltsm::server {

SharedState::SharedState(api::Service& service, StreamOpener stream_opener, ServerLimits limits)
    : service_(service), stream_opener_(std::move(stream_opener)), limits_(limits) {}

void SharedState::Join(Connection* connection, std::weak_ptr<Connection> weak) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    connections_.emplace(connection, std::move(weak));
  }
  if (stopping()) connection->Shutdown();
}

void SharedState::Leave(Connection* connection) {
  std::lock_guard<std::mutex> lock(mutex_);
  connections_.erase(connection);
}

std::size_t SharedState::connection_count() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return connections_.size();
}

void SharedState::ShutdownAll() {
  stopping_.store(true, std::memory_order_release);
  // Take strong references under the lock, call outside it (chat-multi's
  // broadcast pattern): Shutdown() posts to the connection's strand, and a
  // connection may Leave concurrently.
  std::vector<std::shared_ptr<Connection>> live;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    live.reserve(connections_.size());
    for (const auto& [raw, weak] : connections_) {
      if (auto strong = weak.lock()) live.push_back(std::move(strong));
    }
  }
  for (const auto& connection : live) connection->Shutdown();
}

}  // namespace oltsm::server
