#pragma once
// The camera a robot's detector looks through (docs/PERCEPTION.md "Camera
// models"): pinhole intrinsics K, lens distortion and image size, read from a
// ROS 2 sensor_msgs/CameraInfo-shaped JSON, an OpenCV FileStorage calibration
// YAML (camera_matrix / distortion_coefficients as !!opencv-matrix), or a ROS
// camera_calibration_parsers YAML (camera_matrix: {rows, cols, data}).
// Pixels are in the image the detector saw; rays come out in the camera
// optical frame C of core/frames.h (x right, y down, z forward).

#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::perception {

enum class DistortionModel {
  kNone,                // no distortion
  kPlumbBob,            // k1 k2 p1 p2 k3 (ROS "plumb_bob", OpenCV 4/5/8/12/14 coefficients)
  kRationalPolynomial,  // k1 k2 p1 p2 k3 k4 k5 k6 (ROS "rational_polynomial")
  kEquidistant,         // k1 k2 k3 k4 (ROS "equidistant", OpenCV fisheye)
};

struct CameraModel {
  int width = 0;
  int height = 0;
  cv::Matx33d K = cv::Matx33d::eye();  // [fx 0 cx; 0 fy cy; 0 0 1]
  DistortionModel distortion = DistortionModel::kNone;
  std::vector<double> D;               // coefficients in OpenCV order
  // Stereo baseline B (metres) when the calibration states it (ROS P[3] =
  // −fx·B of a right camera); otherwise unset and the stereo model's default
  // applies.
  std::optional<double> baseline_m;
  std::string frame_id;                // header.frame_id when given

  double fx() const { return K(0, 0); }
  double fy() const { return K(1, 1); }
};

// Checks a model: positive size and focal lengths, principal point inside the
// image, finite numbers, the coefficient count of its distortion model.
// InvalidArgument naming `source` and the field.
core::Status ValidateCameraModel(const CameraModel& camera, std::string_view source);

// Parses a sensor_msgs/CameraInfo as JSON (ROS 2 lower-case fields "height",
// "width", "distortion_model", "d", "k", "p"; "header", "r", "binning_x",
// "binning_y", "roi" accepted and ignored; ROS 1 upper-case "D", "K", "R", "P"
// accepted too). InvalidArgument naming `source` and the JSON pointer.
core::Result<CameraModel> CameraModelFromCameraInfoJson(std::string_view text, std::string_view source);

// Parses an OpenCV FileStorage YAML (camera_matrix, distortion_coefficients,
// image_width, image_height; the "%YAML:1.0" line optional) or a ROS
// calibration YAML (same keys with {rows, cols, data} matrices,
// distortion_model, projection_matrix). InvalidArgument naming `source`.
core::Result<CameraModel> CameraModelFromYaml(std::string_view text, std::string_view source);

// Reads `path`: ".json" as CameraInfo JSON, ".yaml"/".yml" as YAML.
// NotFound when the file cannot be read; InvalidArgument otherwise.
core::Result<CameraModel> LoadCameraModel(const std::string& path);

// The normalized image coordinates (x/z, y/z) of pixel (u, v): the pixel
// undistorted through the model (iterative inverse of OpenCV's distortion).
cv::Point2d UndistortPixel(const CameraModel& camera, cv::Point2d pixel);

}  // namespace oltsm::perception
