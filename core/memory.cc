#include "core/memory.h"

#include <algorithm>
#include <unordered_set>

namespace oltsm::core {

bool ShortTermGraph::Touch(NodeId node, const Eigen::Vector3d& position) {
  auto it = std::find_if(entries_.begin(), entries_.end(), [&](const StgEntry& e) { return e.node == node; });
  const bool present = it != entries_.end();
  if (present) entries_.erase(it);
  entries_.push_front(StgEntry{node, position});
  bool evicted = false;
  while (entries_.size() > kShortTermSize) {
    entries_.pop_back();
    evicted = true;
  }
  return !present || evicted;
}

bool ShortTermGraph::Resolve(const Graph& graph) {
  bool changed = false;
  std::deque<StgEntry> out;
  std::unordered_set<NodeId> seen;
  for (StgEntry e : entries_) {
    const NodeId r = graph.Resolve(e.node);
    if (r != e.node) changed = true;
    const Node* n = graph.FindNode(r);
    if (!n || n->state != NodeState::kActive || !seen.insert(r).second) {
      changed = true;
      continue;
    }
    e.node = r;
    out.push_back(e);
  }
  entries_ = std::move(out);
  return changed;
}

std::vector<NodeId> ShortTermGraph::Nodes() const {
  std::vector<NodeId> out;
  for (const StgEntry& e : entries_) out.push_back(e.node);
  return out;
}

std::vector<LayoutAnchor> ShortTermGraph::Anchors() const {
  std::vector<LayoutAnchor> out;
  for (const StgEntry& e : entries_) out.push_back(LayoutAnchor{e.node, e.position});
  return out;
}

Result<WorkingGraph> BuildWorkingGraph(const Graph& graph, const ShortTermGraph& stg, int hops,
                                       bool include_retired) {
  WorkingGraph wg;
  if (stg.empty()) return wg;
  wg.nodes = NodesWithinHops(graph, stg.Nodes(), hops, include_retired);
  Result<Positions> layout = SolveLayout(graph, wg.nodes, stg.Anchors());
  if (!layout.ok()) return layout.status();
  wg.positions = std::move(layout).value();
  return wg;
}

}  // namespace oltsm::core
