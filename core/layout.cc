#include "core/layout.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <deque>
#include <unordered_set>

namespace oltsm::core {

std::vector<NodeId> NodesWithinHops(const Graph& graph, const std::vector<NodeId>& seeds, int hops,
                                    bool include_retired) {
  std::vector<NodeId> out;
  std::unordered_map<NodeId, int> depth;
  std::deque<NodeId> queue;
  auto usable = [&](NodeId id) {
    const Node* n = graph.FindNode(id);
    return n && (include_retired || n->state == NodeState::kActive);
  };
  for (NodeId s : seeds) {
    s = graph.Resolve(s);
    if (!usable(s) || depth.count(s)) continue;
    depth[s] = 0;
    queue.push_back(s);
    out.push_back(s);
  }
  while (!queue.empty()) {
    const NodeId n = queue.front();
    queue.pop_front();
    const int d = depth[n];
    if (d >= hops) continue;
    for (NodeId k : graph.Neighbours(n)) {
      if (depth.count(k) || !usable(k)) continue;
      depth[k] = d + 1;
      queue.push_back(k);
      out.push_back(k);
    }
  }
  return out;
}

Result<Positions> SolveLayout(const Graph& graph, const std::vector<NodeId>& nodes,
                              const std::vector<LayoutAnchor>& anchors) {
  // Node set, aliases resolved.
  std::unordered_map<NodeId, int> index;
  std::vector<NodeId> order;
  auto add = [&](NodeId id) {
    id = graph.Resolve(id);
    if (!id.valid() || index.count(id)) return;
    index[id] = static_cast<int>(order.size());
    order.push_back(id);
  };
  for (NodeId n : nodes) add(n);
  std::unordered_map<NodeId, Eigen::Vector3d> fixed;
  for (const LayoutAnchor& a : anchors) {
    const NodeId r = graph.Resolve(a.node);
    if (!r.valid()) return InvalidArgument("layout anchor " + std::to_string(a.node.value) + " is unknown");
    add(r);
    fixed[r] = a.position;
  }
  if (order.empty()) return Positions{};
  if (fixed.empty()) {
    const NodeId oldest = *std::min_element(order.begin(), order.end());
    fixed[oldest] = Eigen::Vector3d::Zero();
  }

  // Keep only nodes connected to an anchor through edges inside the set.
  std::unordered_set<NodeId> reached;
  std::deque<NodeId> queue;
  for (const auto& [id, _] : fixed) {
    reached.insert(id);
    queue.push_back(id);
  }
  while (!queue.empty()) {
    const NodeId n = queue.front();
    queue.pop_front();
    for (NodeId k : graph.Neighbours(n)) {
      if (index.count(k) && reached.insert(k).second) queue.push_back(k);
    }
  }

  // Unknowns: the free (non-anchor) reached nodes, 3 coordinates each.
  std::unordered_map<NodeId, int> var;
  std::vector<NodeId> free_nodes;
  for (NodeId id : order) {
    if (reached.count(id) && !fixed.count(id)) {
      var[id] = static_cast<int>(free_nodes.size());
      free_nodes.push_back(id);
    }
  }
  Positions out;
  for (const auto& [id, p] : fixed) out[id] = p;
  if (free_nodes.empty()) return out;

  // Normal equations H x = b with H = Σ Aᵀ W A, W = Σ_ij⁻¹, for each edge
  // residual r = x_j − x_i − d_ij.
  const int n = static_cast<int>(free_nodes.size()) * 3;
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  auto add_block = [&](int r, int c, const Eigen::Matrix3d& m) {
    for (int u = 0; u < 3; ++u)
      for (int v = 0; v < 3; ++v) triplets.emplace_back(3 * r + u, 3 * c + v, m(u, v));
  };
  std::unordered_set<const Edge*> done;
  for (NodeId id : order) {
    if (!reached.count(id)) continue;
    for (NodeId k : graph.Neighbours(id)) {
      if (!reached.count(k) || !(id < k)) continue;  // each edge once
      const Edge* e = graph.FindEdge(id, k);
      const Eigen::Vector3d d = OrientedVector(*e, id);  // x_k − x_id = d
      Eigen::Matrix3d cov = e->cov;
      if (!(cov.determinant() > 1e-18)) cov = Eigen::Matrix3d::Identity() * 1e-4;
      const Eigen::Matrix3d W = cov.inverse();
      const bool fi = fixed.count(id) > 0, fk = fixed.count(k) > 0;
      if (fi && fk) continue;
      if (!fi && !fk) {
        const int a = var[id], c = var[k];
        add_block(a, a, W);
        add_block(c, c, W);
        add_block(a, c, -W);
        add_block(c, a, -W);
        b.segment<3>(3 * a) -= W * d;
        b.segment<3>(3 * c) += W * d;
      } else if (fi) {  // x_k = x_id + d
        const int c = var[k];
        add_block(c, c, W);
        b.segment<3>(3 * c) += W * (fixed[id] + d);
      } else {  // x_id = x_k − d
        const int a = var[id];
        add_block(a, a, W);
        b.segment<3>(3 * a) += W * (fixed[k] - d);
      }
    }
  }
  Eigen::SparseMatrix<double> H(n, n);
  H.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(H);
  if (solver.info() != Eigen::Success) return Internal("layout normal equations are singular");
  const Eigen::VectorXd x = solver.solve(b);
  if (solver.info() != Eigen::Success) return Internal("layout solve failed");
  for (NodeId id : free_nodes) out[id] = x.segment<3>(3 * var[id]);
  return out;
}

}  // namespace oltsm::core
