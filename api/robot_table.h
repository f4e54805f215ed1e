#pragma once
// The robots of a map as its snapshots show them (GET /robots, /robots/{robot},
// the map's stats and export). Every robot that ever mapped on the map stays
// in it (a LOST session after a restart), so a long-lived fleet map holds
// many more robots than send frames at any moment; and the strand publishes a
// snapshot per batch of frames. Rebuilding the table per snapshot cost
// O(robots of the map) per batch: 15 µs a frame at 64 robots, 330 µs at
// 1,000, 3.8 ms at 10,000 (BM_RuntimeFrame, docs/PERFORMANCE.md). So copies
// share their storage and a batch pays for the robots it touched:
//
//   copy:        O(robots / (kChunk · kPage)) pointer copies (core::ChunkedVector)
//   Set, known:  the robot's chunk of kChunk views, once per copy
//   Set, new:    the id → slot index, once per copy (a robot's first frame ever)
//
// Not thread-safe for concurrent writes. A copy handed to readers (inside a
// const MapSnapshot) may be read while the original is written: the writer
// never mutates the index, a page or a chunk that a copy shares.

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include "core/chunked_vector.h"
#include "core/mapper.h"

namespace oltsm::api {

// A robot as readers see it (committed state).
struct RobotView {
  std::string robot_id;
  std::string boot_id;
  std::int64_t last_seq = -1;  // last committed seq of this boot
  core::SessionState state = core::SessionState::kNew;
  core::Stamp last_seen;  // the stamp of its last frame (robot clock)
  std::optional<core::RobotPose> pose;
};

class RobotTable {
 public:
  std::size_t size() const { return views_.size(); }

  // nullptr if the map has no such robot.
  const RobotView* Find(std::string_view robot_id) const {
    auto it = slots_->find(robot_id);
    return it == slots_->end() ? nullptr : &views_[it->second];
  }

  // f(const RobotView&) for every robot, in robot id order.
  template <typename F>
  void ForEach(F&& f) const {
    ForEachAfter("", [&f](const RobotView& v) {
      f(v);
      return true;
    });
  }

  // f(const RobotView&) -> bool for the robots whose id sorts after
  // `after` ("" = from the first), in id order, until f returns false.
  template <typename F>
  void ForEachAfter(std::string_view after, F&& f) const {
    for (auto it = after.empty() ? slots_->begin() : slots_->upper_bound(after); it != slots_->end(); ++it) {
      if (!f(views_[it->second])) return;
    }
  }

  // Adds the robot of `view`, or replaces its view.
  void Set(RobotView view) {
    if (auto it = slots_->find(view.robot_id); it != slots_->end()) {
      views_.Mutable(it->second) = std::move(view);
      return;
    }
    if (slots_.use_count() > 1) slots_ = std::make_shared<Slots>(*slots_);
    slots_->emplace(view.robot_id, static_cast<std::uint32_t>(views_.size()));
    views_.push_back(std::move(view));
  }

 private:
  using Slots = std::map<std::string, std::uint32_t, std::less<>>;
  std::shared_ptr<Slots> slots_ = std::make_shared<Slots>();
  // Chunks of 8: a batch's first write to a robot copies its chunk's views
  // (their strings), so a small chunk keeps that small.
  core::ChunkedVector<RobotView, 8, 64> views_;
};

}  // namespace oltsm::api
