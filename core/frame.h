#pragma once
// One frame a robot sends (DESIGN §6 wire shape, decoded by api/): its
// identity, stamp, attitude, extrinsics, optional odometry and detections.
// The wire message is not the domain model: this is the decoded value.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/frames.h"
#include "core/ids.h"
#include "core/map_settings.h"
#include "core/status.h"

namespace oltsm::core {

// Which frame a detection's centre is given in (Detection3DArray
// header.frame_id must name the body or the camera frame).
enum class SensorFrame { kBody, kCamera };

struct Detection {
  std::string class_name;            // detector class (results[0].hypothesis.class_id)
  double score = 0.0;                // results[0].hypothesis.score, [0, 1]
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // bbox.center.position
  std::optional<Eigen::Matrix3d> covariance;          // position block of results[0].pose.covariance
  std::string colour;                // palette name, optional
  std::optional<Eigen::Vector3d> size;  // bbox.size, optional
};

struct Frame {
  std::string robot_id;
  std::string boot_id;
  std::int64_t seq = 0;
  Stamp stamp;
  SensorFrame detections_frame = SensorFrame::kCamera;
  Attitude attitude;
  Extrinsics extrinsics;
  // The body's pose in the robot's odometry frame, when it has odometry; only
  // the delta between consecutive frames is used.
  std::optional<Eigen::Isometry3d> odom_T_body;
  std::vector<Detection> detections;
};

// InvalidArgument naming the field (JSON-pointer style, relative to the frame)
// when the frame cannot be used: empty ids, negative seq, no attitude, a
// non-finite number anywhere, a score outside [0, 1], an empty class, a
// non-unit or non-finite quaternion, a centre outside the map's valid range,
// a covariance that is not symmetric positive semi-definite. Defined with the
// mapping code (core/frame_validation.cc).
Status ValidateFrame(const Frame& frame, const MapSettings& settings);

}  // namespace oltsm::core
