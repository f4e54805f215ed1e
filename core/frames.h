#pragma once
// Coordinate frames (DESIGN §2), written exactly once. Every other file goes
// through these functions; none re-derives a rotation.
//
//   Camera C : OpenCV optical — x right, y down, z forward.
//   Body   B : REP-103 — x forward, y left, z up.
//   Heading-aligned robot frame M_t : origin at the body at time t, axes ENU
//              (x east, y north, z up), north = the map's north reference.
//
//   body_p    = body_T_cam · cam_p             (B = R·C + T, TransformStamped
//                                               header = body, child = camera)
//   heading_p = heading_R_body · body_p        (M = R_enu_body · B)
//   heading_R_body = Rz(yaw_enu) · Ry(pitch) · Rx(roll),
//   yaw_enu = 90° − compass_heading_deg        (heading clockwise from north)

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>

namespace oltsm::core {

// The camera's pose in the body: body_p = body_T_cam * cam_p.
struct Extrinsics {
  Eigen::Isometry3d body_T_cam = Eigen::Isometry3d::Identity();
};

// What a frame says about the body's attitude. At least one is set.
struct Attitude {
  // Degrees clockwise from north (0 = north, 90 = east).
  std::optional<double> compass_heading_deg;
  // The body's orientation in ENU, yaw referenced to the map's north.
  std::optional<Eigen::Quaterniond> enu_q_body;
};

// yaw_enu (radians, counter-clockwise from east) of a compass heading.
double YawEnuFromCompassDeg(double heading_deg);
// Compass heading (degrees clockwise from north, [0, 360)) of an ENU yaw.
double CompassDegFromYawEnu(double yaw_enu_rad);
// Wraps an angle in degrees to (−180, 180].
double WrapDeg180(double deg);

// heading_R_body: roll and pitch from the orientation when given (gravity
// makes them reliable), otherwise level; yaw from the compass heading when
// given, otherwise from the orientation. Identity yaw if neither is set.
Eigen::Matrix3d HeadingRotationFromBody(const Attitude& attitude);

// heading_p of a point given in the camera frame.
Eigen::Vector3d HeadingPointFromCamera(const Eigen::Matrix3d& heading_R_body,
                                       const Extrinsics& extrinsics, const Eigen::Vector3d& cam_p);

// Rotates a 3×3 covariance from `from` to `to` frame: Σ' = R Σ Rᵀ.
Eigen::Matrix3d RotateCovariance(const Eigen::Matrix3d& R, const Eigen::Matrix3d& cov);

// The paper's Algorithm 1, in the frame its formulas actually use: north-west-
// up (its text says NED; for an x-forward, y-left body the formulas give NWU).
// With ψ = yaw in NWU (counter-clockwise from north = −heading):
//   x_nwu = cos ψ · x_b − sin ψ · y_b,   y_nwu = sin ψ · x_b + cos ψ · y_b,  z_nwu = z_b
// Level body only. Kept as the reference the ENU path is tested against.
Eigen::Vector3d PaperAlgorithm1Nwu(const Eigen::Vector3d& body_p, double heading_deg);
// x_enu = −y_nwu,  y_enu = x_nwu,  z_enu = z_nwu.
Eigen::Vector3d EnuFromNwu(const Eigen::Vector3d& nwu_p);

}  // namespace oltsm::core
