#pragma once
// Layout (DESIGN §1): positions are derived, never the truth. For a set of
// nodes, the weighted least-squares solution of x_j − x_i = d_ij:
//
//   min_x  Σ_(i,j)∈E  (x_j − x_i − d_ij)ᵀ Σ_ij⁻¹ (x_j − x_i − d_ij)
//
// with anchor nodes held at given positions (a component's oldest node at the
// origin for a component layout; the STG's current positions for a local one).
// Solved per axis-block with Eigen's sparse Cholesky (SimplicialLDLT) on the
// normal equations; edges leaving the node set are ignored.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <vector>

#include "core/graph.h"
#include "core/ids.h"
#include "core/status.h"

namespace oltsm::core {

struct LayoutAnchor {
  NodeId node;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

using Positions = std::unordered_map<NodeId, Eigen::Vector3d>;

// Positions of `nodes` (aliases resolved, unknown ids skipped) from the edges
// among them. Anchors outside `nodes` are added to the set. With no anchors,
// the smallest id is pinned at the origin. Nodes with no path to an anchor
// through edges inside the set are left out of the result.
// InvalidArgument if an anchor is unknown.
Result<Positions> SolveLayout(const Graph& graph, const std::vector<NodeId>& nodes,
                              const std::vector<LayoutAnchor>& anchors);

// Live nodes within `hops` edges of any seed (seeds included), BFS order.
// `include_retired` = false skips retired nodes (they neither join the set
// nor carry the search through them).
std::vector<NodeId> NodesWithinHops(const Graph& graph, const std::vector<NodeId>& seeds, int hops,
                                    bool include_retired = false);

// The component frames of one graph revision (DESIGN §1): every live node in
// the frame of its connected component (through any edge, retired nodes
// included), each component named by and pinned at its smallest id, solved
// by SolveLayout. What the export shows and what localization answers are
// placed in; the server solves it in the background and publishes it
// (api/layout_publisher.h), so no query solves a component.
struct ComponentFrames {
  std::int64_t revision = 0;  // the graph revision it was solved from
  Positions positions;
  std::unordered_map<NodeId, ComponentId> component;
  std::size_t component_count = 0;

  ComponentId ComponentOf(NodeId id) const {
    auto it = component.find(id);
    return it == component.end() ? ComponentId{} : it->second;
  }
};

// Where `node` (alias resolved) sits in `frames`: its own position if they
// hold it; else, for a node newer than them, through its edges to nodes they
// hold (the mean of p_k + d_k→node over those in the frame most of them are
// in). Nullopt when neither: a node with no placed neighbour.
struct FramePlacement {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  ComponentId component;
};
std::optional<FramePlacement> PlaceInFrames(const Graph& graph, const ComponentFrames& frames, NodeId node);

// Solves every component of `graph`. Deterministic for a given graph; a
// component's node left out by the solver sits at its origin. Errors from the
// solver pass through.
Result<ComponentFrames> SolveComponentFrames(const Graph& graph, std::int64_t revision = 0);

}  // namespace oltsm::core
