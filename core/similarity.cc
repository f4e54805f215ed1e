#include "core/similarity.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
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

// A map edge as eq. 5 reads it: its vector, |m_e| and 1/(2σ_e²), with
// σ_e² = σ_0² + (k_r |m_e|)², computed once per map walk however many query
// walks it is compared with.
struct MapEdge {
  Eigen::Vector3d v;
  double norm;
  double inv_2sigma2;
};

MapEdge MakeMapEdge(const Eigen::Vector3d& v, double norm, const SimilarityOptions& options) {
  const double range_sigma = options.sigma_per_m * norm;
  return MapEdge{v, norm, 1.0 / (2.0 * (options.sigma0_m * options.sigma0_m + range_sigma * range_sigma))};
}

// The score of n edges: q (with norms |q_e|) against m. The yaw is carried
// as (cos ψ, sin ψ) = (dot, cross)/|(dot, cross)|, which is cos and sin of
// atan2(cross, dot) without evaluating it; clamping |ψ| ≤ w is
// cos ψ < cos w → (cos w, ±sin w). `full`: the yaw, and S(M, N) and the
// metric of a pair not accepted too. Otherwise only the score counts: a
// pair is given up (score 0) at its first edge with S^θ < 0, or as soon as
// Σ_e |m_e − n_e|²/2σ_e² reaches `cutoff` (then S_w ≤ exp(−cutoff), no
// better than a score already found).
WalkPairScore ScoreEdges(const Eigen::Vector3d* q, const double* q_norm, const MapEdge* m, std::size_t n,
                         const Window& window, bool full,
                         double cutoff = std::numeric_limits<double>::infinity()) {
  WalkPairScore out;
  // Yaw aligning q onto m (2D Procrustes): ψ = atan2(Σ q × m, Σ q · m),
  // clamped to the window the heading prior allows.
  double cross = 0, dot = 0;
  for (std::size_t e = 0; e < n; ++e) {
    cross += q[e].x() * m[e].v.y() - q[e].y() * m[e].v.x();
    dot += q[e].x() * m[e].v.x() + q[e].y() * m[e].v.y();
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
  if (full) out.yaw_rad = std::atan2(s, c);
  double sum_cos = 0, exponent = 0;
  bool accepted = true;
  for (std::size_t e = 0; e < n; ++e) {
    const Eigen::Vector3d rq(c * q[e].x() - s * q[e].y(), s * q[e].x() + c * q[e].y(), q[e].z());
    // eq. 4 on the rotated edge: a rotation about z keeps |q_e|.
    const double mn = q_norm[e] * m[e].norm;
    const double cos_e = mn > 0 ? std::clamp(rq.dot(m[e].v) / mn, -1.0, 1.0) : 0.0;
    if (cos_e < 0) {  // S^θ ≥ 0 on every edge
      if (!full) return WalkPairScore{};
      accepted = false;
    }
    sum_cos += cos_e;
    // Σ_e |m_e − n_e|² / 2σ_e²
    exponent += (rq - m[e].v).squaredNorm() * m[e].inv_2sigma2;
    if (!full && exponent >= cutoff) return WalkPairScore{};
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
  std::array<double, kMaxWalkLength> qn{};
  std::array<MapEdge, kMaxWalkLength - 1> me;
  for (std::size_t e = 0; e < q.size(); ++e) {
    qn[e] = q[e].norm();
    me[e] = MakeMapEdge(m[e], m[e].norm(), options);
  }
  return ScoreEdges(q.data(), qn.data(), me.data(), q.size(), Window(options), true);
}

WalkPairScore ScoreWalkPair(const Walk& query, const Walk& map, const SimilarityOptions& options) {
  if (query.code != map.code || query.length < 2) return WalkPairScore{};
  const auto n = static_cast<std::size_t>(query.edges());
  return ScoreEdgeVectors(std::span<const Eigen::Vector3d>(query.vectors.data(), n),
                          std::span<const Eigen::Vector3d>(map.vectors.data(), n), options);
}

namespace {

// Two edges' sectors (6 bits: 3 each) against two others: bit b of row a
// is set when both of a's sectors are equal or adjacent on the circle to
// b's. 512 bytes, so the gate below is a lookup per two edges.
constexpr std::array<std::uint64_t, 64> MakeSectorPairTable() {
  std::array<std::uint64_t, 64> table{};
  for (std::uint32_t a = 0; a < 64; ++a) {
    for (std::uint32_t b = 0; b < 64; ++b) {
      bool near = true;
      for (std::uint32_t lane = 0; lane < 2; ++lane) {
        const std::uint32_t d = (((a >> (3 * lane)) & 7u) - ((b >> (3 * lane)) & 7u)) & 7u;
        if (d > 1u && d < 7u) near = false;
      }
      if (near) table[a] |= std::uint64_t{1} << b;
    }
  }
  return table;
}
constexpr std::array<std::uint64_t, 64> kSectorPairs = MakeSectorPairTable();

// Every edge's sector (3 bits each) equal or adjacent on the circle. Bits
// past the last edge are zero in both, and zero is near zero.
bool SectorsWithinOne(std::uint32_t a, std::uint32_t b, std::size_t edges) {
  for (std::size_t e = 0; e < edges; e += 2, a >>= 6, b >>= 6) {
    if (!((kSectorPairs[a & 63u] >> (b & 63u)) & 1u)) return false;
  }
  return true;
}

}  // namespace

namespace {

// A map walk's key and vectors, for a Walk and for a WalkRef.
bool SameCode(const Walk& m, const Walk& q) { return m.code == q.code; }
bool SameCode(const WalkRef& m, const Walk& q) { return m.length == q.length && m.code == q.code.value; }
// The map walk's edges, gathered (a WalkRef's steps carry their norms; a
// Walk's are computed).
void MapEdges(const Walk& m, std::size_t edges, const SimilarityOptions& options, MapEdge* out) {
  for (std::size_t e = 0; e < edges; ++e) out[e] = MakeMapEdge(m.vectors[e], m.vectors[e].norm(), options);
}
void MapEdges(const WalkRef& m, std::size_t edges, const SimilarityOptions& options, MapEdge* out) {
  for (std::size_t e = 0; e < edges; ++e) out[e] = MakeMapEdge(m.steps[e]->d, m.steps[e]->norm, options);
}

template <typename MapWalk>
NodeSimilarity ScoreNodeOver(const std::vector<Walk>& query_walks, const std::vector<MapWalk>& map_walks,
                             const SimilarityOptions& options, std::uint64_t max_code_hash) {
  NodeSimilarity out;
  if (query_walks.empty()) return out;
  std::size_t compared = 0;
  const Window window(options);
  const bool sector_gate = options.yaw_window_deg <= 20.0;
  // S(q, m) = 1/|W_q| Σ_{w ∈ W_q} max_{w' : key(w') = key(w)} S_w(w, w')   (eq. 6)
  double sum = 0, sum_theta = 0;
  std::array<double, kMaxWalkLength> qn{};
  // Each map walk's edges, gathered on its first comparison (a map walk of
  // a repeated code is compared with several query walks).
  constexpr std::size_t kRow = kMaxWalkLength - 1;
  thread_local std::vector<MapEdge> rows;
  thread_local std::vector<unsigned char> gathered;
  rows.resize(map_walks.size() * kRow);
  gathered.assign(map_walks.size(), 0);
  // Both lists are sorted by code hash: a merge, each query walk's search
  // going on from where the previous one's ended (from the start again
  // should a list come unsorted).
  auto from = map_walks.begin();
  std::uint64_t previous_hash = 0;
  for (const Walk& w : query_walks) {
    if (w.code_hash > max_code_hash) continue;  // past the map sketch's range
    ++compared;
    if (w.code_hash < previous_hash) from = map_walks.begin();
    previous_hash = w.code_hash;
    auto it = from;
    while (it != map_walks.end() && it->code_hash < w.code_hash) ++it;
    from = it;
    if (it == map_walks.end() || it->code_hash != w.code_hash || w.length < 2) continue;
    const auto edges = static_cast<std::size_t>(w.edges());
    for (std::size_t e = 0; e < edges; ++e) qn[e] = w.vectors[e].norm();
    WalkPairScore best;
    double best_log = std::numeric_limits<double>::infinity();  // −ln(best.score)
    for (; it != map_walks.end() && it->code_hash == w.code_hash; ++it) {
      if (!SameCode(*it, w)) continue;  // keys (L, S^C) must be equal
      // With the heading known (window ≤ 20°), a rotation within the window
      // plus edge noise moves a bearing by less than one 45° sector: a map
      // walk with an edge two or more sectors away is not scored.
      if (sector_gate && !SectorsWithinOne(w.sectors, it->sectors, edges)) continue;
      const auto k = static_cast<std::size_t>(it - map_walks.begin());
      MapEdge* m = rows.data() + k * kRow;
      if (!gathered[k]) {
        MapEdges(*it, edges, options, m);
        gathered[k] = 1;
      }
      // Any rotation leaves |q_e| unchanged, so |Rz q_e − m_e| ≥ ||q_e| − |m_e||
      // and S_w ≤ exp(−Σ_e (|q_e| − |m_e|)² / 2σ_e²): a map walk whose bound
      // cannot beat the best so far is not scored.
      if (best.score > 0) {
        double bound = 0;
        for (std::size_t e = 0; e < edges; ++e) {
          const double dn = qn[e] - m[e].norm;
          bound += dn * dn * m[e].inv_2sigma2;
        }
        if (bound >= best_log) continue;  // exp(−bound) ≤ best
      }
      const WalkPairScore s = ScoreEdges(w.vectors.data(), qn.data(), m, edges, window, false, best_log);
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
