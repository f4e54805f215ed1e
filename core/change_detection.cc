#include "core/change_detection.h"

#include <cmath>
#include <numbers>

namespace oltsm::core {
namespace {
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
}

bool WellInsideView(const Eigen::Vector3d& sensor_p, bool camera, const DetectorProfile& profile) {
  // Camera: forward z, right x, down y.  Body: forward x, left y, up z.
  const double fwd = camera ? sensor_p.z() : sensor_p.x();
  const double side = camera ? sensor_p.x() : -sensor_p.y();
  const double up = camera ? -sensor_p.y() : sensor_p.z();
  if (fwd <= 0) return false;
  const double range = sensor_p.norm();
  if (range < profile.min_range_m || range > profile.max_range_m) return false;
  const double h = std::abs(std::atan2(side, fwd)) * kRadToDeg;
  const double v = std::abs(std::atan2(up, fwd)) * kRadToDeg;
  return h <= profile.hfov_deg / 2 - profile.fov_margin_deg && v <= profile.vfov_deg / 2 - profile.fov_margin_deg;
}

PassVerdict JudgePass(const PassRecord& pass) {
  if (pass.seen) return PassVerdict::kHit;
  if (pass.expected_frames >= kMinExpectedFrames &&
      pass.last_expected_s - pass.first_expected_s >= kMinExpectedSpanS) {
    return PassVerdict::kMiss;
  }
  return PassVerdict::kNone;
}

BeliefChange ApplyPassVerdict(Node& node, PassVerdict verdict, bool new_miss_session, double retire_belief) {
  if (verdict == PassVerdict::kHit) {
    node.existence_belief = 1.0 - (1.0 - node.existence_belief) * kHitFactor;
    return BeliefChange::kNone;
  }
  if (verdict != PassVerdict::kMiss) return BeliefChange::kNone;
  node.existence_belief *= kMissFactor;
  ++node.miss_passes;
  if (new_miss_session) ++node.miss_sessions;
  if (node.state == NodeState::kActive && node.existence_belief < retire_belief && node.miss_sessions >= 2) {
    node.state = NodeState::kRetired;
    return BeliefChange::kRetired;
  }
  return BeliefChange::kNone;
}

void RestoreNode(Node& node) {
  node.state = NodeState::kActive;
  node.existence_belief = 1.0;
  node.miss_passes = 0;
  node.miss_sessions = 0;
}

void PassTracker::Expect(NodeId node, double t_s) {
  PassRecord& p = passes_[node];
  if (p.expected_frames == 0) p.first_expected_s = t_s;
  ++p.expected_frames;
  p.last_expected_s = t_s;
}

void PassTracker::Seen(NodeId node, double t_s) {
  PassRecord& p = passes_[node];
  if (p.expected_frames == 0) p.first_expected_s = t_s;
  p.last_expected_s = t_s;
  p.seen = true;
}

std::vector<std::pair<NodeId, PassVerdict>> PassTracker::Close(const std::set<NodeId>* still_open) {
  std::vector<std::pair<NodeId, PassVerdict>> out;
  for (auto it = passes_.begin(); it != passes_.end();) {
    if (still_open && still_open->count(it->first)) {
      ++it;
      continue;
    }
    const PassVerdict v = JudgePass(it->second);
    if (v != PassVerdict::kNone) out.emplace_back(it->first, v);
    it = passes_.erase(it);
  }
  return out;
}

}  // namespace oltsm::core
