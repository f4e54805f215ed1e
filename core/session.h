#pragma once
// Robot sessions (DESIGN §3.5): NEW, TRACKING, LOST, each with its own STG,
// WG and tentatives over the one shared long-term graph.
//
//   NEW      : started (a new boot_id); not yet tied to the map.
//   TRACKING : associated or added a node recently; has a pose.
//   LOST     : N frames in which landmarks were seen but none associated, or
//              T seconds without landmarks and without odometry. Frames
//              without landmarks only widen the motion gate. Landmarks that
//              associate nothing do not reset the T clock (a false detection
//              every few seconds must not keep a blind robot TRACKING).
// A NEW or LOST session relocalizes before adding nodes; one that starts in
// unmapped space starts a new component.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>

#include "core/change_detection.h"
#include "core/heading_bias.h"
#include "core/ids.h"
#include "core/map_settings.h"
#include "core/memory.h"
#include "core/tentatives.h"

namespace oltsm::core {

// Never renumber: stored with the robot's row and sent to clients.
enum class SessionState : int { kNew = 0, kTracking = 1, kLost = 2 };

// "new" / "tracking" / "lost".
const char* SessionStateName(SessionState state);

// The robot's pose after a TRACKING frame. No global pose exists: it is
// given relative to its nearest STG node and in that node's component frame.
struct RobotPose {
  NodeId anchor;                                             // nearest STG node
  Eigen::Vector3d anchor_p_robot = Eigen::Vector3d::Zero();  // robot − anchor, ENU
  ComponentId component;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();        // in the component frame
  std::int64_t layout_version = 0;
  Eigen::Quaterniond enu_q_body = Eigen::Quaterniond::Identity();
  double heading_deg = 0.0;  // compass heading used
};

// What the rules of §3.5 need to know about one frame.
struct FrameEvidence {
  bool has_landmarks = false;  // ≥ 1 landmark observation after filtering
  bool associated = false;     // ≥ 1 observation associated or promoted
  bool has_odometry = false;
  double stamp_s = 0.0;
};

// The counters behind the state rules.
struct SessionClock {
  int frames_unassociated = 0;      // consecutive frames with landmarks, none associated
  double last_fix_s = 0.0;          // last frame with an association or odometry
};

// Applies DESIGN §3.5 to one frame: the next state. `tied` = the session has
// an STG in the map after this frame.
SessionState NextSessionState(SessionState current, bool tied, const FrameEvidence& evidence,
                              const MappingThresholds& thresholds, SessionClock& clock);

// One robot session: everything the mapper keeps per robot.
struct Session {
  std::string robot_id;
  std::string boot_id;
  std::int64_t serial = 0;   // mapper-wide session number
  SessionState state = SessionState::kNew;
  std::int64_t last_seq = -1;
  std::int64_t frames = 0;   // frames processed in this session
  bool has_stamp = false;
  Stamp last_stamp;
  SessionClock clock;

  // Session frame W (ENU axes): the robot's position in it, the last heading.
  Eigen::Vector3d robot_p = Eigen::Vector3d::Zero();
  Eigen::Matrix3d heading_R_body = Eigen::Matrix3d::Identity();
  std::optional<Eigen::Isometry3d> last_odom_T_body;
  double last_position_fix_s = 0.0;  // last frame whose translation was measured
  double odom_since_fix_m = 0.0;     // odometry travelled since then
  // The compass bias tracked over the session's frames (core/heading_bias.h);
  // kept through LOST (the robot is still where the bias was measured).
  HeadingBias heading_bias;

  ShortTermGraph stg;
  WorkingGraph wg;
  bool wg_stale = true;
  TentativeSet tentatives;
  std::int64_t frames_since_loop_check = 0;
  // A promotion asked for a loop-closure check not run yet (the last one was
  // less than MapperOptions::loop_closure_min_interval_s ago), and when the
  // last one ran (stamp seconds; none yet: −∞).
  bool loop_check_owed = false;
  double last_loop_check_s = -std::numeric_limits<double>::infinity();
  // The loop-closure and relocalization queries handed to an
  // AsyncPlaceMatcher and not applied yet (Mapper::queries_); 0 = none.
  std::uint64_t loop_ticket = 0;
  std::uint64_t relocalization_ticket = 0;
  std::int64_t frames_since_relocalization = 0;
  // A place match not yet acted on (Mapper::ConfirmPlace): one slot for
  // relocalization (tying the session), one for loop closure (merging).
  struct PendingPlace {
    ComponentId component;
    Eigen::Vector3d q_to_component = Eigen::Vector3d::Zero();
    Eigen::Vector3d robot_p = Eigen::Vector3d::Zero();  // where the session was
    std::vector<NodeId> nodes;  // the map nodes the match verified, sorted
  };
  std::optional<PendingPlace> pending_tie;
  std::optional<PendingPlace> pending_loop;

  PassTracker passes;
  std::map<NodeId, int> retired_hits;  // sightings of retired nodes, to restore
  std::optional<RobotPose> pose;
};

}  // namespace oltsm::core
