#include "core/baselines/semantic_histogram.h"

#include "core/baselines/common.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

namespace oltsm::core::baselines {
namespace {

struct Point {
  Eigen::Vector3d p;
  int label;
  std::int64_t component;
};

// Neighbours closer than `distance` (same component), by a uniform grid.
std::vector<std::vector<int>> Neighbourhoods(const std::vector<Point>& pts, double distance) {
  std::vector<std::vector<int>> adj(pts.size());
  std::map<std::tuple<std::int64_t, std::int64_t, std::int64_t>, std::vector<int>> grid;
  auto cell = [&](const Eigen::Vector3d& p) {
    return std::make_tuple(static_cast<std::int64_t>(std::floor(p.x() / distance)),
                           static_cast<std::int64_t>(std::floor(p.y() / distance)),
                           static_cast<std::int64_t>(std::floor(p.z() / distance)));
  };
  for (std::size_t i = 0; i < pts.size(); ++i) grid[cell(pts[i].p)].push_back(static_cast<int>(i));
  for (std::size_t i = 0; i < pts.size(); ++i) {
    auto [cx, cy, cz] = cell(pts[i].p);
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dz = -1; dz <= 1; ++dz) {
          auto it = grid.find({cx + dx, cy + dy, cz + dz});
          if (it == grid.end()) continue;
          for (int j : it->second) {
            const auto& pj = pts[static_cast<std::size_t>(j)];
            if (j != static_cast<int>(i) && pj.component == pts[i].component && (pj.p - pts[i].p).norm() < distance) {
              adj[i].push_back(j);
            }
          }
        }
  }
  return adj;
}

// h_i[l_i·k² + l_j·k + l_k] = #{(j, k) : j ∈ N(i), k ∈ N(j)} (returns to i
// included), computed as Σ_j of j's neighbour-label histogram.
std::vector<std::vector<std::pair<std::uint32_t, float>>> Histograms(
    const std::vector<Point>& pts, const std::vector<std::vector<int>>& adj, int k) {
  std::vector<std::vector<std::uint32_t>> label_hist(pts.size(), std::vector<std::uint32_t>(static_cast<std::size_t>(k), 0));
  for (std::size_t j = 0; j < pts.size(); ++j)
    for (int n : adj[j]) ++label_hist[j][static_cast<std::size_t>(pts[static_cast<std::size_t>(n)].label)];
  std::vector<std::vector<std::pair<std::uint32_t, float>>> out(pts.size());
  std::vector<float> dense(static_cast<std::size_t>(k * k), 0.0f);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    std::fill(dense.begin(), dense.end(), 0.0f);
    for (int j : adj[i]) {
      const int lj = pts[static_cast<std::size_t>(j)].label;
      for (int lk = 0; lk < k; ++lk) dense[static_cast<std::size_t>(lj * k + lk)] += static_cast<float>(label_hist[static_cast<std::size_t>(j)][static_cast<std::size_t>(lk)]);
    }
    const auto base = static_cast<std::uint32_t>(pts[i].label * k * k);
    for (int b = 0; b < k * k; ++b)
      if (dense[static_cast<std::size_t>(b)] > 0) out[i].emplace_back(base + static_cast<std::uint32_t>(b), dense[static_cast<std::size_t>(b)]);
  }
  return out;
}

double Norm(const std::vector<std::pair<std::uint32_t, float>>& h) {
  double s = 0;
  for (const auto& [b, v] : h) s += static_cast<double>(v) * v;
  return std::sqrt(s);
}

}  // namespace

SemanticHistogram::SemanticHistogram(const Graph& graph, const Positions& layout,
                                     SemanticHistogramOptions options)
    : options_(options) {
  const auto components = ComponentLabels(graph);
  std::vector<Point> pts;
  int max_label = 0;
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
    pts.push_back(Point{v.p, v.label, v.component.value});
    vertices_.push_back(std::move(v));
  }
  options_.num_classes = std::max(options_.num_classes, max_label + 1);
  const auto hist = Histograms(pts, Neighbourhoods(pts, options_.neighbour_distance), options_.num_classes);
  by_label_.assign(static_cast<std::size_t>(options_.num_classes), {});
  for (std::size_t i = 0; i < vertices_.size(); ++i) {
    vertices_[i].histogram = hist[i];
    vertices_[i].norm = Norm(hist[i]);
    by_label_[static_cast<std::size_t>(vertices_[i].label)].push_back(static_cast<int>(i));
  }
}

ParameterList SemanticHistogram::Parameters() const {
  return {{"neighbour_distance", std::to_string(options_.neighbour_distance)},
          {"num_classes", std::to_string(options_.num_classes)},
          {"min_cosine", std::to_string(options_.min_cosine)},
          {"ransac_iterations", std::to_string(options_.ransac_iterations)},
          {"ransac_sample", std::to_string(options_.ransac_sample)},
          {"inlier_distance", std::to_string(options_.inlier_distance)},
          {"min_inliers", std::to_string(options_.min_inliers)},
          {"min_inlier_fraction", std::to_string(options_.min_inlier_fraction)},
          {"mutual_best", "off"},
          {"seed", std::to_string(options_.seed)},
          {"heading", "withheld"}};
}

std::size_t SemanticHistogram::ApproxBytes() const {
  std::size_t b = vertices_.capacity() * sizeof(Vertex);
  for (const Vertex& v : vertices_) b += v.histogram.capacity() * sizeof(v.histogram[0]);
  return b;
}

Result<LocalizationResult> SemanticHistogram::Localize(const QueryGraph& query,
                                                       const LocalizeOptions& options) const {
  LocalizationResult result;
  std::vector<Point> pts;
  for (const QueryNode& n : query.nodes()) {
    if (!n.class_id.valid() || !n.position.allFinite()) return InvalidArgument("query node is invalid", "/nodes");
    if (n.class_id.value >= options_.num_classes) return InvalidArgument("query class outside the histogram", "/nodes");
    pts.push_back(Point{n.position, n.class_id.value, 0});
  }
  const int qn = static_cast<int>(pts.size());
  if (qn == 0) return result;
  const auto hist = Histograms(pts, Neighbourhoods(pts, options_.neighbour_distance), options_.num_classes);
  const std::unordered_set<NodeId> excluded(options.excluded.begin(), options.excluded.end());
  struct Corr {
    int q;
    int v;
    double score;
  };
  std::vector<Corr> corrs;
  for (int i = 0; i < qn; ++i) {
    const auto& h = hist[static_cast<std::size_t>(i)];
    const double hn = Norm(h);
    if (hn == 0) continue;
    double best = -1;
    int best_v = -1;
    for (int v : by_label_[static_cast<std::size_t>(pts[static_cast<std::size_t>(i)].label)]) {
      const Vertex& db = vertices_[static_cast<std::size_t>(v)];
      if (db.norm == 0 || excluded.count(db.node)) continue;
      double dot = 0;
      std::size_t a = 0, b = 0;
      while (a < h.size() && b < db.histogram.size()) {
        if (h[a].first < db.histogram[b].first) {
          ++a;
        } else if (db.histogram[b].first < h[a].first) {
          ++b;
        } else {
          dot += static_cast<double>(h[a].second) * db.histogram[b].second;
          ++a;
          ++b;
        }
      }
      const double cosine = dot / (hn * db.norm);
      if (cosine > best) {
        best = cosine;
        best_v = v;
      }
    }
    if (best_v >= 0 && best >= options_.min_cosine) corrs.push_back(Corr{i, best_v, best});
  }
  result.candidates_verified = static_cast<std::int64_t>(corrs.size());
  const int need = std::max(options_.min_inliers,
                            static_cast<int>(std::ceil(options_.min_inlier_fraction * static_cast<double>(corrs.size()))));
  if (static_cast<int>(corrs.size()) < std::max(need, options_.ransac_sample)) return result;
  std::mt19937_64 rng(options_.seed);
  std::uniform_int_distribution<std::size_t> pick(0, corrs.size() - 1);
  auto qp = [&](const Corr& c) { return pts[static_cast<std::size_t>(c.q)].p; };
  auto mp = [&](const Corr& c) { return vertices_[static_cast<std::size_t>(c.v)].p; };
  std::vector<int> best_inliers;
  for (int it = 0; it < options_.ransac_iterations; ++it) {
    std::vector<Eigen::Vector3d> q, p;
    const ComponentId comp = vertices_[static_cast<std::size_t>(corrs[pick(rng)].v)].component;
    bool ok = true;
    for (int s = 0; s < options_.ransac_sample; ++s) {
      const Corr& c = corrs[pick(rng)];
      ok = ok && vertices_[static_cast<std::size_t>(c.v)].component == comp;
      q.push_back(qp(c));
      p.push_back(mp(c));
    }
    if (!ok) continue;
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    Kabsch(q, p, &R, &t);
    std::vector<int> inliers;
    for (std::size_t k = 0; k < corrs.size(); ++k) {
      if (vertices_[static_cast<std::size_t>(corrs[k].v)].component != comp) continue;
      if ((mp(corrs[k]) - (R * qp(corrs[k]) + t)).norm() <= options_.inlier_distance) inliers.push_back(static_cast<int>(k));
    }
    if (inliers.size() > best_inliers.size()) best_inliers = std::move(inliers);
  }
  if (static_cast<int>(best_inliers.size()) < need) return result;
  std::vector<VerifiedPair> kept;
  for (int k : best_inliers) {
    const Corr& c = corrs[static_cast<std::size_t>(k)];
    const Vertex& v = vertices_[static_cast<std::size_t>(c.v)];
    kept.push_back(VerifiedPair{c.q, v.node, v.component, qp(c), v.p, c.score});
  }
  FillLocalized(kept, qn, options, result);  // refit on the inliers
  return result;
}

}  // namespace oltsm::core::baselines
