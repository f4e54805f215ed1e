#include "core/graph_delta.h"

#include <algorithm>
#include <set>

namespace oltsm::core {

GraphDelta DeltaRecorder::Collect(const Graph& graph) const {
  GraphDelta out;
  std::set<NodeId> nodes;
  for (NodeId id : nodes_) {
    const NodeId r = graph.Resolve(id);
    if (r.valid()) nodes.insert(r);
  }
  for (NodeId id : nodes) out.upserted_nodes.push_back(*graph.FindNode(id));
  std::set<std::pair<NodeId, NodeId>> edges, removed;
  for (auto [a, b] : removed_) removed.insert(std::minmax(a, b));
  for (auto [a, b] : edges_) {
    a = graph.Resolve(a);
    b = graph.Resolve(b);
    if (const Edge* e = graph.FindEdge(a, b)) edges.insert({e->i, e->j});
  }
  for (auto [i, j] : edges) out.upserted_edges.push_back(*graph.FindEdge(i, j));
  for (auto [i, j] : removed) {
    if (!graph.FindEdge(i, j) || graph.IsAlias(i) || graph.IsAlias(j)) out.removed_edges.emplace_back(i, j);
  }
  out.aliases = aliases_;
  return out;
}

}  // namespace oltsm::core
