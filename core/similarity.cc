#include "core/similarity.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace oltsm::core {

double EdgeCosine(const Eigen::Vector3d& m, const Eigen::Vector3d& n) {
  // S^θ(m, n) = m·n / (|m| |n|)   (eq. 4)
  const double mn = m.norm() * n.norm();
  if (!(mn > 0)) return 0.0;
  return std::clamp(m.dot(n) / mn, -1.0, 1.0);
}

bool ColoursCompatible(const std::string& a, const std::string& b) {
  return a.empty() || b.empty() || a == b;
}

namespace {

// cos and sin of the yaw window, once per options.
struct Window {
  bool clamped = false;
  double cos_w = -1.0, sin_w = 0.0;
  explicit Window(const SimilarityOptions& options) {
    if (options.yaw_window_deg < 180.0) {
      const double w = options.yaw_window_deg * std::numbers::pi / 180.0;
      clamped = true;
      cos_w = std::cos(w);
      sin_w = std::sin(w);
    }
  }
};

// The score of n edges: q (with norms |q_e|) against m (norms |m_e|).
// The yaw is carried as (cos ψ, sin ψ) = (dot, cross)/|(dot, cross)|, which
// is cos and sin of atan2(cross, dot) without evaluating it; clamping
// |ψ| ≤ w is cos ψ < cos w → (cos w, ±sin w).
WalkPairScore ScoreEdges(const Eigen::Vector3d* q, const double* q_norm, const Eigen::Vector3d* m,
                         const double* m_norm, std::size_t n, const SimilarityOptions& options,
                         const Window& window, bool want_yaw) {
  WalkPairScore out;
  // Yaw aligning q onto m (2D Procrustes): ψ = atan2(Σ q × m, Σ q · m),
  // clamped to the window the heading prior allows.
  double cross = 0, dot = 0;
  for (std::size_t e = 0; e < n; ++e) {
    cross += q[e].x() * m[e].y() - q[e].y() * m[e].x();
    dot += q[e].x() * m[e].x() + q[e].y() * m[e].y();
  }
  double c = 1.0, s = 0.0;
  const double r = std::sqrt(cross * cross + dot * dot);
  if (r > 0) {
    c = dot / r;
    s = cross / r;
  }
  if (window.clamped && c < window.cos_w) {
    c = window.cos_w;
    s = std::copysign(window.sin_w, cross);
  }
  if (want_yaw) out.yaw_rad = std::atan2(s, c);
  double sum_cos = 0, exponent = 0;
  bool accepted = true;
  for (std::size_t e = 0; e < n; ++e) {
    const Eigen::Vector3d rq(c * q[e].x() - s * q[e].y(), s * q[e].x() + c * q[e].y(), q[e].z());
    // eq. 4 on the rotated edge: a rotation about z keeps |q_e|.
    const double mn = q_norm[e] * m_norm[e];
    const double cos_e = mn > 0 ? std::clamp(rq.dot(m[e]) / mn, -1.0, 1.0) : 0.0;
    if (cos_e < 0) accepted = false;  // S^θ ≥ 0 on every edge
    sum_cos += cos_e;
    // σ_e² = σ_0² + (k_r |n_e|)²;  Σ_e |m_e − n_e|² / 2σ_e²
    const double range_sigma = options.sigma_per_m * m_norm[e];
    const double sigma2 = options.sigma0_m * options.sigma0_m + range_sigma * range_sigma;
    exponent += (rq - m[e]).squaredNorm() / (2.0 * sigma2);
  }
  // S(M, N) = 1/(R−1) Σ_e S^θ   (eq. 5); × exp(−Σ |m_e − n_e|²/2σ_e²)
  out.s_theta = sum_cos / static_cast<double>(n);
  out.metric = std::exp(-exponent);
  out.accepted = accepted;
  out.score = accepted ? std::max(0.0, out.s_theta) * out.metric : 0.0;
  return out;
}

}  // namespace

WalkPairScore ScoreEdgeVectors(std::span<const Eigen::Vector3d> q,
                               std::span<const Eigen::Vector3d> m, const SimilarityOptions& options) {
  if (q.size() != m.size() || q.empty() || q.size() >= kMaxWalkLength) return WalkPairScore{};
  std::array<double, kMaxWalkLength> qn{}, mn{};
  for (std::size_t e = 0; e < q.size(); ++e) {
    qn[e] = q[e].norm();
    mn[e] = m[e].norm();
  }
  return ScoreEdges(q.data(), qn.data(), m.data(), mn.data(), q.size(), options, Window(options), true);
}

WalkPairScore ScoreWalkPair(const Walk& query, const Walk& map, const SimilarityOptions& options) {
  if (query.code != map.code || query.length < 2) return WalkPairScore{};
  const auto n = static_cast<std::size_t>(query.edges());
  return ScoreEdgeVectors(std::span<const Eigen::Vector3d>(query.vectors.data(), n),
                          std::span<const Eigen::Vector3d>(map.vectors.data(), n), options);
}

namespace {

// Every edge's sector (3 bits each) equal or adjacent on the circle.
bool SectorsWithinOne(std::uint32_t a, std::uint32_t b, std::size_t edges) {
  for (std::size_t e = 0; e < edges; ++e, a >>= 3, b >>= 3) {
    const std::uint32_t d = ((a & 7u) - (b & 7u)) & 7u;
    if (d > 1u && d < 7u) return false;
  }
  return true;
}

}  // namespace

namespace {

// A map walk's key and vectors, for a Walk and for a WalkRef.
bool SameCode(const Walk& m, const Walk& q) { return m.code == q.code; }
bool SameCode(const WalkRef& m, const Walk& q) { return m.length == q.length && m.code == q.code.value; }
// The map walk's edge vectors, gathered, and their norms (a WalkRef's
// steps carry them; a Walk's are computed).
void MapEdges(const Walk& m, std::size_t edges, Eigen::Vector3d* v, double* n) {
  for (std::size_t e = 0; e < edges; ++e) {
    v[e] = m.vectors[e];
    n[e] = v[e].norm();
  }
}
void MapEdges(const WalkRef& m, std::size_t edges, Eigen::Vector3d* v, double* n) {
  for (std::size_t e = 0; e < edges; ++e) {
    v[e] = m.steps[e]->d;
    n[e] = m.steps[e]->norm;
  }
}

template <typename MapWalk>
NodeSimilarity ScoreNodeOver(const std::vector<Walk>& query_walks, const std::vector<MapWalk>& map_walks,
                             const SimilarityOptions& options, std::uint64_t max_code_hash) {
  NodeSimilarity out;
  if (query_walks.empty()) return out;
  std::size_t compared = 0;
  const Window window(options);
  const bool sector_gate = options.yaw_window_deg <= 20.0;
  const double sigma0_2 = options.sigma0_m * options.sigma0_m;
  // S(q, m) = 1/|W_q| Σ_{w ∈ W_q} max_{w' : key(w') = key(w)} S_w(w, w')   (eq. 6)
  double sum = 0, sum_theta = 0;
  std::array<double, kMaxWalkLength> qn{}, mn{};
  std::array<Eigen::Vector3d, kMaxWalkLength - 1> mv;  // the map walk's vectors, gathered
  // Both lists are sorted by code hash, so each query walk's search starts
  // where the previous one's ended (from the start again should a list
  // come unsorted).
  auto from = map_walks.begin();
  std::uint64_t previous_hash = 0;
  for (const Walk& w : query_walks) {
    if (w.code_hash > max_code_hash) continue;  // past the map sketch's range
    ++compared;
    if (w.code_hash < previous_hash) from = map_walks.begin();
    previous_hash = w.code_hash;
    auto it = std::lower_bound(from, map_walks.end(), w.code_hash,
                               [](const MapWalk& a, std::uint64_t h) { return a.code_hash < h; });
    from = it;
    if (it == map_walks.end() || it->code_hash != w.code_hash || w.length < 2) continue;
    const auto edges = static_cast<std::size_t>(w.edges());
    for (std::size_t e = 0; e < edges; ++e) qn[e] = w.vectors[e].norm();
    WalkPairScore best;
    double best_log = 0;  // −ln(best.score) once best.score > 0
    for (; it != map_walks.end() && it->code_hash == w.code_hash; ++it) {
      if (!SameCode(*it, w)) continue;  // keys (L, S^C) must be equal
      // With the heading known (window ≤ 20°), a rotation within the window
      // plus edge noise moves a bearing by less than one 45° sector: a map
      // walk with an edge two or more sectors away is not scored.
      if (sector_gate && !SectorsWithinOne(w.sectors, it->sectors, edges)) continue;
      MapEdges(*it, edges, mv.data(), mn.data());
      // Any rotation leaves |q_e| unchanged, so |Rz q_e − m_e| ≥ ||q_e| − |m_e||
      // and S_w ≤ exp(−Σ_e (|q_e| − |m_e|)² / 2σ_e²): a map walk whose bound
      // cannot beat the best so far is not scored.
      if (best.score > 0) {
        double bound = 0;
        for (std::size_t e = 0; e < edges; ++e) {
          const double dn = qn[e] - mn[e];
          const double range_sigma = options.sigma_per_m * mn[e];
          bound += dn * dn / (2.0 * (sigma0_2 + range_sigma * range_sigma));
        }
        if (bound >= best_log) continue;  // exp(−bound) ≤ best
      }
      const WalkPairScore s =
          ScoreEdges(w.vectors.data(), qn.data(), mv.data(), mn.data(), edges, options, window, false);
      if (s.score > best.score) {
        best = s;
        best_log = -std::log(best.score);
      }
    }
    if (best.score > 0) {
      sum += best.score;
      sum_theta += best.s_theta;
      ++out.matched_walks;
    }
  }
  if (compared == 0) return out;
  out.score = sum / static_cast<double>(compared);
  out.s_theta = out.matched_walks ? sum_theta / out.matched_walks : 0.0;
  return out;
}

}  // namespace

NodeSimilarity ScoreNode(const std::vector<Walk>& query_walks, const std::vector<Walk>& map_walks,
                         const SimilarityOptions& options) {
  return ScoreNodeOver(query_walks, map_walks, options, ~std::uint64_t{0});
}

NodeSimilarity ScoreNode(const std::vector<Walk>& query_walks, const std::vector<WalkRef>& map_walks,
                         const SimilarityOptions& options, std::uint64_t max_code_hash) {
  return ScoreNodeOver(query_walks, map_walks, options, max_code_hash);
}

}  // namespace oltsm::core
