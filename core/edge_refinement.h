#pragma once
// Edge refinement (DESIGN §1): re-observing both ends of an edge refines d_ij
// by an inverse-variance weighted mean; an observation beyond 3σ is rejected
// and counted.
//
//   innovation  r = m − d,  S = Σ_d + Σ_m,  rejected if rᵀ S⁻¹ r > 3²
//   Σ' = (Σ_d⁻¹ + Σ_m⁻¹)⁻¹,   d' = Σ' (Σ_d⁻¹ d + Σ_m⁻¹ m)

#include <Eigen/Core>

#include "core/graph.h"

namespace oltsm::core {

enum class RefineOutcome { kRefined, kRejected };

// The Mahalanobis distance of a measurement m (with covariance cov_m) to
// the edge's vector, both oriented i → j.
double EdgeMahalanobis(const Edge& edge, const Eigen::Vector3d& m_ij, const Eigen::Matrix3d& cov_m);

// Refines `edge` in place with a measurement of p_to − p_from. Increments
// n_obs when refined, `rejected` when beyond `sigmas` (default 3σ).
RefineOutcome RefineEdge(Edge& edge, NodeId from, const Eigen::Vector3d& measured,
                         const Eigen::Matrix3d& cov, double sigmas = 3.0);

}  // namespace oltsm::core
