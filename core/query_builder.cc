#include "core/query_builder.h"

#include "core/layout.h"
#include "core/mapper.h"

namespace oltsm::core {

Result<FrameWindowQuery> BuildQueryFromFrames(const std::vector<Frame>& frames, const MapSettings& settings) {
  if (frames.empty()) return InvalidArgument("at least one frame is required", "/frames");
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const std::string at = "/frames/" + std::to_string(i);
    if (frames[i].robot_id != frames[0].robot_id) return InvalidArgument("all frames must be of one robot", at + "/robot_id");
    if (frames[i].boot_id != frames[0].boot_id) return InvalidArgument("all frames must be of one boot", at + "/boot_id");
    if (frames[i].seq <= frames[i - 1].seq) return InvalidArgument("seq must increase", at + "/seq");
  }
  // The local map promotes what the window saw often enough; a short window
  // keeps every object seen at least twice.
  MapSettings local = settings;
  local.thresholds.promote_frames = std::min(local.thresholds.promote_frames, 2);
  local.thresholds.promote_span_s = 0.0;
  local.name = "query";
  auto mapper = Mapper::Create(local);
  if (!mapper.ok()) return mapper.status();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    auto r = (*mapper)->ProcessFrame(frames[i]);
    if (!r.ok()) return r.status().WithFieldPrefix("/frames/" + std::to_string(i));
  }
  const Graph& g = (*mapper)->graph();
  std::optional<SessionInfo> session = (*mapper)->FindSession(frames.back().robot_id);
  if (g.node_count() < 2) return FailedPrecondition("the frames produced fewer than 2 objects to match");

  // The component that holds the robot: its pose anchor when tracking, else
  // the largest component.
  NodeId seed;
  if (session && session->pose) seed = session->pose->anchor;
  std::vector<NodeId> ids = g.NodeIds();
  if (!seed.valid()) {
    std::size_t best = 0;
    for (NodeId id : ids) {
      const std::size_t size = NodesWithinHops(g, {id}, 1 << 20).size();
      if (size > best) {
        best = size;
        seed = id;
      }
    }
  }
  const std::vector<NodeId> component = NodesWithinHops(g, {seed}, 1 << 20);
  auto layout = SolveLayout(g, component, {LayoutAnchor{seed, Eigen::Vector3d::Zero()}});
  if (!layout.ok()) return layout.status();
  // Robot position in the same frame: anchor + anchor_p_robot when tracking,
  // else the centroid (an honest "somewhere among what it saw").
  Eigen::Vector3d robot = Eigen::Vector3d::Zero();
  if (session && session->pose && layout->count(session->pose->anchor)) {
    robot = layout->at(session->pose->anchor) + session->pose->anchor_p_robot;
  } else {
    for (const auto& [_, p] : *layout) robot += p;
    robot /= static_cast<double>(layout->size());
  }
  std::vector<QueryNode> nodes;
  std::vector<NodeId> order;
  for (NodeId id : component) {
    if (!layout->count(id)) continue;
    const Node* n = g.FindNode(id);
    QueryNode q;
    q.class_id = n->class_id;
    q.colour = n->colour;
    q.position = layout->at(id) - robot;
    nodes.push_back(q);
    order.push_back(id);
  }
  std::vector<std::pair<int, int>> edges;
  for (std::size_t a = 0; a < order.size(); ++a) {
    for (std::size_t b = a + 1; b < order.size(); ++b) {
      if (g.FindEdge(order[a], order[b])) edges.emplace_back(static_cast<int>(a), static_cast<int>(b));
    }
  }
  auto query = QueryGraph::FromEdges(std::move(nodes), edges);
  if (!query.ok()) return query.status();
  FrameWindowQuery out;
  out.query = std::move(*query);
  out.heading_deg = frames.back().attitude.compass_heading_deg.value_or(
      session && session->pose ? session->pose->heading_deg : 0.0);
  out.frames_used = frames.size();
  return out;
}

}  // namespace oltsm::core
