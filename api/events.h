#pragma once
// Operator events (DESIGN §6): node added, retired, restored, merged and robot
// changes at once; edge refinements coalesced to at most one batch per
// second; every event carries the map revision. Each subscriber's queue is
// its connection's bounded outgoing queue (server: --ws-queue-messages,
// default 1024 messages, and 8 MB). One that falls behind — a Send refused —
// gets {"type":"resync","revision":R} in the slot the connection reserves
// past its limit (R: the revision of the first event it missed), then the
// close, code 4000 reason "resync", and is dropped from the hub. Publishing
// never blocks on a subscriber: a refused Send costs nothing.

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "api/stream.h"
#include "core/ids.h"

namespace oltsm::api {

struct FrameOutcome;

// The close code after a resync event (RFC 6455 private-use range).
inline constexpr int kResyncCloseCode = 4000;

// Thread-safe; every call returns without waiting for any subscriber.
class EventHub {
 public:
  // Adds a subscriber; it first receives {"type":"hello","revision":R}.
  std::uint64_t Subscribe(std::shared_ptr<StreamSink> sink, std::int64_t revision);
  void Unsubscribe(std::uint64_t id);
  // Publishes what committed frames changed, at `revision`; `now_s` is a
  // monotonic clock reading (edge refinements flush at most once a second).
  void PublishFrames(const std::vector<FrameOutcome>& outcomes, std::int64_t revision, double now_s);
  // Publishes one event object (already JSON text without revision): used by
  // import and delete.
  void PublishRaw(const std::string& type, std::int64_t revision);
  std::size_t subscribers() const;

 private:
  struct Subscriber {
    std::shared_ptr<StreamSink> sink;
  };
  // Sends `messages` (all at `revision`) to every subscriber; one that
  // refuses is sent resync, closed and dropped. mutex_ held.
  void SendAll(const std::vector<std::string>& messages, std::int64_t revision);

  mutable std::mutex mutex_;  // guards everything below
  std::uint64_t next_id_ = 1;
  std::map<std::uint64_t, Subscriber> subscribers_;
  std::set<std::pair<core::NodeId, core::NodeId>> pending_edges_;
  double last_edge_flush_s_ = -1e9;
  std::map<std::string, int> robot_states_;  // last announced state per robot
};

}  // namespace oltsm::api
