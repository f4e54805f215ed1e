#include "core/frames.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace oltsm::core {
namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
}  // namespace

double YawEnuFromCompassDeg(double heading_deg) { return (90.0 - heading_deg) * kDegToRad; }

double CompassDegFromYawEnu(double yaw_enu_rad) {
  double deg = std::fmod(90.0 - yaw_enu_rad * kRadToDeg, 360.0);
  if (deg < 0) deg += 360.0;
  return deg;
}

double WrapDeg180(double deg) {
  deg = std::fmod(deg, 360.0);
  if (deg <= -180.0) deg += 360.0;
  if (deg > 180.0) deg -= 360.0;
  return deg;
}

Eigen::Matrix3d HeadingRotationFromBody(const Attitude& attitude) {
  double roll = 0.0, pitch = 0.0, yaw = 0.0;
  if (attitude.enu_q_body) {
    // ZYX (yaw, pitch, roll) decomposition of enu_R_body.
    const Eigen::Matrix3d R = attitude.enu_q_body->normalized().toRotationMatrix();
    yaw = std::atan2(R(1, 0), R(0, 0));
    pitch = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
    roll = std::atan2(R(2, 1), R(2, 2));
  }
  if (attitude.compass_heading_deg) yaw = YawEnuFromCompassDeg(*attitude.compass_heading_deg);
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d HeadingPointFromCamera(const Eigen::Matrix3d& heading_R_body,
                                       const Extrinsics& extrinsics, const Eigen::Vector3d& cam_p) {
  const Eigen::Vector3d body_p = extrinsics.body_T_cam * cam_p;
  return heading_R_body * body_p;
}

Eigen::Matrix3d RotateCovariance(const Eigen::Matrix3d& R, const Eigen::Matrix3d& cov) {
  return R * cov * R.transpose();
}

Eigen::Vector3d PaperAlgorithm1Nwu(const Eigen::Vector3d& body_p, double heading_deg) {
  const double psi = -heading_deg * kDegToRad;
  return {std::cos(psi) * body_p.x() - std::sin(psi) * body_p.y(),
          std::sin(psi) * body_p.x() + std::cos(psi) * body_p.y(), body_p.z()};
}

Eigen::Vector3d EnuFromNwu(const Eigen::Vector3d& nwu_p) { return {-nwu_p.y(), nwu_p.x(), nwu_p.z()}; }

}  // namespace oltsm::core
