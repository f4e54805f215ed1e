#include "core/mapper.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <unordered_set>

#include "core/association.h"
#include "core/edge_refinement.h"
#include "core/frames.h"
#include "core/layout.h"

namespace oltsm::core {

// Scratch of one ProcessFrame call.
struct Mapper::FrameWork {
  const Frame* frame = nullptr;
  ObservedFrame observed;
  DeltaRecorder recorder;
  MappingResult result;
  std::vector<char> consumed;  // per landmark: associated, restored or promoted
  std::vector<NodeId> node_of; // per landmark: the node it became (if any)
  std::vector<int> tentative_of;  // per landmark: the tentative it fed (0 = none)
  bool associated = false;
  bool relocalization_failed = false;  // a query of ≥ 3 objects found no place
  std::size_t promotions = 0;
};

namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

// Corrects a frame's heading by `yaw_rad` (ENU, counter-clockwise): every
// observation, its covariances and the body attitude turn about the robot.
void RotateFrame(double yaw_rad, std::vector<Observation>& obs, Eigen::Matrix3d& heading_R_body) {
  if (yaw_rad == 0.0) return;
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (Observation& o : obs) {
    o.heading_p = Rz * o.heading_p;
    o.sensor_cov = RotateCovariance(Rz, o.sensor_cov);
    o.cov = RotateCovariance(Rz, o.cov);
  }
  heading_R_body = Rz * heading_R_body;
}

// A loop closure inside one component may move a node by this much, or by
// this share of the graph path between the two nodes it fuses (core/
// loop_closure.h PlausibleDrift).
constexpr double kLoopMinCorrectionM = 3.0;
constexpr double kLoopDriftPerMetre = 0.1;

// A merge of two components needs its WG to agree with the other side
// (MergeAgreement): at least 3 supported nodes (the match's own pairs), and
// this many per contradicted one, same-class within this radius. On the
// fleet run's hallway the true merges had 20 supported / 2 contradicted and
// 16 / 0 WG nodes, a false one 48 m off (a repeating stretch) 10 / 4
// (docs/MAPPING.md "Merges checked against the working graph").
constexpr int kMergeSupportPerContradiction = 4;
constexpr double kMergeAgreementRadiusM = 2.0;

// The pre-promotion check looks this many hops around the STG.
constexpr int kPromotionCheckHops = kWorkingHops + 3;

// A measured relation from a new node to an existing one (DESIGN §1 edge
// rule): co-observed, or chained through at most 2 measured edges.
struct MeasuredRelation {
  NodeId other;
  Eigen::Vector3d d = Eigen::Vector3d::Zero();  // p_other − p_new
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();
  int chain = 0;  // 0 = co-observed, 1 or 2 = edges chained
};

// The edge rule for one new node: its K nearest measured relations within
// r_max. One small function, so that moving to core/edge_rule.h
// (EdgeRuleNeighbours) is a one-line change.
std::vector<MeasuredRelation> ChooseEdges(std::vector<MeasuredRelation> relations, int k, double r_max) {
  relations.erase(std::remove_if(relations.begin(), relations.end(),
                                 [&](const MeasuredRelation& r) { return r.d.norm() > r_max; }),
                  relations.end());
  std::sort(relations.begin(), relations.end(), [](const MeasuredRelation& a, const MeasuredRelation& b) {
    const double da = a.d.norm(), db = b.d.norm();
    return da != db ? da < db : a.other < b.other;
  });
  if (relations.size() > static_cast<std::size_t>(k)) relations.resize(static_cast<std::size_t>(k));
  return relations;
}

Eigen::Quaterniond QuaternionOf(const Eigen::Matrix3d& R) { return Eigen::Quaterniond(R).normalized(); }

}  // namespace

Result<std::unique_ptr<Mapper>> Mapper::Create(MapSettings settings, MapperOptions options) {
  OLTSM_RETURN_IF_ERROR(ValidateMapSettings(settings));
  return std::unique_ptr<Mapper>(new Mapper(std::move(settings), options));
}

void Mapper::SetDetectorProfile(const std::string& robot_id, DetectorProfile profile) {
  profiles_[robot_id] = std::move(profile);
}

const DetectorProfile& Mapper::ProfileOf(const std::string& robot_id) const {
  static const DetectorProfile kDefault;
  auto it = profiles_.find(robot_id);
  return it == profiles_.end() ? kDefault : it->second;
}

bool Mapper::DetectorReports(const std::string& robot_id, ClassId c) const {
  if (auto it = profiles_.find(robot_id); it != profiles_.end()) return it->second.classes.count(c) > 0;
  auto it = classes_sent_.find(robot_id);
  return it != classes_sent_.end() && it->second.count(c) > 0;
}

SessionInfo Mapper::InfoOf(const Session& s) {
  SessionInfo i;
  i.robot_id = s.robot_id;
  i.boot_id = s.boot_id;
  i.serial = s.serial;
  i.state = s.state;
  i.last_seq = s.last_seq;
  i.pose = s.pose;
  i.stg_size = s.stg.size();
  i.wg_size = s.wg.nodes.size();
  i.tentatives = s.tentatives.items().size();
  return i;
}

std::optional<SessionInfo> Mapper::FindSession(const std::string& robot_id) const {
  auto it = sessions_.find(robot_id);
  if (it == sessions_.end()) return std::nullopt;
  return InfoOf(it->second);
}

std::vector<SessionInfo> Mapper::Sessions() const {
  std::vector<SessionInfo> out;
  for (const auto& [_, s] : sessions_) out.push_back(InfoOf(s));
  return out;
}

void Mapper::EndSession(Session& s, FrameWork& w, bool judge_passes) {
  queries_.erase(s.loop_ticket);  // an answer arriving later is dropped
  queries_.erase(s.relocalization_ticket);
  s.loop_ticket = 0;
  s.relocalization_ticket = 0;
  std::vector<std::pair<NodeId, PassVerdict>> verdicts = s.passes.Close(nullptr);
  if (judge_passes) ApplyVerdicts(s, verdicts, w);
}

Session& Mapper::SessionFor(const Frame& frame, FrameWork& w) {
  auto it = sessions_.find(frame.robot_id);
  if (it != sessions_.end() && it->second.boot_id == frame.boot_id) return it->second;
  if (it != sessions_.end()) EndSession(it->second, w, true);
  Session s;
  s.heading_bias = HeadingBias(options_.heading_bias);
  s.robot_id = frame.robot_id;
  s.boot_id = frame.boot_id;
  s.serial = next_session_serial_++;
  w.result.new_session = true;
  sessions_[frame.robot_id] = std::move(s);
  return sessions_[frame.robot_id];
}

Status Mapper::RefreshWorkingGraph(Session& s) {
  // Retired nodes ride along (never associated) so they can be restored.
  Result<WorkingGraph> wg = BuildWorkingGraph(graph_, s.stg, kWorkingHops, /*include_retired=*/true);
  if (!wg.ok()) return wg.status();
  const std::size_t refreshes = s.wg.refreshes + 1;
  s.wg = std::move(wg).value();
  s.wg.refreshes = refreshes;
  s.wg_stale = false;
  return Status::Ok();
}

void Mapper::ObserveNode(NodeId id, const Observation& o, const Frame& frame, Session& s, FrameWork& w) {
  Node* n = graph_.MutableNode(id);
  if (!n) return;
  // Running mean of the score over observations.
  n->mean_score = (n->mean_score * static_cast<double>(n->observations) + o.score) /
                  static_cast<double>(n->observations + 1);
  ++n->observations;
  n->last_seen = frame.stamp;
  n->last_robot = frame.robot_id;
  if (n->colour.empty()) n->colour = o.colour;
  w.recorder.TouchNode(id);
  s.passes.Seen(id, frame.stamp.seconds());
}

Status Mapper::AddEdgeBetween(NodeId a, NodeId b, const Eigen::Vector3d& d_ab, const Eigen::Matrix3d& cov,
                              FrameWork& w) {
  Edge e;
  e.i = a;
  e.j = b;
  e.d = d_ab;
  e.cov = cov;
  e.n_obs = 1;
  OLTSM_RETURN_IF_ERROR(graph_.SetEdge(e));
  w.recorder.TouchEdge(a, b);
  // An edge between two components joins their layouts: p_b = p_a + d_ab.
  const ComponentId ca = layouts_.ComponentOf(a), cb = layouts_.ComponentOf(b);
  if (ca != cb) {
    const auto pa = layouts_.Position(a), pb = layouts_.Position(b);
    if (pa && pb) layouts_.Merge(ca, cb, *pa + d_ab - *pb);
  }
  return Status::Ok();
}

Result<NodeId> Mapper::AddPromotedNode(const Tentative& t, FrameWork& w) {
  const Frame& frame = *w.frame;
  Node node;
  node.class_id = t.class_id;
  node.colour = t.colour;
  node.mean_score = t.mean_score();
  node.observations = t.frames;
  node.first_seen = t.first_seen;
  node.last_seen = t.last_seen;
  node.first_robot = frame.robot_id;
  node.last_robot = frame.robot_id;
  const NodeId id = graph_.AddNode(node);
  w.recorder.TouchNode(id);
  w.result.new_nodes.push_back(id);

  // Measured relations: co-observed nodes, then chains of ≤ 2 map edges.
  std::unordered_map<NodeId, MeasuredRelation> rel;
  for (const auto& [other, co] : t.co_observed) {
    const NodeId o = graph_.Resolve(other);
    const Node* on = graph_.FindNode(o);
    if (!on || on->state != NodeState::kActive || o == id) continue;
    MeasuredRelation r{o, co.mean(), co.cov / std::max(1, co.count), 0};
    auto [it, inserted] = rel.emplace(o, r);
    if (!inserted && r.cov.trace() < it->second.cov.trace()) it->second = r;
  }
  std::vector<MeasuredRelation> direct;
  for (const auto& [_, r] : rel) direct.push_back(r);
  std::sort(direct.begin(), direct.end(),
            [](const MeasuredRelation& a, const MeasuredRelation& b) { return a.other < b.other; });
  for (const MeasuredRelation& r0 : direct) {
    for (NodeId k1 : graph_.Neighbours(r0.other)) {
      const Node* n1 = graph_.FindNode(k1);
      if (!n1 || n1->state != NodeState::kActive || k1 == id) continue;
      const Edge* e1 = graph_.FindEdge(r0.other, k1);
      MeasuredRelation r1{k1, r0.d + OrientedVector(*e1, r0.other), r0.cov + e1->cov, 1};
      if (!rel.count(k1)) rel.emplace(k1, r1);
      for (NodeId k2 : graph_.Neighbours(k1)) {
        const Node* n2 = graph_.FindNode(k2);
        if (!n2 || n2->state != NodeState::kActive || k2 == id || rel.count(k2)) continue;
        const Edge* e2 = graph_.FindEdge(k1, k2);
        rel.emplace(k2, MeasuredRelation{k2, r1.d + OrientedVector(*e2, k1), r1.cov + e2->cov, 2});
      }
    }
  }
  std::vector<MeasuredRelation> all;
  for (const auto& [_, r] : rel) all.push_back(r);
  const std::vector<MeasuredRelation> chosen =
      ChooseEdges(std::move(all), settings_.thresholds.knn, settings_.thresholds.edge_max_range_m);

  // Layout: placed from its first (nearest) relation's node; a new
  // component when it has none.
  if (chosen.empty()) {
    layouts_.AddNode(id, std::nullopt, Eigen::Vector3d::Zero());
  } else {
    const MeasuredRelation& first = chosen.front();
    const auto p = layouts_.Position(first.other);
    layouts_.AddNode(id, layouts_.ComponentOf(first.other), p ? Eigen::Vector3d(*p - first.d) : Eigen::Vector3d::Zero());
  }
  for (const MeasuredRelation& r : chosen) OLTSM_RETURN_IF_ERROR(AddEdgeBetween(id, r.other, r.d, r.cov, w));
  return id;
}

// Place matches change the map's topology — a tie puts a session's nodes
// into a component, a loop closure merges components or fuses nodes — and a
// false one corrupts the map for every robot on it, for good: the layout of
// the merged component is then inconsistent, so associations around it fail
// and sessions there add duplicates frame after frame. A repetitive place (a
// corridor of doors and signs) gives confident false matches, above all
// while the map is small and holds no second candidate to be ambiguous with.
// So a NEW session's first tie, and every loop closure, act only once
// confirmed: an earlier match of the same session
// to the same component with the same offset q_to_component (within
// kConfirmOffsetM), made at least kConfirmTravelM of travel earlier. The
// session frame W is fixed, so a true match keeps its offset while the robot
// moves on and sees other objects; a false match in a repeating place
// drifts by the period or vanishes. "Later" means new evidence: kConfirmTravelM
// of travel, or kConfirmNewNodes map nodes the first match did not verify
// (a robot turning on the spot sees new objects without travelling).
constexpr double kConfirmOffsetM = 1.0;
constexpr double kConfirmTravelM = 1.0;
constexpr std::size_t kConfirmNewNodes = 2;

bool Mapper::ConfirmPlace(const Session& s, const PlaceMatch& match,
                          std::optional<Session::PendingPlace>& pending) const {
  Session::PendingPlace now{match.component, match.q_to_component, s.robot_p, {}};
  for (const auto& [_, node] : match.pairs) now.nodes.push_back(node);
  std::sort(now.nodes.begin(), now.nodes.end());
  if (pending && pending->component == match.component &&
      (pending->q_to_component - match.q_to_component).norm() <= kConfirmOffsetM) {
    std::size_t fresh = 0;
    for (NodeId n : now.nodes) fresh += !std::binary_search(pending->nodes.begin(), pending->nodes.end(), n);
    if ((s.robot_p - pending->robot_p).norm() >= kConfirmTravelM || fresh >= kConfirmNewNodes) {
      pending.reset();
      return true;
    }
  }
  // A first match, a different one, or the same one seen from the same
  // spot: keep the newest and wait (a match from the same spot keeps its
  // older position, so travel counts from the first sighting).
  if (!(pending && pending->component == match.component &&
        (pending->q_to_component - match.q_to_component).norm() <= kConfirmOffsetM)) {
    pending = now;
  }
  return false;
}

std::optional<PlaceQuery> Mapper::RelocalizationQuery(const Session& s, std::vector<int>& item_tentative) const {
  PlaceQuery q;
  item_tentative.clear();
  for (const Tentative& t : s.tentatives.items()) {
    if (t.frames < 2) continue;
    q.items.push_back(PlaceQueryItem{t.class_id, t.colour, t.position(), NodeId{}});
    item_tentative.push_back(t.id);
  }
  if (q.items.size() < 3) return std::nullopt;
  q.robot_p = s.robot_p;
  q.robot_yaw_enu_rad = std::atan2(s.heading_R_body(1, 0), s.heading_R_body(0, 0));
  return q;
}

Status Mapper::Relocalize(Session& s, FrameWork& w) {
  s.frames_since_relocalization = 0;
  if (!matcher_ || graph_.node_count() == 0) return Status::Ok();
  std::vector<int> item_tentative;
  std::optional<PlaceQuery> q = RelocalizationQuery(s, item_tentative);
  if (!q) return Status::Ok();
  w.result.relocalization_queried = true;
  Result<PlaceMatch> m = matcher_->Match(graph_, layouts_, *q);
  if (!m.ok()) return m.status();
  return ApplyRelocalization(s, item_tentative, *m, w);
}

void Mapper::CollectAnswers() {
  for (auto& [ticket, answer] : async_matcher_->Finished()) {
    if (auto it = queries_.find(ticket); it != queries_.end()) it->second.answer = std::move(answer);
  }
}

Status Mapper::AsyncRelocalize(Session& s, bool ready, FrameWork& w) {
  if (s.relocalization_ticket != 0) {
    CollectAnswers();
    auto it = queries_.find(s.relocalization_ticket);
    if (it != queries_.end() && !it->second.answer) return Status::Ok();  // still out: wait
    s.relocalization_ticket = 0;
    if (it != queries_.end()) {
      QueryInFlight done = std::move(it->second);
      queries_.erase(it);
      // A failed query (not a failed match) changes nothing; asked again below.
      if (done.answer->ok()) {
        OLTSM_RETURN_IF_ERROR(ApplyRelocalization(
            s, done.item_tentative, FrameMatch(graph_, layouts_, done.query, std::move(**done.answer)), w));
      }
      if (!s.stg.empty() || w.relocalization_failed) return Status::Ok();
    }
  }
  if (graph_.node_count() == 0 || (!ready && s.frames_since_relocalization < options_.relocalize_every)) {
    return Status::Ok();
  }
  std::vector<int> item_tentative;
  std::optional<PlaceQuery> q = RelocalizationQuery(s, item_tentative);
  if (!q) return Status::Ok();
  const std::uint64_t ticket = next_ticket_++;
  if (!async_matcher_->Submit(ticket, graph_, *q)) return Status::Ok();  // full: asked again later
  queries_.emplace(ticket, QueryInFlight{std::move(*q), std::move(item_tentative), std::nullopt});
  s.relocalization_ticket = ticket;
  s.frames_since_relocalization = 0;
  w.result.relocalization_queried = true;
  return Status::Ok();
}

Status Mapper::ApplyRelocalization(Session& s, const std::vector<int>& item_tentative, const PlaceMatch& m,
                                   FrameWork& w) {
  if (m.outcome != PlaceOutcome::kLocalized) {
    w.relocalization_failed = true;
    return Status::Ok();
  }
  // A NEW session has no past in the map: its first tie must be confirmed.
  // A LOST one was tracked until moments ago and re-ties as before.
  if (s.state == SessionState::kNew && !ConfirmPlace(s, m, s.pending_tie)) return Status::Ok();
  // Tie the session: each matched tentative is that node.
  for (auto [qi, node] : m.pairs) {
    node = graph_.Resolve(node);
    const Node* n = graph_.FindNode(node);
    if (qi >= item_tentative.size() || !n || n->state != NodeState::kActive) continue;
    const Tentative* t = s.tentatives.Find(item_tentative[qi]);
    if (!t || t->class_id != n->class_id) continue;
    s.stg.Touch(node, t->position());
    if (t->last_frame == s.frames) {
      for (std::size_t li = 0; li < w.observed.landmarks.size(); ++li) {
        if (w.tentative_of[li] == t->id) {
          w.consumed[li] = 1;
          w.node_of[li] = node;
          ObserveNode(node, w.observed.landmarks[li], *w.frame, s, w);
          w.associated = true;
        }
      }
    }
    s.tentatives.Promoted(t->id, node);
  }
  if (!s.stg.empty()) {
    s.wg_stale = true;
    OLTSM_RETURN_IF_ERROR(RefreshWorkingGraph(s));
  }
  return Status::Ok();
}

Status Mapper::Promote(Session& s, FrameWork& w) {
  const MappingThresholds& th = settings_.thresholds;
  std::vector<int> ready = s.tentatives.Ready(th, s.frames);
  if (ready.empty()) return Status::Ok();
  // A NEW or LOST session relocalizes before adding nodes. It adds them (a
  // new component) only once a query of ≥ 3 objects failed, or the map is
  // empty, or its oldest ready tentative has waited untied_wait_s.
  if (s.stg.empty()) {
    if (!RelocalizesAsync()) OLTSM_RETURN_IF_ERROR(Relocalize(s, w));
    ready = s.tentatives.Ready(th, s.frames);
    if (ready.empty()) return Status::Ok();
    if (s.stg.empty() && (matcher_ || async_matcher_) && graph_.node_count() > 0 && !w.relocalization_failed) {
      double oldest = w.frame->stamp.seconds();
      for (int id : ready) oldest = std::min(oldest, s.tentatives.Find(id)->first_seen.seconds());
      if (w.frame->stamp.seconds() - oldest < options_.untied_wait_s) return Status::Ok();
    }
  }
  // Every node of the class near the tentative, in the long-term graph as it
  // is now (other robots' new nodes included): a fresh local layout wider
  // than the WG, since the sensor sees farther than 3 hops. A retired node
  // found there is restored rather than duplicated.
  Positions fresh;
  if (!s.stg.empty()) {
    Result<WorkingGraph> wide = BuildWorkingGraph(graph_, s.stg, kPromotionCheckHops, /*include_retired=*/true);
    if (!wide.ok()) return wide.status();
    fresh = std::move(wide->positions);
  }
  for (int tid : ready) {
    const Tentative* tp = s.tentatives.Find(tid);
    if (!tp) continue;
    const Tentative t = *tp;
    const Eigen::Vector3d p = t.position();
    NodeId existing;
    double best = std::max(t.gate_m, options_.promotion_gate_floor_m);
    for (const auto& [nid, np] : fresh) {
      const Node* n = graph_.FindNode(nid);
      if (!n || n->class_id != t.class_id) continue;
      const double d = (np - p).norm();
      if (d <= best) {
        best = d;
        existing = nid;
      }
    }
    NodeId id = existing;
    if (id.valid()) {
      if (Node* n = graph_.MutableNode(id); n->state == NodeState::kRetired) {
        RestoreNode(*n);
        w.recorder.TouchNode(id);
        w.result.restored_nodes.push_back(id);
      }
      s.stg.Touch(id, fresh[id]);
    } else {
      Result<NodeId> added = AddPromotedNode(t, w);
      if (!added.ok()) return added.status();
      id = *added;
      s.stg.Touch(id, p);
      ++w.promotions;
    }
    for (std::size_t li = 0; li < w.observed.landmarks.size(); ++li) {
      if (w.tentative_of[li] != tid) continue;
      w.consumed[li] = 1;
      w.node_of[li] = id;
      if (existing.valid()) ObserveNode(id, w.observed.landmarks[li], *w.frame, s, w);
      w.associated = true;
    }
    if (!existing.valid()) s.passes.Seen(id, w.frame->stamp.seconds());
    s.tentatives.Promoted(tid, id);
    // The promoted node's co-observed tentatives now relate to it; later
    // promotions in this frame see it in `fresh` through the new edges.
    fresh[id] = existing.valid() ? fresh[id] : p;
  }
  s.wg_stale = true;
  return Status::Ok();
}

std::optional<PlaceQuery> Mapper::LoopQuery(const Session& s) const {
  if (s.stg.size() < 3) return std::nullopt;
  PlaceQuery q;
  for (const StgEntry& e : s.stg.entries()) {
    const Node* n = graph_.FindNode(e.node);
    if (!n) continue;
    q.items.push_back(PlaceQueryItem{n->class_id, n->colour, e.position, e.node});
  }
  q.excluded = s.wg.nodes;
  for (NodeId n : s.stg.Nodes()) q.excluded.push_back(n);
  q.robot_p = s.robot_p;
  q.robot_yaw_enu_rad = std::atan2(s.heading_R_body(1, 0), s.heading_R_body(0, 0));
  return q;
}

Status Mapper::LoopClosure(Session& s, FrameWork& w) {
  s.frames_since_loop_check = 0;
  if (!matcher_) return Status::Ok();
  std::optional<PlaceQuery> q = LoopQuery(s);
  if (!q) return Status::Ok();
  w.result.loop_closure_checked = true;
  Result<PlaceMatch> m = matcher_->Match(graph_, layouts_, *q);
  if (!m.ok()) return m.status();
  return ApplyLoopMatch(s, *q, *m, w);
}

Status Mapper::ApplyLoopAnswer(Session& s, FrameWork& w) {
  CollectAnswers();
  auto it = queries_.find(s.loop_ticket);
  if (s.loop_ticket == 0 || it == queries_.end() || !it->second.answer) return Status::Ok();
  const PlaceQuery q = std::move(it->second.query);
  const Result<PlaceMatch> m = std::move(*it->second.answer);
  queries_.erase(it);
  s.loop_ticket = 0;
  // A failed query changes nothing; the next check asks again.
  if (!m.ok()) return Status::Ok();
  OLTSM_RETURN_IF_ERROR(ApplyLoopMatch(s, q, FrameMatch(graph_, layouts_, q, *m), w));
  if (s.wg_stale && !s.stg.empty()) OLTSM_RETURN_IF_ERROR(RefreshWorkingGraph(s));
  return Status::Ok();
}

Status Mapper::AsyncLoopClosure(Session& s, bool due, FrameWork& w) {
  if (!due || s.loop_ticket != 0) return Status::Ok();
  std::optional<PlaceQuery> q = LoopQuery(s);
  if (!q) return Status::Ok();
  const std::uint64_t ticket = next_ticket_++;
  if (!async_matcher_->Submit(ticket, graph_, *q)) return Status::Ok();  // full: asked again later
  queries_.emplace(ticket, QueryInFlight{std::move(*q), {}, std::nullopt});
  s.loop_ticket = ticket;
  s.frames_since_loop_check = 0;
  s.loop_check_owed = false;
  s.last_loop_check_s = w.frame->stamp.seconds();
  w.result.loop_closure_checked = true;
  return Status::Ok();
}

Status Mapper::ApplyLoopMatch(Session& s, const PlaceQuery& q, const PlaceMatch& m, FrameWork& w) {
  if (m.outcome != PlaceOutcome::kLocalized) return Status::Ok();
  if (!ConfirmPlace(s, m, s.pending_loop)) return Status::Ok();
  // Inside one component the match is a drift correction: each pair's layout
  // distance must be drift the path between its two sightings can explain.
  for (auto [qi, node] : m.pairs) {
    const NodeId source = graph_.Resolve(q.items[qi].source);
    node = graph_.Resolve(node);
    if (layouts_.ComponentOf(source) != layouts_.ComponentOf(node)) continue;
    const std::optional<Eigen::Vector3d> a = layouts_.Position(source), b = layouts_.Position(node);
    if (!a || !b) continue;
    if (!PlausibleDrift(graph_, source, node, (*a - *b).norm(), kLoopMinCorrectionM, kLoopDriftPerMetre)) {
      return Status::Ok();
    }
  }
  // Across components the match merges two maps for good: the session's
  // whole WG, posed in the other component, must agree with what is mapped
  // there (core/loop_closure.h MergeAgreement).
  bool across = false;
  for (auto [qi, node] : m.pairs) {
    const ComponentId from = layouts_.ComponentOf(graph_.Resolve(q.items[qi].source));
    across = across || from != layouts_.ComponentOf(graph_.Resolve(node));
  }
  if (across) {
    const MergeEvidence e =
        MergeAgreement(graph_, layouts_, m.component, m.q_to_component, s.wg.positions, kMergeAgreementRadiusM);
    if (e.support < 3 || e.contradictions * kMergeSupportPerContradiction > e.support) return Status::Ok();
  }
  Result<LoopClosureOutcome> applied = ApplyLoopClosure(graph_, layouts_, q, m, w.recorder, kWorkingHops);
  if (!applied.ok()) return applied.status();
  for (const auto& pair : applied->merged) w.result.merged.push_back(pair);
  if (!applied->merged.empty()) {
    s.stg.Resolve(graph_);
    OLTSM_RETURN_IF_ERROR(RefreshWorkingGraph(s));
    // The two sides of the place now overlap in one layout: fuse the
    // remaining duplicates of objects seen on both sides.
    Result<std::vector<std::pair<NodeId, NodeId>>> fused = FuseOverlappingDuplicates(
        graph_, layouts_, s.wg.nodes, s.wg.positions, options_.duplicate_radius_m, w.recorder);
    if (!fused.ok()) return fused.status();
    for (const auto& pair : *fused) w.result.merged.push_back(pair);
    if (!fused->empty()) {
      s.stg.Resolve(graph_);
      OLTSM_RETURN_IF_ERROR(RefreshWorkingGraph(s));
    }
  }
  return Status::Ok();
}

void Mapper::ApplyVerdicts(Session& s, const std::vector<std::pair<NodeId, PassVerdict>>& verdicts, FrameWork& w) {
  for (auto [id, verdict] : verdicts) {
    Node* n = graph_.MutableNode(id);
    if (!n || n->state != NodeState::kActive) continue;
    bool new_session = false;
    if (verdict == PassVerdict::kMiss) {
      auto [it, inserted] = miss_session_.emplace(graph_.Resolve(id), s.serial);
      new_session = inserted || it->second != s.serial;
      it->second = s.serial;
    }
    const BeliefChange change = ApplyPassVerdict(*n, verdict, new_session, settings_.thresholds.retire_belief);
    w.recorder.TouchNode(id);
    if (change == BeliefChange::kRetired) w.result.retired_nodes.push_back(graph_.Resolve(id));
  }
}

void Mapper::ChangeDetection(Session& s, FrameWork& w) {
  const Frame& frame = *w.frame;
  const DetectorProfile& profile = ProfileOf(frame.robot_id);
  std::set<NodeId> open;
  if (w.associated) {
    // Only frames whose position was measured count as expectations.
    const bool camera = frame.detections_frame == SensorFrame::kCamera;
    const Eigen::Isometry3d cam_T_body = frame.extrinsics.body_T_cam.inverse();
    for (NodeId id : s.wg.nodes) {
      const Node* n = graph_.FindNode(id);
      if (!n || n->state != NodeState::kActive) continue;
      auto it = s.wg.positions.find(id);
      if (it == s.wg.positions.end()) continue;
      open.insert(id);
      if (!DetectorReports(frame.robot_id, n->class_id)) continue;
      const Eigen::Vector3d heading_p = it->second - s.robot_p;
      const Eigen::Vector3d body_p = s.heading_R_body.transpose() * heading_p;
      const Eigen::Vector3d sensor_p = camera ? Eigen::Vector3d(cam_T_body * body_p) : body_p;
      if (WellInsideView(sensor_p, camera, profile)) s.passes.Expect(id, frame.stamp.seconds());
    }
    for (NodeId id : w.node_of)
      if (id.valid()) open.insert(id);
  } else {
    for (NodeId id : s.wg.nodes) open.insert(id);
  }
  ApplyVerdicts(s, s.passes.Close(&open), w);
}

std::optional<RobotPose> Mapper::PoseOf(const Session& s) const {
  if (s.state != SessionState::kTracking || s.stg.empty()) return std::nullopt;
  const StgEntry* nearest = nullptr;
  double best = std::numeric_limits<double>::infinity();
  for (const StgEntry& e : s.stg.entries()) {
    const double d = (e.position - s.robot_p).norm();
    if (d < best && layouts_.Position(e.node)) {
      best = d;
      nearest = &e;
    }
  }
  if (!nearest) return std::nullopt;
  RobotPose pose;
  pose.anchor = nearest->node;
  pose.anchor_p_robot = s.robot_p - nearest->position;
  pose.component = layouts_.ComponentOf(nearest->node);
  pose.position = *layouts_.Position(nearest->node) + pose.anchor_p_robot;
  pose.layout_version = layouts_.Version(pose.component);
  pose.enu_q_body = QuaternionOf(s.heading_R_body);
  pose.heading_deg = CompassDegFromYawEnu(std::atan2(s.heading_R_body(1, 0), s.heading_R_body(0, 0)));
  return pose;
}

Result<MappingResult> Mapper::ProcessFrame(const Frame& frame) {
  OLTSM_RETURN_IF_ERROR(ValidateFrame(frame, settings_));
  const MappingThresholds& th = settings_.thresholds;
  FrameWork w;
  w.frame = &frame;
  Session& s = SessionFor(frame, w);
  w.result.robot_id = frame.robot_id;
  w.result.boot_id = frame.boot_id;
  w.result.seq = frame.seq;
  // An answer to this session's last loop-closure check, if it came back:
  // applied before this frame is associated, as if the check had answered
  // at the end of the frame that asked (core/loop_closure.h AsyncPlaceMatcher).
  if (async_matcher_) OLTSM_RETURN_IF_ERROR(ApplyLoopAnswer(s, w));
  ++s.frames;
  ++s.frames_since_loop_check;
  ++s.frames_since_relocalization;
  const double now = frame.stamp.seconds();
  if (!s.has_stamp) {
    s.last_position_fix_s = now;
    s.clock.last_fix_s = now;
  }

  // 1. Transform, classify, filter.
  w.observed = ObserveFrame(frame, settings_, options_.noise);
  w.result.dynamic_detections = w.observed.dynamic;
  std::vector<Observation>& obs = w.observed.landmarks;
  w.consumed.assign(obs.size(), 0);
  w.node_of.assign(obs.size(), NodeId{});
  w.tentative_of.assign(obs.size(), 0);
  for (const Observation& o : obs) classes_sent_[frame.robot_id].insert(o.class_id);

  // 2. Motion prior: the odometry delta rotated into ENU by the previous
  // heading, or v_max·Δt since the last measured position.
  Eigen::Vector3d predicted = s.robot_p;
  const bool odom = frame.odom_T_body && s.last_odom_T_body;
  if (odom) {
    const Eigen::Isometry3d delta = s.last_odom_T_body->inverse() * *frame.odom_T_body;
    const Eigen::Vector3d step = s.heading_R_body * delta.translation();
    predicted += step;
    s.odom_since_fix_m += step.norm();
  }
  const double radius = MotionGateRadius(odom, s.odom_since_fix_m, th.v_max_mps, now - s.last_position_fix_s,
                                         options_.motion_gate_m);
  s.heading_R_body = w.observed.heading_R_body;
  if (frame.odom_T_body) s.last_odom_T_body = frame.odom_T_body;
  const Eigen::Vector3d previous_p = s.robot_p;
  const double dt = s.has_stamp ? now - s.last_stamp.seconds() : 0.0;
  s.robot_p = predicted;
  // The heading bias tracked so far corrects the frame before association,
  // which then measures only its change since the last frame.
  const double prior_bias = s.heading_bias.value();
  RotateFrame(prior_bias, obs, s.heading_R_body);
  bool bias_predicted = false;

  if (s.stg.Resolve(graph_)) s.wg_stale = true;
  if (s.wg_stale && !s.stg.empty()) OLTSM_RETURN_IF_ERROR(RefreshWorkingGraph(s));

  // 3. Associate against STG ∪ WG (active nodes) — or, while the session is
  // not tied to the map, against its own tentatives to follow its motion.
  const MotionPrior prior{predicted, radius};
  if (!s.stg.empty()) {
    std::vector<AssociationCandidate> cands;
    for (NodeId id : s.wg.nodes) {
      const Node* n = graph_.FindNode(id);
      auto it = s.wg.positions.find(id);
      if (!n || n->state != NodeState::kActive || it == s.wg.positions.end()) continue;
      cands.push_back(AssociationCandidate{id, n->class_id, it->second});
    }
    const AssociationResult ar = Associate(obs, cands, prior);
    if (ar.accepted) {
      s.robot_p = ar.robot_p;
      s.last_position_fix_s = now;
      s.odom_since_fix_m = 0.0;
      // The frame's heading error, measured against the map, updates the
      // tracked bias (eqs. B1–B5), and the frame's correction turns every observation
      // (and so the vectors this frame measures).
      if (options_.track_heading_bias) {
        s.heading_bias.Predict((s.robot_p - previous_p).norm(), dt);
        bias_predicted = true;
        double frame_correction = s.heading_bias.value();
        if (ar.yaw_measured) {
          const double white = options_.noise.heading_sigma_deg * kDegToRad;
          frame_correction = s.heading_bias.Update(prior_bias + ar.yaw_correction_rad, ar.yaw_variance_rad2,
                                                   white * white);
        }
        RotateFrame(frame_correction - prior_bias, obs, s.heading_R_body);
      } else {
        RotateFrame(ar.yaw_correction_rad, obs, s.heading_R_body);  // this frame only
      }
      for (auto [oi, id] : ar.pairs) {
        w.consumed[oi] = 1;
        w.node_of[oi] = id;
        w.associated = true;
        ObserveNode(id, obs[oi], frame, s, w);
        w.result.refined_nodes.push_back(id);
        if (s.stg.Touch(id, s.wg.positions[id])) s.wg_stale = true;
      }
    }
  } else if (!s.tentatives.items().empty()) {
    std::vector<AssociationCandidate> cands;
    for (const Tentative& t : s.tentatives.items()) {
      cands.push_back(AssociationCandidate{NodeId{t.id}, t.class_id, t.position()});
    }
    const AssociationResult ar = Associate(obs, cands, prior);
    if (ar.accepted) {
      s.robot_p = ar.robot_p;
      s.last_position_fix_s = now;
      s.odom_since_fix_m = 0.0;
      for (auto [oi, tid] : ar.pairs) {
        const int id = static_cast<int>(tid.value);
        s.tentatives.ObserveInto(id, obs[oi], obs[oi].heading_p + s.robot_p, frame.stamp, s.frames);
        w.tentative_of[oi] = id;
      }
    }
  }

  if (!bias_predicted && options_.track_heading_bias) {
    s.heading_bias.Predict((s.robot_p - previous_p).norm(), dt);
    RotateFrame(s.heading_bias.value() - prior_bias, obs, s.heading_R_body);
  }

  // Edge refinement between co-observed associated nodes; an unrelated pair
  // within r_max gains an edge while both have fewer than K.
  for (std::size_t a = 0; a < obs.size(); ++a) {
    if (!w.node_of[a].valid()) continue;
    for (std::size_t b = a + 1; b < obs.size(); ++b) {
      if (!w.node_of[b].valid()) continue;
      const NodeId na = w.node_of[a], nb = w.node_of[b];
      const Eigen::Vector3d d = obs[b].heading_p - obs[a].heading_p;
      const Eigen::Matrix3d cov = EdgeCovariance(obs[a].sensor_cov, obs[b].sensor_cov, d, options_.noise);
      if (const Edge* e = graph_.FindEdge(na, nb)) {
        Edge edge = *e;
        if (RefineEdge(edge, na, d, cov) == RefineOutcome::kRejected) {
          ++w.result.rejected_edge_observations;
        } else {
          w.result.refined_edges.emplace_back(edge.i, edge.j);
        }
        OLTSM_RETURN_IF_ERROR(graph_.SetEdge(edge));
        w.recorder.TouchEdge(na, nb);
      } else if (d.norm() <= th.edge_max_range_m && graph_.Degree(na) < static_cast<std::size_t>(th.knn) &&
                 graph_.Degree(nb) < static_cast<std::size_t>(th.knn)) {
        OLTSM_RETURN_IF_ERROR(AddEdgeBetween(na, nb, d, cov, w));
        s.wg_stale = true;
      }
    }
  }

  // Retired nodes seen again are restored (after restore_after sightings).
  if (w.associated) {
    for (std::size_t i = 0; i < obs.size(); ++i) {
      if (w.consumed[i]) continue;
      for (NodeId id : s.wg.nodes) {
        const Node* n = graph_.FindNode(id);
        auto it = s.wg.positions.find(id);
        if (!n || n->state != NodeState::kRetired || n->class_id != obs[i].class_id || it == s.wg.positions.end())
          continue;
        if ((obs[i].heading_p + s.robot_p - it->second).norm() > obs[i].gate_m) continue;
        w.consumed[i] = 1;
        if (++s.retired_hits[id] >= options_.restore_after) {
          RestoreNode(*graph_.MutableNode(id));
          s.retired_hits.erase(id);
          w.recorder.TouchNode(id);
          w.result.restored_nodes.push_back(id);
          w.node_of[i] = id;
          ObserveNode(id, obs[i], frame, s, w);
        }
        break;
      }
    }
  }

  // 4. Tentatives: every detection no node explains, with what it was seen with.
  for (std::size_t i = 0; i < obs.size(); ++i) {
    if (w.consumed[i] || w.tentative_of[i]) continue;
    w.tentative_of[i] = s.tentatives.Observe(obs[i], obs[i].heading_p + s.robot_p, frame.stamp, s.frames);
  }
  for (std::size_t i = 0; i < obs.size(); ++i) {
    if (!w.tentative_of[i]) continue;
    for (std::size_t j = 0; j < obs.size(); ++j) {
      if (i == j) continue;
      const Eigen::Vector3d d = obs[j].heading_p - obs[i].heading_p;
      const Eigen::Matrix3d cov = EdgeCovariance(obs[i].sensor_cov, obs[j].sensor_cov, d, options_.noise);
      if (w.node_of[j].valid()) {
        s.tentatives.CoObserve(w.tentative_of[i], w.node_of[j], d, cov);
      } else if (w.tentative_of[j] && i < j) {
        s.tentatives.CoObserveTentatives(w.tentative_of[i], w.tentative_of[j], d, cov);
      }
    }
  }
  s.tentatives.Expire(frame.stamp, options_.tentative_max_gap_s);
  // An untied session relocalizes before it promotes; asynchronously, at
  // every frame (an answer that came back is applied here, in the frame it
  // arrived in, right before the promotions it decides).
  if (s.stg.empty()) {
    if (RelocalizesAsync()) {
      OLTSM_RETURN_IF_ERROR(AsyncRelocalize(s, !s.tentatives.Ready(th, s.frames).empty(), w));
    } else if (s.frames_since_relocalization >= options_.relocalize_every) {
      OLTSM_RETURN_IF_ERROR(Relocalize(s, w));
    }
  }
  OLTSM_RETURN_IF_ERROR(Promote(s, w));
  if (s.wg_stale && !s.stg.empty()) OLTSM_RETURN_IF_ERROR(RefreshWorkingGraph(s));

  // 6. Loop closure: every N frames, and after promotions — at most once per
  //    loop_closure_min_interval_s of the session's time (while shedding,
  //    per loop_closure_shed_interval_s).
  if (w.promotions > 0) s.loop_check_owed = true;
  const double loop_interval_s =
      shedding_ ? std::max(options_.loop_closure_min_interval_s, options_.loop_closure_shed_interval_s)
                : options_.loop_closure_min_interval_s;
  const bool loop_due = (s.loop_check_owed || s.frames_since_loop_check >= th.loop_closure_every) &&
                        frame.stamp.seconds() - s.last_loop_check_s >= loop_interval_s;
  if (async_matcher_) {
    OLTSM_RETURN_IF_ERROR(AsyncLoopClosure(s, loop_due, w));
  } else if (loop_due) {
    s.loop_check_owed = false;
    s.last_loop_check_s = frame.stamp.seconds();
    OLTSM_RETURN_IF_ERROR(LoopClosure(s, w));
  }

  // 7. Change over time.
  ChangeDetection(s, w);

  // 5. Session state.
  FrameEvidence ev;
  ev.has_landmarks = !obs.empty();
  ev.associated = w.associated;
  ev.has_odometry = frame.odom_T_body.has_value();
  ev.stamp_s = now;
  const SessionState before = s.state;
  s.state = NextSessionState(s.state, !s.stg.empty(), ev, th, s.clock);
  if (s.state == SessionState::kLost && before != SessionState::kLost) {
    s.stg.Clear();
    s.wg = WorkingGraph{};
    s.tentatives.Clear();
    EndSession(s, w, /*judge_passes=*/false);
  }
  s.pose = PoseOf(s);
  s.last_seq = frame.seq;
  s.last_stamp = frame.stamp;
  s.has_stamp = true;

  MappingResult& r = w.result;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    if (w.node_of[i].valid()) r.associations.emplace_back(obs[i].detection_index, graph_.Resolve(w.node_of[i]));
  }
  std::sort(r.associations.begin(), r.associations.end());
  r.state = s.state;
  r.pose = s.pose;
  r.wg_size = s.wg.nodes.size();
  r.delta = w.recorder.Collect(graph_);
  if (matcher_ && !r.delta.empty()) matcher_->OnGraphChanged(graph_, r.delta);
  return std::move(w.result);
}

Status Mapper::ResumeSession(const std::string& robot_id, NodeId anchor, const Eigen::Vector3d& anchor_p_robot) {
  auto it = sessions_.find(robot_id);
  if (it == sessions_.end()) return NotFound("robot " + robot_id + " has no session");
  const NodeId a = graph_.Resolve(anchor);
  const Node* n = graph_.FindNode(a);
  if (!n) return NotFound("node " + std::to_string(anchor.value) + " not found");
  if (n->state != NodeState::kActive) return FailedPrecondition("anchor node is retired");
  Session& s = it->second;
  s.stg.Clear();
  s.tentatives.Clear();
  s.robot_p = anchor_p_robot;
  s.stg.Touch(a, Eigen::Vector3d::Zero());
  OLTSM_RETURN_IF_ERROR(RefreshWorkingGraph(s));
  s.state = SessionState::kTracking;
  s.clock = SessionClock{};
  s.clock.last_fix_s = s.last_stamp.seconds();
  s.last_position_fix_s = s.last_stamp.seconds();
  s.odom_since_fix_m = 0.0;
  s.pose = PoseOf(s);
  return Status::Ok();
}

Status Mapper::LoadFrom(Graph graph, const std::vector<RobotState>& robots) {
  ComponentLayouts layouts;
  OLTSM_RETURN_IF_ERROR(layouts.Rebuild(graph));
  graph_ = std::move(graph);
  layouts_ = std::move(layouts);
  sessions_.clear();
  queries_.clear();  // answers still in flight are dropped
  miss_session_.clear();
  for (const RobotState& r : robots) {
    Session s;
    s.robot_id = r.robot_id;
    s.boot_id = r.boot_id;
    s.last_seq = r.last_seq;
    s.serial = next_session_serial_++;
    s.state = SessionState::kLost;
    sessions_[r.robot_id] = std::move(s);
  }
  return Status::Ok();
}

}  // namespace oltsm::core
