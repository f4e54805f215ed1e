#include "clients/eval/alignment.h"

#include <Eigen/Geometry>
#include <cmath>

namespace oltsm::eval {

Eigen::Vector3d RigidYaw::Apply(const Eigen::Vector3d& map_p) const {
  return Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) * map_p + t;
}

core::Result<RigidYaw> FitYawTranslation(const std::vector<Eigen::Vector3d>& map_points,
                                         const std::vector<Eigen::Vector3d>& world_points) {
  if (map_points.size() != world_points.size()) return core::InvalidArgument("point lists differ in length");
  const std::size_t n = map_points.size();
  if (n < 2) return core::FailedPrecondition("fewer than 2 associated nodes");
  Eigen::Vector3d m_mean = Eigen::Vector3d::Zero(), w_mean = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    m_mean += map_points[i];
    w_mean += world_points[i];
  }
  m_mean /= static_cast<double>(n);
  w_mean /= static_cast<double>(n);
  double sin_sum = 0.0, cos_sum = 0.0, spread = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d m = map_points[i] - m_mean, w = world_points[i] - w_mean;
    sin_sum += m.x() * w.y() - m.y() * w.x();
    cos_sum += m.x() * w.x() + m.y() * w.y();
    spread += m.head<2>().squaredNorm();
  }
  if (spread < 1e-6) return core::FailedPrecondition("map points coincide: yaw undetermined");
  RigidYaw fit;
  fit.yaw_rad = std::atan2(sin_sum, cos_sum);
  fit.t = w_mean - Eigen::AngleAxisd(fit.yaw_rad, Eigen::Vector3d::UnitZ()) * m_mean;
  fit.points = static_cast<int>(n);
  double sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) sq += (fit.Apply(map_points[i]) - world_points[i]).squaredNorm();
  fit.rmse_m = std::sqrt(sq / static_cast<double>(n));
  return fit;
}

}  // namespace oltsm::eval
