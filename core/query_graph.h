#pragma once
// The localization query (DESIGN §5): a local graph of objects — the robot's
// recent frames or its STG — with class, colour and relative vectors, built
// with the same frames and the same edge rule as mapping.
//
// Positions are in the query's heading-aligned frame M_q (ENU axes, origin at
// the robot at query time). When the heading is withheld
// (LocalizeOptions::heading_known = false) the frame's yaw is arbitrary.

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "core/edge_rule.h"
#include "core/ids.h"
#include "core/status.h"

namespace oltsm::core {

struct QueryNode {
  ClassId class_id;
  std::string colour;  // "" = unknown (compatible with any)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // in M_q, metres
  // The map node this object already is, when the query is a session's STG
  // (loop closure); NodeId{} otherwise. Never used for matching.
  NodeId source;
};

struct QueryEdge {
  int a = 0;  // indices into nodes, a < b
  int b = 0;
  Eigen::Vector3d d = Eigen::Vector3d::Zero();  // p_b − p_a in M_q
};

// Immutable after construction.
class QueryGraph {
 public:
  QueryGraph() = default;

  // A query whose edges follow the edge rule over the nodes' positions.
  // InvalidArgument (field "/nodes/<i>/...") for an invalid class or a
  // non-finite position.
  static Result<QueryGraph> Build(std::vector<QueryNode> nodes, const EdgeRule& rule = {});
  // A query with explicit edges (e.g. an STG whose edges come from the map):
  // each pair (a, b) gets d = p_b − p_a. InvalidArgument for an index out of
  // range, a self-loop, or the node errors of Build. Duplicates are dropped.
  static Result<QueryGraph> FromEdges(std::vector<QueryNode> nodes,
                                      const std::vector<std::pair<int, int>>& edges);

  const std::vector<QueryNode>& nodes() const { return nodes_; }
  const std::vector<QueryEdge>& edges() const { return edges_; }
  std::size_t size() const { return nodes_.size(); }
  // Neighbour indices of node i, ascending.
  const std::vector<int>& Neighbours(int i) const { return adjacency_[static_cast<std::size_t>(i)]; }
  // p_b − p_a for any two nodes (adjacent or not).
  Eigen::Vector3d Vector(int a, int b) const;

 private:
  std::vector<QueryNode> nodes_;
  std::vector<QueryEdge> edges_;
  std::vector<std::vector<int>> adjacency_;
};

}  // namespace oltsm::core
