#pragma once
// Hierarchical memory (DESIGN §4) of one robot session.
//   STG: the last 5 nodes the session associated or added, with their
//        positions in the session frame W (ENU axes; the robot's current
//        M_t is W shifted by the robot's position in W).
//   WG:  live active nodes within 3 hops of the STG, laid out by the local
//        weighted least squares anchored at the STG's current positions.
//        Refreshed when the STG changes.

#include <Eigen/Core>
#include <cstddef>
#include <deque>
#include <vector>

#include "core/graph.h"
#include "core/layout.h"

namespace oltsm::core {

inline constexpr std::size_t kShortTermSize = 5;
inline constexpr int kWorkingHops = 3;

struct StgEntry {
  NodeId node;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // in W
};

// The short-term graph: most recent first, at most kShortTermSize entries.
class ShortTermGraph {
 public:
  // Moves `node` to the front with `position` (in W), evicting the oldest
  // beyond the size. Returns true if the set of nodes changed.
  bool Touch(NodeId node, const Eigen::Vector3d& position);
  // Resolves merged-away ids (aliases) to their survivors, dropping unknown
  // ids and duplicates. Returns true if anything changed.
  bool Resolve(const Graph& graph);
  void Clear() { entries_.clear(); }
  bool empty() const { return entries_.empty(); }
  std::size_t size() const { return entries_.size(); }
  const std::deque<StgEntry>& entries() const { return entries_; }
  std::vector<NodeId> Nodes() const;
  std::vector<LayoutAnchor> Anchors() const;

 private:
  std::deque<StgEntry> entries_;
};

struct WorkingGraph {
  std::vector<NodeId> nodes;  // BFS order from the STG
  Positions positions;        // in W; nodes the layout could not place are absent
  std::size_t refreshes = 0;
};

// Lays out the nodes within `hops` of the STG anchored at the STG positions.
// `include_retired` adds retired nodes (for restoring them; they are never
// associated). Error only if the layout fails.
Result<WorkingGraph> BuildWorkingGraph(const Graph& graph, const ShortTermGraph& stg, int hops = kWorkingHops,
                                       bool include_retired = false);

}  // namespace oltsm::core
