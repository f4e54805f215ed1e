#pragma once
// Change over time (DESIGN §3.7). Negative evidence counts only from robots
// whose detector reports the node's class, only when the node is well inside
// their field of view and range, and once per pass (a visit), not per frame.
// A node whose existence belief falls below the threshold, with misses from
// ≥ 2 sessions, is retired (kept, left out of association and matching);
// seeing it again restores it.
//
//   pass  = the frames in which a node is in the session's WG and predicted
//           well inside the view; it closes when the node leaves the WG or
//           the session ends / goes LOST.
//   miss  = a closed pass with ≥ kMinExpectedFrames expected frames spanning
//           ≥ kMinExpectedSpanS and no detection of the node
//   belief' = belief · kMissFactor          on a miss
//   belief' = 1 − (1 − belief) · kHitFactor on a pass in which it was seen

#include <Eigen/Core>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/graph.h"
#include "core/ids.h"

namespace oltsm::core {

inline constexpr int kMinExpectedFrames = 5;
inline constexpr double kMinExpectedSpanS = 1.0;
inline constexpr double kMissFactor = 0.4;
inline constexpr double kHitFactor = 0.5;

// What a robot's detector can see. A robot without a registered profile is
// taken to report the classes it has sent so far (never a class it has not).
struct DetectorProfile {
  std::set<ClassId> classes;    // map classes the detector reports
  double hfov_deg = 110.0;      // ZED2-class horizontal field of view
  double vfov_deg = 70.0;
  double fov_margin_deg = 10.0; // "well inside": this far from every border
  double min_range_m = 0.5;
  double max_range_m = 12.0;    // well inside the sensor's 20 m band
};

// True if a point `sensor_p` in the sensor frame (camera: z forward; body:
// x forward, `camera` false) is well inside the profile's view and range.
bool WellInsideView(const Eigen::Vector3d& sensor_p, bool camera, const DetectorProfile& profile);

struct PassRecord {
  int expected_frames = 0;
  double first_expected_s = 0.0;
  double last_expected_s = 0.0;
  bool seen = false;
};

enum class PassVerdict { kHit, kMiss, kNone };

// Verdict of a closed pass.
PassVerdict JudgePass(const PassRecord& pass);

enum class BeliefChange { kNone, kRetired, kRestored };

// Applies a verdict to `node`. `new_miss_session` = this session had not yet
// reported a miss of this node. Retires when belief < retire_belief with
// misses from ≥ 2 sessions.
BeliefChange ApplyPassVerdict(Node& node, PassVerdict verdict, bool new_miss_session, double retire_belief);

// Restores a retired node seen again: active, belief reset to 1.
void RestoreNode(Node& node);

// The open passes of one session.
class PassTracker {
 public:
  // The node was predicted well inside the view in a frame at `t_s`.
  void Expect(NodeId node, double t_s);
  // The node was detected in this frame.
  void Seen(NodeId node, double t_s);
  // Closes the passes of nodes not in `still_open` (or all when null),
  // returning (node, verdict) for those with a verdict.
  std::vector<std::pair<NodeId, PassVerdict>> Close(const std::set<NodeId>* still_open);
  std::size_t open() const { return passes_.size(); }

 private:
  std::map<NodeId, PassRecord> passes_;
};

}  // namespace oltsm::core
