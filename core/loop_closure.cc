#include "core/loop_closure.h"

#include <algorithm>
#include <deque>
#include <functional>
#include <limits>
#include <optional>
#include <queue>
#include <unordered_map>

namespace oltsm::core {

bool WithinHops(const Graph& graph, NodeId a, NodeId b, int hops) {
  a = graph.Resolve(a);
  b = graph.Resolve(b);
  if (a == b) return true;
  std::unordered_map<NodeId, int> depth{{a, 0}};
  std::deque<NodeId> queue{a};
  while (!queue.empty()) {
    const NodeId n = queue.front();
    queue.pop_front();
    const int d = depth[n];
    if (d >= hops) continue;
    for (NodeId k : graph.Neighbours(n)) {
      if (k == b) return true;
      if (depth.emplace(k, d + 1).second) queue.push_back(k);
    }
  }
  return false;
}

std::optional<double> PathLengthWithin(const Graph& graph, NodeId a, NodeId b, double max_m, int max_nodes) {
  a = graph.Resolve(a);
  b = graph.Resolve(b);
  if (a == b) return 0.0;
  std::unordered_map<NodeId, double> dist{{a, 0.0}};
  using Item = std::pair<double, NodeId>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  open.emplace(0.0, a);
  int settled = 0;
  while (!open.empty()) {
    const auto [d, n] = open.top();
    open.pop();
    if (d > dist[n]) continue;  // a stale entry
    if (d > max_m || settled++ >= max_nodes) return std::nullopt;
    if (n == b) return d;
    graph.ForEachNeighbour(n, [&](NodeId k, const Eigen::Vector3d& v) {
      const double nd = d + v.norm();
      auto [it, inserted] = dist.emplace(k, nd);
      if (inserted || nd < it->second) {
        it->second = nd;
        open.emplace(nd, k);
      }
    });
  }
  return std::nullopt;
}

bool PlausibleDrift(const Graph& graph, NodeId a, NodeId b, double d_m, double min_m, double per_metre) {
  if (d_m <= min_m) return true;
  // d ≤ per_metre · L  ⇔  L ≥ d / per_metre: implausible only if a shorter path exists.
  constexpr int kMaxSettled = 20000;
  const std::optional<double> path = PathLengthWithin(graph, a, b, d_m / per_metre, kMaxSettled);
  return !path || *path * per_metre >= d_m;
}

namespace {

Status FuseInto(Graph& graph, ComponentLayouts& layouts, NodeId survivor, NodeId merged, DeltaRecorder& recorder) {
  for (NodeId k : graph.Neighbours(merged)) recorder.RemovedEdge(merged, k);
  const std::vector<NodeId> moved = graph.Neighbours(merged);
  OLTSM_RETURN_IF_ERROR(graph.MergeNodes(survivor, merged));
  for (NodeId k : moved) recorder.TouchEdge(survivor, k);
  recorder.TouchNode(survivor);
  recorder.Alias(merged, survivor);
  layouts.RemoveNode(merged);
  return Status::Ok();
}

}  // namespace

Result<std::vector<std::pair<NodeId, NodeId>>> FuseOverlappingDuplicates(
    Graph& graph, ComponentLayouts& layouts, const std::vector<NodeId>& nodes,
    const std::unordered_map<NodeId, Eigen::Vector3d>& positions, double radius_m, DeltaRecorder& recorder) {
  std::vector<std::pair<NodeId, NodeId>> out;
  std::vector<NodeId> live;
  for (NodeId n : nodes) {
    const Node* node = graph.FindNode(n);
    if (node && node->state == NodeState::kActive && positions.count(n)) live.push_back(n);
  }
  std::sort(live.begin(), live.end());
  for (std::size_t a = 0; a < live.size(); ++a) {
    for (std::size_t b = a + 1; b < live.size(); ++b) {
      const NodeId na = graph.Resolve(live[a]), nb = graph.Resolve(live[b]);
      if (!na.valid() || !nb.valid() || na == nb) continue;
      const Node* pa = graph.FindNode(na);
      const Node* pb = graph.FindNode(nb);
      if (pa->class_id != pb->class_id || graph.FindEdge(na, nb)) continue;
      if ((positions.at(live[a]) - positions.at(live[b])).norm() > radius_m) continue;
      const NodeId survivor = std::min(na, nb), merged = std::max(na, nb);
      OLTSM_RETURN_IF_ERROR(FuseInto(graph, layouts, survivor, merged, recorder));
      out.emplace_back(merged, survivor);
    }
  }
  return out;
}

PlaceMatch FrameMatch(const Graph& graph, const ComponentLayouts& layouts, const PlaceQuery& query, PlaceMatch match) {
  const NodeId anchor = graph.Resolve(match.anchor);
  const std::optional<Eigen::Vector3d> p = anchor.valid() ? layouts.Position(anchor) : std::nullopt;
  if (!p) {
    match.outcome = PlaceOutcome::kNotLocalized;
    return match;
  }
  match.anchor = anchor;
  match.component = layouts.ComponentOf(anchor);
  match.q_to_component = *p + match.anchor_p_robot - query.robot_p;
  return match;
}

MergeEvidence MergeAgreement(const Graph& graph, const ComponentLayouts& layouts, ComponentId target,
                             const Eigen::Vector3d& q_to_target,
                             const std::unordered_map<NodeId, Eigen::Vector3d>& wg_positions, double radius_m) {
  MergeEvidence out;
  // The posed WG nodes and their bounding box (plane), grown by the radius:
  // only target nodes inside it can count.
  struct Posed {
    ClassId class_id;
    Eigen::Vector2d p;
  };
  std::vector<Posed> posed;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto& [n, p] : wg_positions) {
    const Node* node = graph.FindNode(n);
    if (!node || node->state != NodeState::kActive || layouts.ComponentOf(n) == target) continue;
    const Eigen::Vector2d q = (p + q_to_target).head<2>();
    posed.push_back({node->class_id, q});
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  if (posed.empty()) return out;
  lo.array() -= radius_m;
  hi.array() += radius_m;
  std::vector<Posed> nearby;
  for (NodeId t : layouts.Members(target)) {
    const Node* node = graph.FindNode(t);
    const std::optional<Eigen::Vector3d> p = layouts.Position(t);
    if (!node || node->state != NodeState::kActive || !p) continue;
    const Eigen::Vector2d q = p->head<2>();
    if ((q.array() >= lo.array()).all() && (q.array() <= hi.array()).all()) nearby.push_back({node->class_id, q});
  }
  for (const Posed& a : posed) {
    bool any = false, same = false;
    for (const Posed& b : nearby) {
      if ((b.p - a.p).norm() > radius_m) continue;
      any = true;
      same = same || b.class_id == a.class_id;
    }
    if (same) ++out.support;
    else if (any) ++out.contradictions;
    else ++out.unmapped;
  }
  return out;
}

Result<LoopClosureOutcome> ApplyLoopClosure(Graph& graph, ComponentLayouts& layouts, const PlaceQuery& query,
                                            const PlaceMatch& match, DeltaRecorder& recorder, int min_hops) {
  LoopClosureOutcome out;
  if (match.outcome != PlaceOutcome::kLocalized) return out;
  // Pairs of (source node, matched node), both live, same class, distinct.
  std::vector<std::pair<NodeId, NodeId>> pairs;
  for (auto [qi, m] : match.pairs) {
    if (qi >= query.items.size()) return InvalidArgument("match pair names an unknown query item");
    const NodeId s = graph.Resolve(query.items[qi].source);
    m = graph.Resolve(m);
    const Node* ns = graph.FindNode(s);
    const Node* nm = graph.FindNode(m);
    if (!ns || !nm || s == m || ns->class_id != nm->class_id) continue;
    pairs.emplace_back(s, m);
  }
  if (pairs.empty()) return out;

  // Cross-component: join the layouts first (p_m − p_s = 0 for one object).
  for (auto [s, m] : pairs) {
    const ComponentId cs = layouts.ComponentOf(s), cm = layouts.ComponentOf(m);
    if (cs == cm) continue;
    const auto ps = layouts.Position(s), pm = layouts.Position(m);
    if (!ps || !pm) continue;
    // Offset from all pairs between these two components: mean of p_m − p_s.
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (auto [s2, m2] : pairs) {
      if (layouts.ComponentOf(s2) != cs || layouts.ComponentOf(m2) != cm) continue;
      sum += *layouts.Position(m2) - *layouts.Position(s2);
      ++n;
    }
    layouts.Merge(cm, cs, sum / n);  // p_cm = p_cs + offset
    out.components_merged = true;
  }

  for (auto [s, m] : pairs) {
    s = graph.Resolve(s);
    m = graph.Resolve(m);
    if (!s.valid() || !m.valid() || s == m) continue;
    // Same component and close in hops: the graph already relates them.
    if (!out.components_merged && WithinHops(graph, s, m, min_hops)) continue;
    const NodeId survivor = std::min(s, m), merged = std::max(s, m);
    OLTSM_RETURN_IF_ERROR(FuseInto(graph, layouts, survivor, merged, recorder));
    out.merged.emplace_back(merged, survivor);
  }
  return out;
}

}  // namespace oltsm::core
