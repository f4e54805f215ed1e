#include "core/layout.h"

#include <Eigen/Dense>
#include <Eigen/OrderingMethods>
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
  // Node set, aliases resolved; local index = position in `order`.
  std::unordered_map<NodeId, int> index;
  index.reserve(2 * (nodes.size() + anchors.size()));
  std::vector<NodeId> order;
  order.reserve(nodes.size() + anchors.size());
  auto add = [&](NodeId id) {
    id = graph.Resolve(id);
    if (!id.valid()) return -1;
    auto [it, inserted] = index.emplace(id, static_cast<int>(order.size()));
    if (inserted) order.push_back(id);
    return it->second;
  };
  for (NodeId n : nodes) add(n);
  std::vector<char> is_fixed;
  std::vector<Eigen::Vector3d> fixed_at;
  auto fix = [&](int a, const Eigen::Vector3d& p) {
    if (is_fixed.size() < order.size()) {
      is_fixed.resize(order.size(), 0);
      fixed_at.resize(order.size(), Eigen::Vector3d::Zero());
    }
    is_fixed[static_cast<std::size_t>(a)] = 1;
    fixed_at[static_cast<std::size_t>(a)] = p;
  };
  bool any_fixed = false;
  for (const LayoutAnchor& a : anchors) {
    const NodeId r = graph.Resolve(a.node);
    if (!r.valid()) return InvalidArgument("layout anchor " + std::to_string(a.node.value) + " is unknown");
    fix(add(r), a.position);
    any_fixed = true;
  }
  if (order.empty()) return Positions{};
  is_fixed.resize(order.size(), 0);
  fixed_at.resize(order.size(), Eigen::Vector3d::Zero());
  if (!any_fixed) {
    const auto oldest = std::min_element(order.begin(), order.end()) - order.begin();
    fix(static_cast<int>(oldest), Eigen::Vector3d::Zero());
  }
  const auto local = [&](NodeId id) {
    auto it = index.find(id);
    return it == index.end() ? -1 : it->second;
  };

  // Keep only nodes connected to an anchor through edges inside the set;
  // collect those edges once each (the endpoint with the smaller id owns it).
  const std::size_t m = order.size();
  std::vector<char> reached(m, 0);
  std::vector<int> queue;
  queue.reserve(m);
  for (std::size_t a = 0; a < m; ++a) {
    if (is_fixed[a]) {
      reached[a] = 1;
      queue.push_back(static_cast<int>(a));
    }
  }
  struct LocalEdge {
    int a, c;  // x_c − x_a = d
    const Edge* edge;
  };
  std::vector<LocalEdge> edges;
  for (std::size_t q = 0; q < queue.size(); ++q) {
    const int a = queue[q];
    const NodeId id = order[static_cast<std::size_t>(a)];
    graph.ForEachIncidentEdge(id, [&](const Edge& e) {
      const NodeId other = e.i == id ? e.j : e.i;
      const int c = local(other);
      if (c < 0) return;
      if (id < other) edges.push_back(LocalEdge{a, c, &e});
      if (!reached[static_cast<std::size_t>(c)]) {
        reached[static_cast<std::size_t>(c)] = 1;
        queue.push_back(c);
      }
    });
  }

  // Unknowns: the free (non-anchor) reached nodes, 3 coordinates each, in a
  // fill-reducing order computed on the node graph (AMD on m nodes, not on
  // the 3m scalar unknowns), so the factorization needs no ordering of its own.
  std::vector<int> free_nodes;  // local indices
  std::vector<int> var(m, -1);
  for (std::size_t a = 0; a < m; ++a) {
    if (reached[a] && !is_fixed[a]) {
      var[a] = static_cast<int>(free_nodes.size());
      free_nodes.push_back(static_cast<int>(a));
    }
  }
  Positions out;
  out.reserve(queue.size());
  for (std::size_t a = 0; a < m; ++a)
    if (is_fixed[a]) out[order[a]] = fixed_at[a];
  if (free_nodes.empty()) return out;
  const int nf = static_cast<int>(free_nodes.size());
  {
    std::vector<Eigen::Triplet<double>> pattern;
    pattern.reserve(free_nodes.size() + 2 * edges.size());
    for (int v = 0; v < nf; ++v) pattern.emplace_back(v, v, 1.0);
    for (const LocalEdge& le : edges) {
      const int va = var[static_cast<std::size_t>(le.a)], vc = var[static_cast<std::size_t>(le.c)];
      if (va < 0 || vc < 0) continue;
      pattern.emplace_back(va, vc, 1.0);
      pattern.emplace_back(vc, va, 1.0);
    }
    Eigen::SparseMatrix<double> node_graph(nf, nf);
    node_graph.setFromTriplets(pattern.begin(), pattern.end());
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> pinv;
    Eigen::AMDOrdering<int>()(node_graph, pinv);
    const Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> perm = pinv.inverse();
    for (int v = 0; v < nf; ++v) var[static_cast<std::size_t>(free_nodes[static_cast<std::size_t>(v)])] = perm.indices()[v];
  }

  // Normal equations H x = b with H = Σ Aᵀ W A, W = Σ_ij⁻¹, for each edge
  // residual r = x_j − x_i − d_ij.
  const int n = nf * 3;
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(36 * edges.size());
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  auto add_block = [&](int r, int c, const Eigen::Matrix3d& w) {
    for (int u = 0; u < 3; ++u)
      for (int v = 0; v < 3; ++v) triplets.emplace_back(3 * r + u, 3 * c + v, w(u, v));
  };
  for (const LocalEdge& le : edges) {
    const NodeId id = order[static_cast<std::size_t>(le.a)];
    const Eigen::Vector3d d = OrientedVector(*le.edge, id);  // x_c − x_a = d
    Eigen::Matrix3d cov = le.edge->cov;
    if (!(cov.determinant() > 1e-18)) cov = Eigen::Matrix3d::Identity() * 1e-4;
    const Eigen::Matrix3d W = cov.inverse();
    const bool fi = is_fixed[static_cast<std::size_t>(le.a)] != 0, fk = is_fixed[static_cast<std::size_t>(le.c)] != 0;
    if (fi && fk) continue;
    if (!fi && !fk) {
      const int a = var[static_cast<std::size_t>(le.a)], c = var[static_cast<std::size_t>(le.c)];
      add_block(a, a, W);
      add_block(c, c, W);
      add_block(a, c, -W);
      add_block(c, a, -W);
      b.segment<3>(3 * a) -= W * d;
      b.segment<3>(3 * c) += W * d;
    } else if (fi) {  // x_c = x_a + d
      const int c = var[static_cast<std::size_t>(le.c)];
      add_block(c, c, W);
      b.segment<3>(3 * c) += W * (fixed_at[static_cast<std::size_t>(le.a)] + d);
    } else {  // x_a = x_c − d
      const int a = var[static_cast<std::size_t>(le.a)];
      add_block(a, a, W);
      b.segment<3>(3 * a) += W * (fixed_at[static_cast<std::size_t>(le.c)] - d);
    }
  }
  Eigen::SparseMatrix<double> H(n, n);
  H.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::NaturalOrdering<int>> solver(H);
  if (solver.info() != Eigen::Success) return Internal("layout normal equations are singular");
  const Eigen::VectorXd x = solver.solve(b);
  if (solver.info() != Eigen::Success) return Internal("layout solve failed");
  for (int a : free_nodes) out[order[static_cast<std::size_t>(a)]] = x.segment<3>(3 * var[static_cast<std::size_t>(a)]);
  return out;
}

}  // namespace oltsm::core
