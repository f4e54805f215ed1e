#pragma once
// The per-map mapping engine (DESIGN §3): owns the long-term graph and every
// robot's session, and turns one validated frame into the frame's mapping
// result — associations, new / refined / merged / retired / restored nodes,
// the session state, the pose, and the GraphDelta storage writes in the same
// transaction as the robot's (boot_id, seq).
//
// Not thread-safe: one Mapper per open map, driven by the map's writer
// strand. Idempotency (a repeated (boot_id, seq)) is the API's job; a new
// boot_id for a robot starts a new session.

#include <Eigen/Core>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "core/change_detection.h"
#include "core/component_layout.h"
#include "core/detection_model.h"
#include "core/frame.h"
#include "core/graph.h"
#include "core/graph_delta.h"
#include "core/heading_bias.h"
#include "core/loop_closure.h"
#include "core/map_settings.h"
#include "core/session.h"
#include "core/status.h"

namespace oltsm::core {

struct MapperOptions {
  SensorNoise noise;
  double motion_gate_m = 0.5;         // base of the motion gate (§3.2)
  double tentative_max_gap_s = 1.0;   // a tentative unseen this long is dropped
  int relocalize_every = 5;           // frames between attempts while NEW / LOST
  int restore_after = 2;              // sightings that restore a retired node
  double promotion_gate_floor_m = 0.5;  // minimum radius of the pre-promotion check
  double duplicate_radius_m = 1.0;      // same-class nodes this close after a merge are one
  double untied_wait_s = 3.0;           // NEW/LOST: promote anyway after this long
  // Loop-closure checks of one session run at least this far apart (stamp
  // seconds): a promotion owes a check, paid once the interval has passed.
  // Each check is a localizer query on the map's writer; a robot in new
  // ground promotes several times a second, and 32 robots at 30 frames/s
  // asked for 116 checks/s (38 % of the writer's time) when every promotion
  // was checked at once. 1.0 s was too sparse for ConfirmPlace on the fleet
  // run (docs/MAPPING.md "Loop closure reads the published index").
  double loop_closure_min_interval_s = 0.5;
  // While the map sheds its background work (SetShedding: the server past
  // capacity), a session's loop-closure checks run at least this far apart
  // instead (stamp seconds). The checks' answers take a fifth to a third of a
  // core at a fleet's rate; past capacity that CPU goes to the frames (the
  // robots' data). Not further: a loop is confirmed by two checks that see
  // the same place, so checks must come closer than the time a robot takes
  // to pass a place. On the loop run (1 m/s, 10 frames/s, 80 objects) checks
  // 2 s apart closed every loop in five of five runs; 3 s apart left 0 or 3
  // duplicates, 6 s 1, 12 s 32 (MapperTest.SheddingSpacesLoopClosureChecks). Relocalization of
  // NEW and LOST sessions is never spaced out.
  double loop_closure_shed_interval_s = 2.0;
  // The compass bias is tracked across frames (core/heading_bias.h); off,
  // each frame corrects only the yaw error it measures itself.
  bool track_heading_bias = true;
  HeadingBiasOptions heading_bias;
};

struct MappingResult {
  std::string robot_id;
  std::string boot_id;
  std::int64_t seq = 0;
  bool new_session = false;  // this frame started a session (first frame, or a new boot_id)
  // Detection index → node id (new nodes included), ascending by index.
  std::vector<std::pair<std::size_t, NodeId>> associations;
  std::vector<std::size_t> dynamic_detections;  // reported, never mapped
  std::vector<NodeId> new_nodes;
  std::vector<NodeId> refined_nodes;            // re-observed existing nodes
  std::vector<std::pair<NodeId, NodeId>> refined_edges;
  std::int64_t rejected_edge_observations = 0;  // 3σ rejections in this frame
  std::vector<std::pair<NodeId, NodeId>> merged;  // (merged-away, survivor)
  std::vector<NodeId> retired_nodes;
  std::vector<NodeId> restored_nodes;
  SessionState state = SessionState::kNew;
  std::optional<RobotPose> pose;  // set iff state == kTracking
  std::size_t wg_size = 0;
  bool loop_closure_checked = false;
  bool relocalization_queried = false;  // this frame asked (or handed over) a relocalization query
  GraphDelta delta;
};

// What storage keeps per robot, to bring sessions back after a restart.
struct RobotState {
  std::string robot_id;
  std::string boot_id;
  std::int64_t last_seq = -1;
};

// A read-only view of one session.
struct SessionInfo {
  std::string robot_id;
  std::string boot_id;
  std::int64_t serial = 0;
  SessionState state = SessionState::kNew;
  std::int64_t last_seq = -1;
  std::optional<RobotPose> pose;
  std::size_t stg_size = 0;
  std::size_t wg_size = 0;
  std::size_t tentatives = 0;
};

class Mapper {
 public:
  // InvalidArgument if `settings` fail ValidateMapSettings.
  static Result<std::unique_ptr<Mapper>> Create(MapSettings settings, MapperOptions options = {});

  // Loop closure and relocalization go through `matcher`; without one the
  // mapper never merges and NEW/LOST sessions start new components.
  void SetPlaceMatcher(std::unique_ptr<PlaceMatcher> matcher) { matcher_ = std::move(matcher); }
  PlaceMatcher* place_matcher() const { return matcher_.get(); }
  // Loop-closure queries go to `matcher` instead, and relocalization too
  // when no PlaceMatcher is set: a check hands its query over and goes on;
  // the answer is applied at a later frame of the same session (at most one
  // query of each kind per session in flight). The writer then never waits
  // for a localizer query. An untied session holds its ready tentatives
  // while its relocalization query is out (as long as it would wait for a
  // synchronous answer: untied_wait_s). With both matchers set,
  // relocalization stays synchronous (docs/MAPPING.md "Relocalization off
  // the strand" says why that is the server's default).
  void SetAsyncPlaceMatcher(std::unique_ptr<AsyncPlaceMatcher> matcher) { async_matcher_ = std::move(matcher); }
  AsyncPlaceMatcher* async_place_matcher() const { return async_matcher_.get(); }
  // Whether loop-closure checks are spaced by loop_closure_shed_interval_s
  // (on) or loop_closure_min_interval_s (off, the default); from the next
  // frame.
  void SetShedding(bool on) { shedding_ = on; }
  bool shedding() const { return shedding_; }
  // What `robot_id`'s detector reports and sees (DESIGN §3.7).
  void SetDetectorProfile(const std::string& robot_id, DetectorProfile profile);

  // Maps one frame (DESIGN §3 steps 1–7). InvalidArgument (naming the field)
  // if the frame fails ValidateFrame, and then nothing changes; Internal if a
  // layout solve fails.
  Result<MappingResult> ProcessFrame(const Frame& frame);

  // Ties `robot_id`'s session to the map after a relocalization answer: the
  // robot is at anchor + anchor_p_robot (ENU). NotFound for an unknown robot
  // or node; FailedPrecondition for a retired anchor.
  Status ResumeSession(const std::string& robot_id, NodeId anchor, const Eigen::Vector3d& anchor_p_robot);

  // Replaces the map after a restart: the graph as stored and each robot's
  // last (boot_id, seq). Sessions come back LOST. Error if a layout fails.
  Status LoadFrom(Graph graph, const std::vector<RobotState>& robots);

  // The long-term graph (copy it for a snapshot; copies are cheap).
  const Graph& graph() const { return graph_; }
  const ComponentLayouts& layouts() const { return layouts_; }
  ComponentLayouts& mutable_layouts() { return layouts_; }
  const MapSettings& settings() const { return settings_; }
  // The session of `robot_id`, if any.
  std::optional<SessionInfo> FindSession(const std::string& robot_id) const;
  std::vector<SessionInfo> Sessions() const;

 private:
  Mapper(MapSettings settings, MapperOptions options) : settings_(std::move(settings)), options_(options) {}

  struct FrameWork;  // scratch of one ProcessFrame call (mapper.cc)

  Session& SessionFor(const Frame& frame, FrameWork& w);
  void EndSession(Session& s, FrameWork& w, bool judge_passes);
  void ObserveNode(NodeId id, const Observation& o, const Frame& frame, Session& s, FrameWork& w);
  Status RefreshWorkingGraph(Session& s);
  Status Relocalize(Session& s, FrameWork& w);
  // Relocalization goes to the async matcher (no PlaceMatcher is set).
  bool RelocalizesAsync() const { return !matcher_ && async_matcher_; }
  // The session's tentatives seen in ≥ 2 frames as a relocalization query
  // (positions in W), with the tentative id of each item; fewer than 3: none.
  std::optional<PlaceQuery> RelocalizationQuery(const Session& s, std::vector<int>& item_tentative) const;
  // Acts on a (framed) answer to a relocalization query: a failure marks the
  // frame (its ready tentatives become a new component); a LOCALIZED answer
  // ties the session (a NEW one once ConfirmPlace agrees): each matched
  // tentative still held becomes its node.
  Status ApplyRelocalization(Session& s, const std::vector<int>& item_tentative, const PlaceMatch& m,
                             FrameWork& w);
  // The asynchronous path of Relocalize, at the Promote step of every frame
  // of an untied session: applies a finished answer, else asks when no query
  // is out and either tentatives are ready or relocalize_every frames passed.
  Status AsyncRelocalize(Session& s, bool ready, FrameWork& w);
  // Moves the async matcher's finished answers to their queries.
  void CollectAnswers();
  // Whether a LOCALIZED `match` may change the map (tie, merge, fuse): only
  // when `pending` holds an earlier match of the same component with the
  // same offset, made ≥ kConfirmTravelM of travel before. Otherwise the
  // match becomes `pending` and false is returned.
  bool ConfirmPlace(const Session& s, const PlaceMatch& match, std::optional<Session::PendingPlace>& pending) const;
  Status Promote(Session& s, FrameWork& w);
  Result<NodeId> AddPromotedNode(const Tentative& t, FrameWork& w);
  Status AddEdgeBetween(NodeId a, NodeId b, const Eigen::Vector3d& d_ab, const Eigen::Matrix3d& cov, FrameWork& w);
  Status LoopClosure(Session& s, FrameWork& w);
  // The session's STG as a loop-closure query: positions in W, excluded =
  // WG ∪ STG. Fewer than 3 items: none.
  std::optional<PlaceQuery> LoopQuery(const Session& s) const;
  // Acts on a (framed) answer to `q`: confirm, the drift rule, merge, fuse.
  Status ApplyLoopMatch(Session& s, const PlaceQuery& q, const PlaceMatch& m, FrameWork& w);
  // The asynchronous path of LoopClosure: hands the session's query over
  // when one is due and none is in flight.
  Status AsyncLoopClosure(Session& s, bool due, FrameWork& w);
  // Applies the session's finished answer, if any (start of its frames).
  Status ApplyLoopAnswer(Session& s, FrameWork& w);
  void ChangeDetection(Session& s, FrameWork& w);
  void ApplyVerdicts(Session& s, const std::vector<std::pair<NodeId, PassVerdict>>& verdicts, FrameWork& w);
  bool DetectorReports(const std::string& robot_id, ClassId c) const;
  const DetectorProfile& ProfileOf(const std::string& robot_id) const;
  std::optional<RobotPose> PoseOf(const Session& s) const;
  static SessionInfo InfoOf(const Session& s);

  MapSettings settings_;
  MapperOptions options_;
  Graph graph_;
  ComponentLayouts layouts_;
  std::unique_ptr<PlaceMatcher> matcher_;
  std::unique_ptr<AsyncPlaceMatcher> async_matcher_;
  bool shedding_ = false;
  // Queries handed to async_matcher_, by ticket, with their answer once
  // finished; dropped when applied or when the session ends.
  struct QueryInFlight {
    PlaceQuery query;
    std::vector<int> item_tentative;  // relocalization: the tentative of each item
    std::optional<Result<PlaceMatch>> answer;
  };
  std::map<std::uint64_t, QueryInFlight> queries_;
  std::uint64_t next_ticket_ = 1;
  std::map<std::string, Session> sessions_;
  std::map<std::string, DetectorProfile> profiles_;
  std::map<std::string, std::set<ClassId>> classes_sent_;  // per robot, when no profile is registered
  std::map<NodeId, std::int64_t> miss_session_;            // node → last session serial reporting a miss
  std::int64_t next_session_serial_ = 1;
};

}  // namespace oltsm::core
