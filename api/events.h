#pragma once
// Operator events (DESIGN §6): node added, retired, restored, merged and robot
// changes at once; edge refinements coalesced to at most one batch per
// second; every event carries the map revision. Each subscriber's queue is
// its connection's bounded outgoing queue (server: 1024 messages / 8 MB); one
// that falls behind is closed with code 4000, reason "resync".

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
  void SendAll(const std::vector<std::string>& messages);

  mutable std::mutex mutex_;  // guards everything below
  std::uint64_t next_id_ = 1;
  std::map<std::uint64_t, Subscriber> subscribers_;
  std::set<std::pair<core::NodeId, core::NodeId>> pending_edges_;
  double last_edge_flush_s_ = -1e9;
  std::map<std::string, int> robot_states_;  // last announced state per robot
};

}  // namespace oltsm::api
