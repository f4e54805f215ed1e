#pragma once
// Geometric verification (DESIGN §5 "Verification").
//
// Candidate pairs (a, b) — query node a, map node b — are consistent with
// (a′, b′) when the query vector a→a′, rotated by the yaw hypothesis ψ,
// matches the map vector b→b′ (from a local layout of the candidate region):
//
//   |Rz(ψ)(q_a′ − q_a) − (p_b′ − p_b)| ≤ τ(|p_b′ − p_b|),  τ(d) = τ_0 + k_τ·d
//
// with a ≠ a′, b ≠ b′, and never across components. The largest consistent
// set is the maximum clique of that graph (exact branch and bound up to
// ~40 pairs, greedy beyond) — the reference; the fast path is 1-point
// translation RANSAC per yaw hypothesis: t = p_b − Rz(ψ) q_a, inliers
// |p_b′ − Rz(ψ) q_a′ − t| ≤ τ/2. Yaw hypotheses cover ±yaw_window (or the full
// circle with the heading withheld); the winner is refined by least squares
// (2D Procrustes for ψ, mean for t). ≥ 3 inliers.

#include <Eigen/Core>
#include <vector>

#include "core/ids.h"

namespace oltsm::core {

struct Correspondence {
  int query_index = 0;
  NodeId node;
  ComponentId component;
  Eigen::Vector3d query_p = Eigen::Vector3d::Zero();  // in the query frame
  Eigen::Vector3d map_p = Eigen::Vector3d::Zero();    // in the region layout
  double weight = 1.0;                                // node similarity
};

struct VerificationOptions {
  double tol0_m = 0.8;            // τ_0
  double tol_per_m = 0.05;        // k_τ
  double yaw_window_deg = 20.0;   // ± around the heading; ≥ 180 = full circle
  double yaw_step_deg = 2.5;      // spacing of yaw hypotheses
  int min_inliers = 3;
  int exact_clique_max = 40;      // exact max clique up to this many pairs
};

// τ(d) = τ_0 + k_τ·d.
double ConsistencyTolerance(double distance_m, const VerificationOptions& options);

// Pairwise consistency under yaw ψ (radians, counter-clockwise).
bool PairsConsistent(const Correspondence& x, const Correspondence& y, double yaw_rad,
                     const VerificationOptions& options);

// The largest set of mutually consistent pairs under ψ: exact maximum clique
// when there are ≤ exact_clique_max pairs, greedy (by degree) beyond.
// Indices ascending.
std::vector<int> MaxConsistentSet(const std::vector<Correspondence>& pairs, double yaw_rad,
                                  const VerificationOptions& options);

// 1-point translation RANSAC under ψ: every pair in turn fixes t; the
// largest inlier set (weight-sum tie-break). Indices ascending.
std::vector<int> RansacTranslation(const std::vector<Correspondence>& pairs, double yaw_rad,
                                   const VerificationOptions& options);

struct VerificationResult {
  bool ok = false;                 // ≥ min_inliers
  std::vector<int> inliers;        // indices into the pairs
  double yaw_rad = 0.0;            // map_p = Rz(yaw) query_p + t
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  std::vector<double> residuals_m; // per inlier
  double rms_m = 0.0;
  // Covariance of (x, y, z, yaw) from the least-squares fit.
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Identity();
};

// The yaw hypotheses searched (radians): 0, ±step, … within ±window, or
// the full circle in steps when the window is ≥ 180°.
std::vector<double> YawHypotheses(const VerificationOptions& options);

// Searches yaw hypotheses centred on 0 within the window, keeps the largest
// set (RANSAC, or max clique when use_max_clique), refits by least squares
// and re-collects inliers under the refined pose.
VerificationResult Verify(const std::vector<Correspondence>& pairs,
                          const VerificationOptions& options, bool use_max_clique = false);

// Least-squares yaw (clamped to ±window) and translation over `inliers`.
VerificationResult FitYawTranslation(const std::vector<Correspondence>& pairs,
                                     const std::vector<int>& inliers,
                                     const VerificationOptions& options);

}  // namespace oltsm::core
