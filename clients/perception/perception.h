#pragma once
// oltsm::perception — robot-side object extraction (issue 11, DESIGN §6
// "2D boxes + depth become centres on the robot"; docs/PERCEPTION.md): a
// detector's 2D box plus a registered depth image give the object's 3D
// centre in the camera optical frame C of core/frames.h, its covariance, a
// truncation flag and its dominant colour. Depends on core and OpenCV only;
// the server never links it. Every function here is pure: safe to call from
// several threads at once.

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "clients/perception/camera_model.h"
#include "clients/perception/colour.h"
#include "clients/perception/depth.h"
#include "clients/perception/detections.h"
#include "core/detection_model.h"
#include "core/frame.h"
#include "core/status.h"

namespace oltsm::perception {

// The stereo error model of DESIGN §7, σ_z = z²·σ_d / (f·B), with the
// defaults the map server's core uses (core::SensorNoise); f is the
// camera's fx, B the calibration's baseline when it has one.
struct StereoModel {
  double baseline_m = core::SensorNoise{}.baseline_m;
  double disparity_sigma_px = core::SensorNoise{}.disparity_sigma_px;
};

struct PerceptionSettings {
  // The shrunken box: its central `inner_fraction` of the width and height.
  double inner_fraction = 0.5;
  DepthClusterSettings depth;
  StereoModel stereo;
  // σ of the box centre, as a share of the box size (detector jitter), and
  // never below `min_pixel_sigma` pixels.
  double centre_sigma_fraction = 0.05;
  double min_pixel_sigma = 1.0;
  // A box within this many pixels of the image border is truncated: its
  // visible centre is not the object's. Its lateral σ is multiplied by
  // `truncated_lateral_scale` and its depth σ by `truncated_depth_scale`.
  double truncation_margin_px = 2.0;
  double truncated_lateral_scale = 3.0;
  double truncated_depth_scale = 1.5;
  int colour_max_samples = 2048;
};

struct PerceivedObject {
  BoxDetection detection;
  Eigen::Vector3d cam_p = Eigen::Vector3d::Zero();      // centre, camera optical frame, metres
  Eigen::Matrix3d cam_cov = Eigen::Matrix3d::Identity();  // its covariance, m²
  Eigen::Vector3d size = Eigen::Vector3d::Zero();        // box extent in C (x, y from the box; z near..far)
  DepthEstimate depth;
  bool truncated = false;
  std::optional<Colour> colour;  // when a colour image was given
};

// InvalidArgument naming the inputs unless the depth image (and the colour
// image, when given) have the calibration's size and supported types.
core::Status CheckFrameInputs(const CameraModel& camera, std::string_view camera_source, const cv::Mat& depth,
                              std::string_view depth_source, const cv::Mat* bgr, std::string_view bgr_source);

// One object from one box, for inputs that passed CheckFrameInputs:
//   (u, v)  = box centre (clipped to the image)
//   (x, y)  = undistort(u, v)                       normalized, C
//   z       = RobustDepth(shrunken box)             nearest dominant cluster
//   cam_p   = z · (x, y, 1)
//   σ_st    = z² · σ_d / (f_x · B)                   stereo model (DESIGN §7)
//   σ_z²    = σ_st² + σ_spread²                      σ_spread = 1.4826 · MAD
//   σ_x     = max(σ_min, k·w) / f_x,  σ_y = max(σ_min, k·h) / f_y
//   J       = ∂cam_p/∂(z, x, y) = [x z 0; y 0 z; 1 0 0]
//   cam_cov = J · diag(σ_z², σ_x², σ_y²) · Jᵀ
// InvalidArgument naming `what` when the box lies wholly outside the image;
// FailedPrecondition when it holds no valid depth.
core::Result<PerceivedObject> PerceiveBox(const CameraModel& camera, const cv::Mat& depth, const cv::Mat* bgr,
                                          const BoxDetection& box, const PerceptionSettings& settings,
                                          std::string_view what);

// PerceiveBox for every box; the i-th result belongs to boxes[i], named
// "<depth_source>: detection i (class)" in its errors.
std::vector<core::Result<PerceivedObject>> PerceiveBoxes(const CameraModel& camera, const cv::Mat& depth,
                                                         const cv::Mat* bgr, const std::vector<BoxDetection>& boxes,
                                                         const PerceptionSettings& settings,
                                                         std::string_view depth_source);

// The detection as the map's frames carry it (camera frame): class, score,
// centre, covariance, size and the colour's palette name.
core::Detection ToCoreDetection(const PerceivedObject& object);

}  // namespace oltsm::perception
