#include "core/edge_refinement.h"

#include <Eigen/Dense>
#include <cmath>

namespace oltsm::core {

double EdgeMahalanobis(const Edge& edge, const Eigen::Vector3d& m_ij, const Eigen::Matrix3d& cov_m) {
  const Eigen::Vector3d r = m_ij - edge.d;
  const Eigen::Matrix3d S = edge.cov + cov_m;
  return std::sqrt(std::max(0.0, r.dot(S.ldlt().solve(r))));
}

RefineOutcome RefineEdge(Edge& edge, NodeId from, const Eigen::Vector3d& measured, const Eigen::Matrix3d& cov,
                         double sigmas) {
  // Orient the measurement i → j.
  const Eigen::Vector3d m = from == edge.i ? measured : Eigen::Vector3d(-measured);
  if (EdgeMahalanobis(edge, m, cov) > sigmas) {
    ++edge.rejected;
    return RefineOutcome::kRejected;
  }
  // Σ' = (Σ_d⁻¹ + Σ_m⁻¹)⁻¹,  d' = Σ' (Σ_d⁻¹ d + Σ_m⁻¹ m)
  const Eigen::Matrix3d wd = edge.cov.inverse();
  const Eigen::Matrix3d wm = cov.inverse();
  const Eigen::Matrix3d post = (wd + wm).inverse();
  edge.d = post * (wd * edge.d + wm * m);
  edge.cov = 0.5 * (post + post.transpose());
  ++edge.n_obs;
  return RefineOutcome::kRefined;
}

}  // namespace oltsm::core
