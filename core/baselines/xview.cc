#include "core/baselines/xview.h"

#include "core/baselines/common.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <unordered_map>
#include <unordered_set>

namespace oltsm::core::baselines {
namespace {

struct Point {
  Eigen::Vector3d p;
  int label;
  std::int64_t component;
};

// Proximity edges (within `distance`), then, per component, disconnected
// parts joined through their closest vertex pair.
std::vector<std::vector<int>> ProximityGraph(const std::vector<Point>& pts, double distance) {
  const std::size_t n = pts.size();
  std::vector<std::vector<int>> adj(n);
  std::map<std::tuple<std::int64_t, std::int64_t, std::int64_t>, std::vector<int>> grid;
  auto cell = [&](const Eigen::Vector3d& p) {
    return std::make_tuple(static_cast<std::int64_t>(std::floor(p.x() / distance)),
                           static_cast<std::int64_t>(std::floor(p.y() / distance)),
                           static_cast<std::int64_t>(std::floor(p.z() / distance)));
  };
  for (std::size_t i = 0; i < n; ++i) grid[cell(pts[i].p)].push_back(static_cast<int>(i));
  for (std::size_t i = 0; i < n; ++i) {
    auto [cx, cy, cz] = cell(pts[i].p);
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dz = -1; dz <= 1; ++dz) {
          auto it = grid.find({cx + dx, cy + dy, cz + dz});
          if (it == grid.end()) continue;
          for (int j : it->second) {
            if (j == static_cast<int>(i) || pts[static_cast<std::size_t>(j)].component != pts[i].component) continue;
            if ((pts[static_cast<std::size_t>(j)].p - pts[i].p).norm() <= distance) adj[i].push_back(j);
          }
        }
  }
  // Parts per component.
  std::vector<int> part(n, -1);
  int parts = 0;
  for (std::size_t s = 0; s < n; ++s) {
    if (part[s] >= 0) continue;
    std::vector<int> stack{static_cast<int>(s)};
    part[s] = parts;
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      for (int k : adj[static_cast<std::size_t>(v)])
        if (part[static_cast<std::size_t>(k)] < 0) {
          part[static_cast<std::size_t>(k)] = parts;
          stack.push_back(k);
        }
    }
    ++parts;
  }
  // Join each part to the nearest vertex of another part of its component.
  std::map<int, std::vector<int>> members;
  for (std::size_t i = 0; i < n; ++i) members[part[i]].push_back(static_cast<int>(i));
  for (auto& [id, mem] : members) {
    if (members.size() < 2) break;
    double best = 1e300;
    int bi = -1, bj = -1;
    for (int i : mem)
      for (std::size_t j = 0; j < n; ++j) {
        if (part[j] == id || pts[j].component != pts[static_cast<std::size_t>(i)].component) continue;
        const double d = (pts[j].p - pts[static_cast<std::size_t>(i)].p).squaredNorm();
        if (d < best) {
          best = d;
          bi = i;
          bj = static_cast<int>(j);
        }
      }
    if (bi >= 0) {
      adj[static_cast<std::size_t>(bi)].push_back(bj);
      adj[static_cast<std::size_t>(bj)].push_back(bi);
    }
  }
  for (auto& a : adj) {
    std::sort(a.begin(), a.end());
    a.erase(std::unique(a.begin(), a.end()), a.end());
  }
  return adj;
}

std::vector<std::pair<std::uint64_t, std::uint32_t>> WalkDescriptor(
    const std::vector<Point>& pts, const std::vector<std::vector<int>>& adj, int start,
    const XViewOptions& o, int num_classes, std::mt19937_64& rng) {
  std::unordered_map<std::uint64_t, std::uint32_t> counts;
  for (int w = 0; w < o.num_walks; ++w) {
    int prev = -1, cur = start;
    std::uint64_t key = 0;
    bool complete = true;
    for (int s = 0; s < o.walk_length; ++s) {
      const auto& nb = adj[static_cast<std::size_t>(cur)];
      std::vector<int> choice;
      for (int k : nb) {
        if (o.mode == XViewWalkMode::kNonReturning && k == prev && nb.size() > 1) continue;
        choice.push_back(k);
      }
      if (o.mode == XViewWalkMode::kAvoiding) {
        std::vector<int> other;
        for (int k : choice)
          if (pts[static_cast<std::size_t>(k)].label != pts[static_cast<std::size_t>(cur)].label) other.push_back(k);
        if (!other.empty()) choice = std::move(other);
      }
      if (choice.empty()) {
        complete = false;
        break;
      }
      std::uniform_int_distribution<std::size_t> pick(0, choice.size() - 1);
      prev = cur;
      cur = choice[pick(rng)];
      // The key reads the visited labels (start excluded) in base k.
      key = key * static_cast<std::uint64_t>(num_classes) + static_cast<std::uint64_t>(pts[static_cast<std::size_t>(cur)].label);
    }
    if (complete) ++counts[key];
  }
  std::vector<std::pair<std::uint64_t, std::uint32_t>> out(counts.begin(), counts.end());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

XView::XView(const Graph& graph, const Positions& layout, XViewOptions options) : options_(options) {
  std::vector<Point> pts;
  int max_label = 0;
  const auto components = ComponentLabels(graph);
  for (NodeId id : graph.NodeIds()) {
    const Node* n = graph.FindNode(id);
    auto p = layout.find(id);
    if (n->state != NodeState::kActive || p == layout.end()) continue;
    Vertex v;
    v.node = id;
    v.component = components.at(id);
    v.label = n->class_id.value;
    v.p = p->second;
    max_label = std::max(max_label, v.label);
    vertices_.push_back(std::move(v));
  }
  num_classes_ = options_.num_classes > 0 ? options_.num_classes : max_label + 1;
  for (const Vertex& v : vertices_) pts.push_back(Point{v.p, v.label, v.component.value});
  const auto adj = ProximityGraph(pts, options_.edge_distance_m);
  std::mt19937_64 rng(options_.seed);
  by_label_.assign(static_cast<std::size_t>(std::max(num_classes_, max_label + 1)), {});
  for (std::size_t i = 0; i < vertices_.size(); ++i) {
    vertices_[i].keys = WalkDescriptor(pts, adj, static_cast<int>(i), options_, num_classes_, rng);
    for (const auto& [k, c] : vertices_[i].keys) vertices_[i].total += c;
    by_label_[static_cast<std::size_t>(vertices_[i].label)].push_back(static_cast<int>(i));
  }
}

ParameterList XView::Parameters() const {
  const char* mode = options_.mode == XViewWalkMode::kUniform     ? "uniform"
                     : options_.mode == XViewWalkMode::kAvoiding ? "avoiding"
                                                                  : "non_returning";
  return {{"num_walks", std::to_string(options_.num_walks)},
          {"walk_length", std::to_string(options_.walk_length)},
          {"walk_mode", mode},
          {"score", options_.score == XViewScore::kWeighted ? "weighted" : "surface"},
          {"edge_distance_m", std::to_string(options_.edge_distance_m)},
          {"top_candidates", std::to_string(options_.top_candidates)},
          {"consistency_resolution_m", std::to_string(options_.consistency_resolution_m)},
          {"min_cluster_size", std::to_string(options_.min_cluster_size)},
          {"num_classes", std::to_string(num_classes_)},
          {"seed", std::to_string(options_.seed)},
          {"heading", "withheld"}};
}

std::size_t XView::ApproxBytes() const {
  std::size_t b = vertices_.capacity() * sizeof(Vertex);
  for (const Vertex& v : vertices_) b += v.keys.capacity() * sizeof(v.keys[0]);
  return b;
}

Result<LocalizationResult> XView::Localize(const QueryGraph& query, const LocalizeOptions& options) const {
  LocalizationResult result;
  const int qn = static_cast<int>(query.size());
  std::vector<Point> pts;
  for (const QueryNode& n : query.nodes()) {
    if (!n.class_id.valid() || !n.position.allFinite()) return InvalidArgument("query node is invalid", "/nodes");
    pts.push_back(Point{n.position, n.class_id.value, 0});
  }
  if (qn == 0) return result;
  const auto adj = ProximityGraph(pts, options_.edge_distance_m);
  std::mt19937_64 rng(options_.seed);
  const std::unordered_set<NodeId> excluded(options.excluded.begin(), options.excluded.end());
  struct Corr {
    int q;
    int v;
    double score;
  };
  std::vector<Corr> corrs;
  for (int i = 0; i < qn; ++i) {
    const auto keys = WalkDescriptor(pts, adj, i, options_, num_classes_, rng);
    double total = 0;
    for (const auto& [k, c] : keys) total += c;
    if (total == 0 || pts[static_cast<std::size_t>(i)].label >= static_cast<int>(by_label_.size())) continue;
    std::vector<std::pair<double, int>> ranked;
    for (int v : by_label_[static_cast<std::size_t>(pts[static_cast<std::size_t>(i)].label)]) {
      const Vertex& db = vertices_[static_cast<std::size_t>(v)];
      if (excluded.count(db.node)) continue;
      // weighted: Σ_shared min(m1, m2) / Σ m1;  surface: Σ_shared (m1 + m2) / (Σ m1 + Σ m2)
      double shared = 0;
      std::size_t a = 0, b = 0;
      while (a < keys.size() && b < db.keys.size()) {
        if (keys[a].first < db.keys[b].first) {
          ++a;
        } else if (db.keys[b].first < keys[a].first) {
          ++b;
        } else {
          shared += options_.score == XViewScore::kWeighted
                        ? std::min(keys[a].second, db.keys[b].second)
                        : keys[a].second + db.keys[b].second;
          ++a;
          ++b;
        }
      }
      const double s = options_.score == XViewScore::kWeighted ? shared / total : shared / (total + db.total);
      if (s > 0) ranked.emplace_back(-s, v);
    }
    const std::size_t keep = std::min<std::size_t>(ranked.size(), static_cast<std::size_t>(options_.top_candidates));
    std::partial_sort(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(keep), ranked.end());
    for (std::size_t k = 0; k < keep; ++k) corrs.push_back(Corr{i, ranked[k].second, -ranked[k].first});
  }
  result.candidates_verified = static_cast<std::int64_t>(corrs.size());
  std::sort(corrs.begin(), corrs.end(), [](const Corr& a, const Corr& b) { return a.score > b.score; });
  // Geometric consistency grouping on pairwise distances; the first cluster
  // of at least min_cluster_size is kept.
  std::vector<int> cluster;
  for (std::size_t s = 0; s < corrs.size() && cluster.empty(); ++s) {
    std::vector<int> c{static_cast<int>(s)};
    const auto& vs = vertices_[static_cast<std::size_t>(corrs[s].v)];
    for (std::size_t j = 0; j < corrs.size(); ++j) {
      if (j == s) continue;
      const auto& vj = vertices_[static_cast<std::size_t>(corrs[j].v)];
      if (vj.component != vs.component) continue;
      bool ok = true;
      for (int m : c) {
        const auto& vm = vertices_[static_cast<std::size_t>(corrs[static_cast<std::size_t>(m)].v)];
        const double dq = (pts[static_cast<std::size_t>(corrs[j].q)].p - pts[static_cast<std::size_t>(corrs[static_cast<std::size_t>(m)].q)].p).norm();
        const double dm = (vj.p - vm.p).norm();
        ok = ok && std::abs(dq - dm) < options_.consistency_resolution_m && corrs[j].q != corrs[static_cast<std::size_t>(m)].q &&
             corrs[j].v != corrs[static_cast<std::size_t>(m)].v;
      }
      if (ok) c.push_back(static_cast<int>(j));
    }
    if (static_cast<int>(c.size()) >= options_.min_cluster_size) cluster = c;
  }
  if (cluster.empty()) return result;
  std::vector<VerifiedPair> kept;
  for (int k : cluster) {
    const Corr& c = corrs[static_cast<std::size_t>(k)];
    const Vertex& v = vertices_[static_cast<std::size_t>(c.v)];
    kept.push_back(VerifiedPair{c.q, v.node, v.component, pts[static_cast<std::size_t>(c.q)].p, v.p, c.score});
  }
  FillLocalized(kept, qn, options, result);
  return result;
}

}  // namespace oltsm::core::baselines
