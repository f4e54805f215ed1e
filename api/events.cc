#include "api/events.h"

#include <nlohmann/json.hpp>

#include "api/map_runtime.h"

namespace oltsm::api {

using nlohmann::json;

std::uint64_t EventHub::Subscribe(std::shared_ptr<StreamSink> sink, std::int64_t revision) {
  std::lock_guard lock(mutex_);
  const std::uint64_t id = next_id_++;
  sink->Send(json{{"type", "hello"}, {"revision", revision}}.dump());
  subscribers_[id] = Subscriber{std::move(sink)};
  return id;
}

void EventHub::Unsubscribe(std::uint64_t id) {
  std::lock_guard lock(mutex_);
  subscribers_.erase(id);
}

std::size_t EventHub::subscribers() const {
  std::lock_guard lock(mutex_);
  return subscribers_.size();
}

void EventHub::SendAll(const std::vector<std::string>& messages, std::int64_t revision) {
  // A subscriber whose queue is full fell behind: what it missed is gone, so
  // it is told to resync — in the one slot its connection keeps past the
  // limit — and closed after that message.
  for (auto it = subscribers_.begin(); it != subscribers_.end();) {
    bool ok = true;
    for (const std::string& m : messages) {
      if (!it->second.sink->Send(m)) {
        ok = false;
        break;
      }
    }
    if (ok) {
      ++it;
      continue;
    }
    it->second.sink->Send(json{{"type", "resync"}, {"revision", revision}}.dump());
    it->second.sink->Close(kResyncCloseCode, "resync");
    it = subscribers_.erase(it);
  }
}

void EventHub::PublishFrames(const std::vector<FrameOutcome>& outcomes, std::int64_t revision, double now_s) {
  std::lock_guard lock(mutex_);
  std::vector<std::string> messages;
  auto event = [&](json e) {
    e["revision"] = revision;
    messages.push_back(e.dump());
  };
  for (const FrameOutcome& o : outcomes) {
    const int state = static_cast<int>(o.state);
    auto known = robot_states_.find(o.robot_id);
    if (known == robot_states_.end() || known->second != state) {
      robot_states_[o.robot_id] = state;
      event({{"type", "robot"}, {"robot_id", o.robot_id}, {"state", core::SessionStateName(o.state)},
             {"seq", o.seq}});
    }
    if (!o.result) continue;
    const core::MappingResult& r = *o.result;
    for (core::NodeId id : r.new_nodes) event({{"type", "node_added"}, {"node", id.value}, {"robot_id", o.robot_id}});
    for (auto [from, into] : r.merged) event({{"type", "node_merged"}, {"from", from.value}, {"into", into.value}});
    for (core::NodeId id : r.retired_nodes) event({{"type", "node_retired"}, {"node", id.value}});
    for (core::NodeId id : r.restored_nodes) event({{"type", "node_restored"}, {"node", id.value}});
    for (auto e : r.refined_edges) pending_edges_.insert(std::minmax(e.first, e.second));
  }
  if (!pending_edges_.empty() && now_s - last_edge_flush_s_ >= 1.0) {
    json edges = json::array();
    for (auto [i, j] : pending_edges_) edges.push_back({i.value, j.value});
    event({{"type", "edges_refined"}, {"edges", edges}});
    pending_edges_.clear();
    last_edge_flush_s_ = now_s;
  }
  if (!messages.empty()) SendAll(messages, revision);
}

void EventHub::PublishRaw(const std::string& type, std::int64_t revision) {
  std::lock_guard lock(mutex_);
  SendAll({json{{"type", type}, {"revision", revision}}.dump()}, revision);
}

}  // namespace oltsm::api
