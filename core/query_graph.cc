#include "core/query_graph.h"

#include <algorithm>
#include <set>

namespace oltsm::core {
namespace {

Status ValidateNodes(const std::vector<QueryNode>& nodes) {
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const std::string at = "/nodes/" + std::to_string(i);
    if (!nodes[i].class_id.valid()) return InvalidArgument("query node class is invalid", at + "/class");
    if (!nodes[i].position.allFinite()) {
      return InvalidArgument("query node position is not finite", at + "/position");
    }
  }
  return Status::Ok();
}

}  // namespace

Result<QueryGraph> QueryGraph::Build(std::vector<QueryNode> nodes, const EdgeRule& rule) {
  OLTSM_RETURN_IF_ERROR(ValidateNodes(nodes));
  std::vector<EdgeRulePoint> points;
  points.reserve(nodes.size());
  for (const QueryNode& n : nodes) points.push_back(EdgeRulePoint{n.position, true});
  std::vector<std::pair<int, int>> edges;
  for (const auto& [a, b] : ConnectByEdgeRule(points, rule)) {
    edges.emplace_back(static_cast<int>(a), static_cast<int>(b));
  }
  return FromEdges(std::move(nodes), edges);
}

Result<QueryGraph> QueryGraph::FromEdges(std::vector<QueryNode> nodes,
                                         const std::vector<std::pair<int, int>>& edges) {
  OLTSM_RETURN_IF_ERROR(ValidateNodes(nodes));
  QueryGraph g;
  const int n = static_cast<int>(nodes.size());
  g.nodes_ = std::move(nodes);
  g.adjacency_.assign(g.nodes_.size(), {});
  std::set<std::pair<int, int>> seen;
  for (std::size_t k = 0; k < edges.size(); ++k) {
    auto [a, b] = edges[k];
    if (a < 0 || b < 0 || a >= n || b >= n) {
      return InvalidArgument("query edge endpoint out of range", "/edges/" + std::to_string(k));
    }
    if (a == b) return InvalidArgument("query edge is a self-loop", "/edges/" + std::to_string(k));
    if (b < a) std::swap(a, b);
    if (!seen.insert({a, b}).second) continue;
    g.edges_.push_back(QueryEdge{a, b, g.Vector(a, b)});
    g.adjacency_[static_cast<std::size_t>(a)].push_back(b);
    g.adjacency_[static_cast<std::size_t>(b)].push_back(a);
  }
  for (auto& adj : g.adjacency_) std::sort(adj.begin(), adj.end());
  return g;
}

Eigen::Vector3d QueryGraph::Vector(int a, int b) const {
  return nodes_[static_cast<std::size_t>(b)].position - nodes_[static_cast<std::size_t>(a)].position;
}

}  // namespace oltsm::core
