#include "api/result_json.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace oltsm::api {

using nlohmann::json;

namespace {

json Vec3(const Eigen::Vector3d& v) { return {{"x", v.x()}, {"y", v.y()}, {"z", v.z()}}; }

json Quat(const Eigen::Quaterniond& q) { return {{"x", q.x()}, {"y", q.y()}, {"z", q.z()}, {"w", q.w()}}; }

Eigen::Quaterniond YawQuat(double yaw_enu_rad) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw_enu_rad, Eigen::Vector3d::UnitZ()));
}

json Ids(const std::vector<core::NodeId>& ids) {
  json out = json::array();
  for (core::NodeId id : ids) out.push_back(id.value);
  return out;
}

const char* StateName(core::NodeState s) { return s == core::NodeState::kActive ? "active" : "retired"; }

}  // namespace

std::string ComponentFrameId(const std::string& map, core::ComponentId component) {
  return "oltsm/" + map + "/c" + std::to_string(component.value);
}

json RobotPoseToJson(const core::RobotPose& pose, const std::string& map) {
  return {
      {"header", {{"frame_id", ComponentFrameId(map, pose.component)}}},
      {"pose", {{"position", Vec3(pose.position)}, {"orientation", Quat(pose.enu_q_body)}}},
      {"layout_version", pose.layout_version},
      {"heading_deg", pose.heading_deg},
      {"anchor", {{"node", pose.anchor.value}, {"anchor_p_robot", Vec3(pose.anchor_p_robot)}}},
  };
}

json FrameOutcomeToJson(const FrameOutcome& o, const std::string& map) {
  json out = {{"robot_id", o.robot_id}, {"boot_id", o.boot_id}, {"seq", o.seq},
              {"duplicate", o.duplicate}, {"state", core::SessionStateName(o.state)}};
  if (o.revision >= 0) out["revision"] = o.revision;
  if (!o.result) return out;
  const core::MappingResult& r = *o.result;
  json assoc = json::array();
  for (auto [det, node] : r.associations) assoc.push_back({{"detection", det}, {"node", node.value}});
  out["associations"] = assoc;
  out["new_nodes"] = Ids(r.new_nodes);
  out["refined_nodes"] = Ids(r.refined_nodes);
  json merged = json::array();
  for (auto [from, into] : r.merged) merged.push_back({{"from", from.value}, {"into", into.value}});
  out["merged"] = merged;
  out["retired_nodes"] = Ids(r.retired_nodes);
  out["restored_nodes"] = Ids(r.restored_nodes);
  out["dynamic_detections"] = r.dynamic_detections;
  out["new_session"] = r.new_session;
  if (r.pose) out["pose"] = RobotPoseToJson(*r.pose, map);
  return out;
}

json LocalizationToJson(const core::LocalizationResult& r, const std::string& map, const core::Graph& graph) {
  json out = {{"status", core::LocalizationStatusName(r.status)}, {"score", r.score}};
  json pairs = json::array();
  for (const core::MatchedPair& p : r.pairs) {
    const core::Node* n = graph.FindNode(p.node);
    pairs.push_back({{"query_index", p.query_index},
                     {"node", p.node.value},
                     {"class", n ? n->class_id.value : -1},
                     {"residual_m", p.residual_m},
                     {"s_theta", p.s_theta},
                     {"similarity", p.similarity}});
  }
  out["pairs"] = pairs;
  out["counters"] = {{"postings_read", r.postings_read},
                     {"candidates_verified", r.candidates_verified},
                     {"hypotheses", r.hypotheses}};
  if (r.status != core::LocalizationStatus::kNotLocalized) {
    json cov = json::array();
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) cov.push_back(r.covariance(i, j));
    out["pose"] = {
        {"header", {{"frame_id", ComponentFrameId(map, r.component)}}},
        {"pose", {{"pose", {{"position", Vec3(r.position)}, {"orientation", Quat(YawQuat(r.yaw_enu_rad))}}},
                  {"covariance", cov}}},
    };
    out["yaw_correction_deg"] = r.yaw_correction_deg;
    out["anchor"] = {{"node", r.anchor.value}, {"anchor_p_robot", Vec3(r.anchor_p_robot)}};
  }
  json alts = json::array();
  for (const core::PlaceHypothesis& h : r.alternatives) {
    alts.push_back({{"frame_id", ComponentFrameId(map, h.component)},
                    {"anchor", h.anchor.value},
                    {"position", Vec3(h.position)},
                    {"anchor_p_robot", Vec3(h.anchor_p_robot)},
                    {"yaw_correction_deg", h.yaw_correction_deg},
                    {"score", h.score},
                    {"inliers", h.inliers}});
  }
  out["alternatives"] = alts;
  return out;
}

json NodeToJson(const core::Node& n, const core::MapSettings& settings, const core::Graph& graph) {
  const auto cls = static_cast<std::size_t>(n.class_id.value);
  json out = {
      {"id", n.id.value},
      {"class", cls < settings.landmark_classes.size() ? settings.landmark_classes[cls] : std::string("?")},
      {"state", StateName(n.state)},
      {"colour", n.colour},
      {"mean_score", n.mean_score},
      {"observations", n.observations},
      {"first_seen", {{"sec", n.first_seen.sec}, {"nanosec", n.first_seen.nanosec}, {"robot", n.first_robot}}},
      {"last_seen", {{"sec", n.last_seen.sec}, {"nanosec", n.last_seen.nanosec}, {"robot", n.last_robot}}},
      {"existence_belief", n.existence_belief},
      {"degree", graph.Degree(n.id)},
  };
  if (!n.extra_json.empty()) {
    json extra = json::parse(n.extra_json, nullptr, false);
    if (!extra.is_discarded()) out["extra"] = extra;
  }
  return out;
}

json EdgeToJson(const core::Edge& e) {
  json cov = json::array();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) cov.push_back(e.cov(i, j));
  return {{"i", e.i.value},
          {"j", e.j.value},
          {"d", Vec3(e.d)},
          {"dis_m", e.d.norm()},
          {"yaw_deg", core::CompassBearingDeg(e.d)},
          {"covariance", cov},
          {"n_obs", e.n_obs},
          {"rejected", e.rejected}};
}

json RobotViewToJson(const RobotView& r, const std::string& map, const core::Graph* graph,
                     const core::ComponentFrames* frames) {
  json out = {{"robot_id", r.robot_id},
              {"boot_id", r.boot_id},
              {"last_committed_seq", r.last_seq},
              {"last_seen", {{"sec", r.last_seen.sec}, {"nanosec", r.last_seen.nanosec}}},
              {"state", core::SessionStateName(r.state)}};
  if (!r.pose) return out;
  out["pose"] = RobotPoseToJson(*r.pose, map);
  if (graph && frames) {
    if (auto at = core::PlaceInFrames(*graph, *frames, r.pose->anchor)) {
      out["pose"]["header"]["frame_id"] = ComponentFrameId(map, at->component);
      out["pose"]["pose"]["position"] = Vec3(at->position + r.pose->anchor_p_robot);
      out["pose"]["layout_revision"] = frames->revision;
    }
  }
  return out;
}

}  // namespace oltsm::api
