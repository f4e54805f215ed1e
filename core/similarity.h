#pragma once
// Walk and node similarity (paper eqs. 4–6, DESIGN §5).
//
//   S^θ(m_e, n_e) = m_e·n_e / (|m_e| |n_e|)                         (eq. 4)
//   S(M, N) = 1/(R−1) Σ_e S^θ(m_e, n_e),  0 unless every S^θ ≥ 0     (eq. 5)
//   S_w(M, N) = S(M, N) · exp(−Σ_e |m_e − n_e|² / 2σ_e²)   (eq. 5 × metric)
//     (correction: eq. 5 alone is scale-invariant; the metric term tells a
//      2 m edge from an 8 m one.) σ_e² = σ_0² + (k_r·|n_e|)².
//   S(q, m) = 1/|W_q| Σ_{w ∈ W_q} max_{w' ∈ W_m, key(w') = key(w)} S_w  (eq. 6)
//     normalized by the query node's walk count, so map walks the query
//     cannot see cost nothing.
//
// W_q and W_m are bottom-k sketches (core/walks.h): each node keeps the
// walks whose sampling hash h is smallest, up to the cap. A dense map node
// keeps only h ≤ T_m (T_m: the hash of its cap-th walk, its descriptor
// bound, WalkIndex::DescriptorBound), so a query walk above T_m has no
// partner there whatever the place — counting it would score every dense
// node low for its density alone. Eq. 6 therefore runs over the hash range
// both sketches cover:
//
//   W_q(m) = {w ∈ W_q : h(w) ≤ T_m}
//   S(q, m) = 1/|W_q(m)| Σ_{w ∈ W_q(m)} max_{w' ∈ W_m, key(w') = key(w)} S_w   (0 if W_q(m) = ∅)
//
// — the bottom-k estimate of the same average over all walks (T_m = ∞, the
// plain eq. 6, when the map node has fewer walks than the cap). The map
// side then needs only its walks with h ≤ T_m, so the search for them skips
// every code that hashes above it (docs/PERFORMANCE.md "Eighth session").
//
// The heading is a prior, not the truth: before scoring, the query walk is
// rotated about z by the yaw that best aligns it to the map walk (2D
// Procrustes), clamped to ±yaw_window (a full circle when the heading is
// withheld). Root class equality and colour compatibility gate everything.

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "core/walks.h"

namespace oltsm::core {

struct SimilarityOptions {
  double sigma0_m = 0.5;         // σ_0: position noise of an edge
  double sigma_per_m = 0.05;     // k_r: range-dependent part
  double yaw_window_deg = 20.0;  // ≥ 180 = heading withheld
};

// eq. 4; 0 for a zero vector.
double EdgeCosine(const Eigen::Vector3d& m, const Eigen::Vector3d& n);

// Colours are compatible when equal or either is unknown ("").
bool ColoursCompatible(const std::string& a, const std::string& b);

struct WalkPairScore {
  bool accepted = false;    // every S^θ ≥ 0
  double s_theta = 0.0;     // S(M, N), eq. 5 (mean cosine)
  double metric = 0.0;      // exp(−Σ |m_e − n_e|² / 2σ_e²)
  double score = 0.0;       // s_theta × metric when accepted, else 0
  double yaw_rad = 0.0;     // rotation applied to the query edges
};

// Scores query edge vectors `q` against map edge vectors `m` (same count).
WalkPairScore ScoreEdgeVectors(std::span<const Eigen::Vector3d> q,
                               std::span<const Eigen::Vector3d> m, const SimilarityOptions& options);

// Scores two walks; not accepted unless their keys (L, S^C) are equal.
WalkPairScore ScoreWalkPair(const Walk& query, const Walk& map, const SimilarityOptions& options);

struct NodeSimilarity {
  double score = 0.0;    // eq. 6, [0, 1]
  double s_theta = 0.0;  // mean S(M, N) of the matched walk pairs
  int matched_walks = 0;
};

// eq. 6 over the query node's walks and the map node's walks (both as
// returned by EnumerateWalks: sorted by code hash).
NodeSimilarity ScoreNode(const std::vector<Walk>& query_walks, const std::vector<Walk>& map_walks,
                         const SimilarityOptions& options);
// The same with the map walks as WalkRefs (EnumerateMatchingWalkRefs).
// With `max_code_hash` (the map node's descriptor bound), eq. 6 runs over
// the query walks whose sampling hash is at most it — the hash range both
// bottom-k sketches cover — and averages over those (0 when none is).
NodeSimilarity ScoreNode(const std::vector<Walk>& query_walks, const std::vector<WalkRef>& map_walks,
                         const SimilarityOptions& options, std::uint64_t max_code_hash = ~std::uint64_t{0});

}  // namespace oltsm::core
