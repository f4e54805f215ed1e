// ValidateFrame (declared in core/frame.h): a frame the mapper can use, or an
// InvalidArgument naming the first offending field.

#include <Eigen/Eigenvalues>
#include <cmath>
#include <string>

#include "core/frame.h"

namespace oltsm::core {
namespace {

// A centre beyond this multiple of the map's max range is not a detection
// but a unit or frame error (centres within it but outside the valid band are
// filtered out by step 1, not refused).
constexpr double kPlausibleRangeFactor = 5.0;

bool Finite(const Eigen::MatrixXd& m) { return m.allFinite(); }

}  // namespace

Status ValidateFrame(const Frame& frame, const MapSettings& settings) {
  if (frame.robot_id.empty()) return InvalidArgument("robot id must not be empty", "/robot_id");
  if (frame.boot_id.empty()) return InvalidArgument("boot id must not be empty", "/boot_id");
  if (frame.seq < 0) return InvalidArgument("seq must be >= 0", "/seq");
  if (frame.stamp.sec < 0 || frame.stamp.nanosec >= 1000000000u) {
    return InvalidArgument("stamp must have sec >= 0 and nanosec < 1e9", "/stamp");
  }
  const Attitude& a = frame.attitude;
  if (!a.compass_heading_deg && !a.enu_q_body) {
    return InvalidArgument("a compass heading or an orientation is required", "/compass_heading_deg");
  }
  if (a.compass_heading_deg && !std::isfinite(*a.compass_heading_deg)) {
    return InvalidArgument("heading must be finite", "/compass_heading_deg");
  }
  if (a.enu_q_body) {
    const Eigen::Vector4d q = a.enu_q_body->coeffs();
    if (!q.allFinite()) return InvalidArgument("orientation must be finite", "/orientation");
    if (std::abs(q.norm() - 1.0) > 1e-3) return InvalidArgument("orientation must be a unit quaternion", "/orientation");
  }
  if (!Finite(frame.extrinsics.body_T_cam.matrix())) {
    return InvalidArgument("extrinsics must be finite", "/extrinsics");
  }
  {
    const Eigen::Matrix3d R = frame.extrinsics.body_T_cam.linear();
    if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0) {
      return InvalidArgument("extrinsic rotation must be a proper rotation", "/extrinsics/transform/rotation");
    }
  }
  if (frame.odom_T_body && !Finite(frame.odom_T_body->matrix())) {
    return InvalidArgument("odometry must be finite", "/odometry");
  }
  const double max_centre = kPlausibleRangeFactor * settings.thresholds.max_range_m;
  for (std::size_t i = 0; i < frame.detections.size(); ++i) {
    const Detection& d = frame.detections[i];
    const std::string f = "/detections/" + std::to_string(i);
    if (d.class_name.empty()) return InvalidArgument("class must not be empty", f + "/class_id");
    if (!std::isfinite(d.score)) return InvalidArgument("score must be finite", f + "/score");
    if (d.score < 0.0 || d.score > 1.0) return InvalidArgument("score must be in [0, 1]", f + "/score");
    if (!d.centre.allFinite()) return InvalidArgument("centre must be finite", f + "/center");
    if (d.centre.norm() > max_centre) {
      return InvalidArgument("centre is outside the valid range (|c| <= " + std::to_string(max_centre) + " m)",
                             f + "/center");
    }
    if (frame.detections_frame == SensorFrame::kCamera && d.centre.z() <= 0.0) {
      return InvalidArgument("a camera-frame centre must be in front of the camera (z > 0)", f + "/center");
    }
    if (d.covariance) {
      const Eigen::Matrix3d& c = *d.covariance;
      if (!c.allFinite()) return InvalidArgument("covariance must be finite", f + "/covariance");
      if ((c - c.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1.0 + c.cwiseAbs().maxCoeff())) {
        return InvalidArgument("covariance must be symmetric", f + "/covariance");
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(c);
      if (es.eigenvalues().minCoeff() < -1e-12) {
        return InvalidArgument("covariance must be positive semi-definite", f + "/covariance");
      }
    }
    if (d.size && (!d.size->allFinite() || d.size->minCoeff() < 0)) {
      return InvalidArgument("size must be finite and >= 0", f + "/size");
    }
  }
  return Status::Ok();
}

}  // namespace oltsm::core
