#pragma once
// Per-component layouts with stable frames (DESIGN §1): each connected
// component has its own frame oltsm/<map>/c<component>, where the component
// is named by its oldest (smallest) node id and that node sits at the origin.
// A merge keeps the older component's frame; every published layout has a
// version.
//
// Positions are kept incrementally so a frame costs O(changes), never
// O(map): a new node is placed from the measured vector to a neighbour; a
// cross-component merge re-expresses the younger component in the older
// frame (O(younger)); Solve() re-runs the full weighted least squares of a
// component (core/layout.h SolveLayout, oldest node pinned) on demand, for
// exports and after loading. A version increases whenever positions already
// published move (solve, merge); adding a node keeps the others in place.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <vector>

#include "core/graph.h"
#include "core/ids.h"
#include "core/status.h"

namespace oltsm::core {

class ComponentLayouts {
 public:
  // Recomputes everything from `graph`: components by BFS, each solved with
  // its oldest node pinned. Versions restart at 1. Error if a solve fails.
  Status Rebuild(const Graph& graph);

  // Places a new node. With `component`, at `position` in that component's
  // frame; without, as a new component (origin, version 1).
  void AddNode(NodeId id, std::optional<ComponentId> component, const Eigen::Vector3d& position);
  // Forgets a node merged away into another of the same component.
  void RemoveNode(NodeId id);
  // Joins components a and b. `b_to_a` maps b's frame into a's: p_a = p_b +
  // b_to_a. The older (smaller id) frame is kept; returns the survivor.
  ComponentId Merge(ComponentId a, ComponentId b, const Eigen::Vector3d& b_to_a);
  // Re-solves component `c` by weighted least squares; bumps its version.
  Status Solve(const Graph& graph, ComponentId c);

  // The component of a live node; ComponentId{} if unknown.
  ComponentId ComponentOf(NodeId id) const;
  // The node's position in its component frame, if placed.
  std::optional<Eigen::Vector3d> Position(NodeId id) const;
  // The component's layout version; 0 if unknown.
  std::int64_t Version(ComponentId c) const;
  // Members of `c` (unordered); empty if unknown.
  const std::vector<NodeId>& Members(ComponentId c) const;
  std::vector<ComponentId> Components() const;
  std::size_t component_count() const { return components_.size(); }

 private:
  struct Component {
    std::vector<NodeId> members;
    std::int64_t version = 1;
  };
  std::unordered_map<NodeId, ComponentId> component_of_;
  std::unordered_map<NodeId, Eigen::Vector3d> position_;
  std::unordered_map<std::int64_t, Component> components_;
};

}  // namespace oltsm::core
