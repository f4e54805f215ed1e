#pragma once
// Aligns each map component to the world with the MAPPING ground truth
// (DESIGN §7): the component's node layout against the true objects those
// nodes were associated to while the base session was mapped. The map is
// heading-aligned (ENU axes), so the fit is a yaw and a translation:
//
//   min_{ψ, t} Σ_i ‖ w_i − (Rz(ψ) · m_i + t) ‖²
//
// solved in closed form (2-D Kabsch/Umeyama without scale on x, y; the z
// offset is the mean difference): with centred points m̄_i, w̄_i,
//   ψ = atan2(Σ (m̄_x w̄_y − m̄_y w̄_x), Σ (m̄_x w̄_x + m̄_y w̄_y)),
//   t = w_mean − Rz(ψ) · m_mean.

#include <Eigen/Core>
#include <vector>

#include "core/status.h"

namespace oltsm::eval {

struct RigidYaw {
  double yaw_rad = 0.0;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double rmse_m = 0.0;  // residual of the fit over its points
  int points = 0;
  // world_p = Rz(yaw) · map_p + t
  Eigen::Vector3d Apply(const Eigen::Vector3d& map_p) const;
};

// The yaw + translation taking `map_points` onto `world_points` (same
// length, paired by index). FailedPrecondition with fewer than 2 pairs or
// when the map points are all at one place (the yaw is undetermined).
[[nodiscard]] core::Result<RigidYaw> FitYawTranslation(const std::vector<Eigen::Vector3d>& map_points,
                                                       const std::vector<Eigen::Vector3d>& world_points);

}  // namespace oltsm::eval
