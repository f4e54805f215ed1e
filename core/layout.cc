#include "core/layout.h"

#include <Eigen/Dense>
#include <Eigen/OrderingMethods>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <deque>
#include <unordered_set>

namespace oltsm::core {
namespace {

// SimplicialLDLT of a matrix given as its upper triangle, already in its
// final order. Eigen's compute() with NaturalOrdering<int> still builds the
// full symmetric matrix for an ordering it then ignores (its natural-order
// shortcut tests for NaturalOrdering<Index>) and copies the upper triangle
// unchanged; this factors the matrix as given: the same factorization,
// without the two copies.
class PreorderedLdlt
    : public Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Upper, Eigen::NaturalOrdering<int>> {
 public:
  explicit PreorderedLdlt(const Eigen::SparseMatrix<double>& upper) {
    analyzePattern_preordered(upper, true);
    factorize_preordered<true>(upper);
  }
};

}  // namespace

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
  // Node pairs joined by an edge between two free nodes, in free-node index,
  // both directions, sorted and unique: the node graph's pattern.
  std::vector<std::pair<int, int>> pairs;
  pairs.reserve(2 * edges.size());
  for (const LocalEdge& le : edges) {
    const int va = var[static_cast<std::size_t>(le.a)], vc = var[static_cast<std::size_t>(le.c)];
    if (va < 0 || vc < 0) continue;
    pairs.emplace_back(va, vc);
    pairs.emplace_back(vc, va);
  }
  const auto sort_unique = [](std::vector<std::pair<int, int>>& v) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  };
  sort_unique(pairs);
  {
    // The node graph in compressed columns with its diagonal (column c: rows
    // r of the pairs (c, r) and c itself, ascending) — the pattern
    // setFromTriplets built before, written directly. AMD reads the pattern
    // only; the values are 1.
    Eigen::SparseMatrix<double> node_graph(nf, nf);
    node_graph.resizeNonZeros(static_cast<Eigen::Index>(pairs.size()) + nf);
    int* outer = node_graph.outerIndexPtr();
    int* inner = node_graph.innerIndexPtr();
    double* value = node_graph.valuePtr();
    int k = 0;
    std::size_t p = 0;
    for (int c = 0; c < nf; ++c) {
      outer[c] = k;
      bool diagonal = false;
      for (; p < pairs.size() && pairs[p].first == c; ++p) {
        if (!diagonal && pairs[p].second > c) {
          inner[k] = c;
          value[k++] = 1.0;
          diagonal = true;
        }
        inner[k] = pairs[p].second;
        value[k++] = 1.0;
      }
      if (!diagonal) {
        inner[k] = c;
        value[k++] = 1.0;
      }
    }
    outer[nf] = k;
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> pinv;
    Eigen::AMDOrdering<int>()(node_graph, pinv);
    const Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> perm = pinv.inverse();
    for (int v = 0; v < nf; ++v) var[static_cast<std::size_t>(free_nodes[static_cast<std::size_t>(v)])] = perm.indices()[v];
  }

  // Normal equations H x = b with H = Σ Aᵀ W A, W = Σ_ij⁻¹, for each edge
  // residual r = x_j − x_i − d_ij:
  //   both free:  H_aa += W, H_cc += W, H_ac = H_ca −= W, b_a −= W d, b_c += W d
  //   a fixed:    H_cc += W, b_c += W (x_a + d)      (c fixed: mirrored)
  // H is assembled straight into its upper triangle in compressed columns
  // (what SimplicialLDLT<Upper> factors without a copy): column 3p+u holds,
  // ascending, the 3×3 blocks of the free neighbours q < p (rows 3q..3q+2,
  // entry H(3p+u, 3q+v)), then rows 3p..3p+u of the diagonal block. Each
  // entry sums its edges' terms in edge order — the values, pattern and
  // order of the former triplet assembly of the lower triangle, transposed
  // into the upper one, so the factorization is the same to the bit.
  const int n = nf * 3;
  // Lower neighbours per permuted node: (p, q), q < p, sorted and unique.
  std::vector<std::pair<int, int>> lower;
  lower.reserve(pairs.size() / 2);
  for (const auto& [va, vc] : pairs) {
    const int pa = var[static_cast<std::size_t>(free_nodes[static_cast<std::size_t>(va)])];
    const int pc = var[static_cast<std::size_t>(free_nodes[static_cast<std::size_t>(vc)])];
    if (pc < pa) lower.emplace_back(pa, pc);
  }
  sort_unique(lower);
  std::vector<int> first(static_cast<std::size_t>(nf) + 1, 0);  // lower[first[p], first[p+1]): row p
  for (const auto& pq : lower) ++first[static_cast<std::size_t>(pq.first) + 1];
  for (int p = 0; p < nf; ++p) first[static_cast<std::size_t>(p) + 1] += first[static_cast<std::size_t>(p)];
  Eigen::SparseMatrix<double> H(n, n);
  // Column 3p+u: 3·(neighbours q < p) + u + 1 entries.
  H.resizeNonZeros(static_cast<Eigen::Index>(9 * lower.size()) + 6 * nf);
  int* outer = H.outerIndexPtr();
  int* inner = H.innerIndexPtr();
  double* value = H.valuePtr();
  {
    int k = 0;
    for (int p = 0; p < nf; ++p) {
      const std::size_t l0 = static_cast<std::size_t>(first[static_cast<std::size_t>(p)]);
      const std::size_t l1 = static_cast<std::size_t>(first[static_cast<std::size_t>(p) + 1]);
      for (int u = 0; u < 3; ++u) {
        outer[3 * p + u] = k;
        for (std::size_t l = l0; l < l1; ++l)
          for (int v = 0; v < 3; ++v) inner[k++] = 3 * lower[l].second + v;
        for (int v = 0; v <= u; ++v) inner[k++] = 3 * p + v;
      }
    }
    outer[n] = k;
    std::fill(value, value + k, 0.0);
  }
  // The place of block (p, q), q ≤ p, among the blocks of columns 3p..3p+2;
  // H(3p+u, 3q+v) is value[outer[3p+u] + 3·block + v].
  const auto block_of = [&](int p, int q) {
    const std::size_t l0 = static_cast<std::size_t>(first[static_cast<std::size_t>(p)]);
    const std::size_t l1 = static_cast<std::size_t>(first[static_cast<std::size_t>(p) + 1]);
    if (q == p) return l1 - l0;  // the diagonal block comes last
    const auto it = std::lower_bound(lower.begin() + static_cast<std::ptrdiff_t>(l0),
                                     lower.begin() + static_cast<std::ptrdiff_t>(l1), std::pair<int, int>{p, q});
    return static_cast<std::size_t>(it - lower.begin()) - l0;
  };
  const auto at = [&](int p, std::size_t block, int u, int v) -> double& {
    return value[static_cast<std::size_t>(outer[3 * p + u]) + 3 * block + static_cast<std::size_t>(v)];
  };
  const auto add_diagonal = [&](int p, const Eigen::Matrix3d& w) {
    const std::size_t block = block_of(p, p);
    for (int u = 0; u < 3; ++u)
      for (int v = 0; v <= u; ++v) at(p, block, u, v) += w(u, v);
  };
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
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
      add_diagonal(a, W);
      add_diagonal(c, W);
      // The lower block (max, min): H(3p+u, 3q+v) = −W(u, v) either way round.
      const Eigen::Matrix3d minus_w = -W;
      const int p = std::max(a, c), q = std::min(a, c);
      const std::size_t block = block_of(p, q);
      for (int u = 0; u < 3; ++u)
        for (int v = 0; v < 3; ++v) at(p, block, u, v) += minus_w(u, v);
      b.segment<3>(3 * a) -= W * d;
      b.segment<3>(3 * c) += W * d;
    } else if (fi) {  // x_c = x_a + d
      const int c = var[static_cast<std::size_t>(le.c)];
      add_diagonal(c, W);
      b.segment<3>(3 * c) += W * (fixed_at[static_cast<std::size_t>(le.a)] + d);
    } else {  // x_a = x_c − d
      const int a = var[static_cast<std::size_t>(le.a)];
      add_diagonal(a, W);
      b.segment<3>(3 * a) += W * (fixed_at[static_cast<std::size_t>(le.c)] - d);
    }
  }
  const PreorderedLdlt solver(H);
  if (solver.info() != Eigen::Success) return Internal("layout normal equations are singular");
  const Eigen::VectorXd x = solver.solve(b);
  if (solver.info() != Eigen::Success) return Internal("layout solve failed");
  for (int a : free_nodes) out[order[static_cast<std::size_t>(a)]] = x.segment<3>(3 * var[static_cast<std::size_t>(a)]);
  return out;
}

std::optional<FramePlacement> PlaceInFrames(const Graph& graph, const ComponentFrames& frames, NodeId node) {
  node = graph.Resolve(node);
  if (auto at = frames.positions.find(node); at != frames.positions.end()) {
    return FramePlacement{at->second, frames.ComponentOf(node)};
  }
  // Per frame: how many placed neighbours, and the sum of their predictions.
  std::unordered_map<std::int64_t, std::pair<int, Eigen::Vector3d>> by_frame;
  graph.ForEachIncidentEdge(node, [&](const Edge& e) {
    const NodeId k = e.i == node ? e.j : e.i;
    auto at = frames.positions.find(k);
    if (at == frames.positions.end()) return;
    auto& [count, sum] =
        by_frame.try_emplace(frames.ComponentOf(k).value, 0, Eigen::Vector3d::Zero()).first->second;
    ++count;
    sum += at->second + OrientedVector(e, k);
  });
  std::optional<FramePlacement> best;
  int best_count = 0;
  for (const auto& [frame, entry] : by_frame) {
    const auto& [count, sum] = entry;
    if (count > best_count || (count == best_count && frame < best->component.value)) {
      best = FramePlacement{sum / count, ComponentId{frame}};
      best_count = count;
    }
  }
  return best;
}

Result<ComponentFrames> SolveComponentFrames(const Graph& graph, std::int64_t revision) {
  ComponentFrames out;
  out.revision = revision;
  out.positions.reserve(graph.node_count());
  out.component.reserve(graph.node_count());
  // Components by BFS in id order: the first node reached of a component is
  // its smallest id, which names it and is pinned at its origin.
  std::vector<NodeId> members;
  std::vector<NodeId> queue;
  for (NodeId root : graph.NodeIds()) {
    if (out.component.count(root)) continue;
    const ComponentId c{root.value};
    ++out.component_count;
    members.clear();
    queue.assign(1, root);
    out.component.emplace(root, c);
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const NodeId n = queue[q];
      members.push_back(n);
      for (NodeId k : graph.Neighbours(n))
        if (out.component.emplace(k, c).second) queue.push_back(k);
    }
    if (members.size() == 1) {
      out.positions.emplace(root, Eigen::Vector3d::Zero());
      continue;
    }
    std::sort(members.begin(), members.end());
    Result<Positions> solved = SolveLayout(graph, members, {LayoutAnchor{root, Eigen::Vector3d::Zero()}});
    if (!solved.ok()) return solved.status();
    for (NodeId n : members) {
      auto it = solved->find(n);
      out.positions.emplace(n, it == solved->end() ? Eigen::Vector3d::Zero() : it->second);
    }
  }
  return out;
}

}  // namespace oltsm::core
