#pragma once
// What a batch of mapping changed in the long-term graph: the rows storage
// writes in the same transaction as the robots' (boot_id, seq). Values are the
// final state after the change (upserts), so applying a delta is idempotent.

#include <utility>
#include <vector>

#include "core/graph.h"
#include "core/ids.h"

namespace oltsm::core {

struct GraphDelta {
  std::vector<Node> upserted_nodes;
  std::vector<Edge> upserted_edges;
  std::vector<std::pair<NodeId, NodeId>> removed_edges;  // (i, j), i < j
  std::vector<std::pair<NodeId, NodeId>> aliases;        // (merged-away, survivor)

  bool empty() const {
    return upserted_nodes.empty() && upserted_edges.empty() && removed_edges.empty() && aliases.empty();
  }
};

// Records which nodes and edges changed; Collect() reads their final values
// from the graph (a node touched many times is written once).
class DeltaRecorder {
 public:
  void TouchNode(NodeId id) { nodes_.push_back(id); }
  void TouchEdge(NodeId a, NodeId b) { edges_.emplace_back(a, b); }
  void RemovedEdge(NodeId a, NodeId b) { removed_.emplace_back(a, b); }
  void Alias(NodeId merged, NodeId survivor) { aliases_.emplace_back(merged, survivor); }
  bool empty() const { return nodes_.empty() && edges_.empty() && removed_.empty() && aliases_.empty(); }
  void Clear() { *this = DeltaRecorder(); }
  // The delta as the graph now stands: live touched nodes and edges, removed
  // edges that are still absent, aliases in order.
  GraphDelta Collect(const Graph& graph) const;

 private:
  std::vector<NodeId> nodes_;
  std::vector<std::pair<NodeId, NodeId>> edges_;
  std::vector<std::pair<NodeId, NodeId>> removed_;
  std::vector<std::pair<NodeId, NodeId>> aliases_;
};

}  // namespace oltsm::core
