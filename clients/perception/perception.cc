#include "clients/perception/perception.h"

#include <algorithm>
#include <cmath>

namespace oltsm::perception {
namespace {

std::string SizeText(int w, int h) { return std::to_string(w) + "×" + std::to_string(h); }

}  // namespace

core::Status CheckFrameInputs(const CameraModel& camera, std::string_view camera_source, const cv::Mat& depth,
                              std::string_view depth_source, const cv::Mat* bgr, std::string_view bgr_source) {
  OLTSM_RETURN_IF_ERROR(CheckDepthImage(depth, depth_source));
  if (depth.cols != camera.width || depth.rows != camera.height) {
    return core::InvalidArgument(std::string(depth_source) + ": depth image is " + SizeText(depth.cols, depth.rows) +
                                 " but the calibration " + std::string(camera_source) + " is " +
                                 SizeText(camera.width, camera.height));
  }
  if (bgr) {
    if (bgr->type() != CV_8UC3) {
      return core::InvalidArgument(std::string(bgr_source) + ": the colour image must be 8-bit, 3 channels");
    }
    if (bgr->cols != camera.width || bgr->rows != camera.height) {
      return core::InvalidArgument(std::string(bgr_source) + ": colour image is " + SizeText(bgr->cols, bgr->rows) +
                                   " but the calibration " + std::string(camera_source) + " is " +
                                   SizeText(camera.width, camera.height));
    }
  }
  return core::Status::Ok();
}

core::Result<PerceivedObject> PerceiveBox(const CameraModel& camera, const cv::Mat& depth, const cv::Mat* bgr,
                                          const BoxDetection& box, const PerceptionSettings& s,
                                          std::string_view what) {
  const double W = camera.width, H = camera.height;
  if (!(std::isfinite(box.x1) && std::isfinite(box.y1) && std::isfinite(box.x2) && std::isfinite(box.y2)) ||
      !(box.x2 > box.x1 && box.y2 > box.y1)) {
    return core::InvalidArgument(std::string(what) + ": the box is empty or not finite");
  }
  if (box.x2 <= 0.0 || box.y2 <= 0.0 || box.x1 >= W || box.y1 >= H) {
    return core::InvalidArgument(std::string(what) + ": the box [" + std::to_string(box.x1) + ", " +
                                 std::to_string(box.y1) + ", " + std::to_string(box.x2) + ", " +
                                 std::to_string(box.y2) + "] lies outside the " + SizeText(camera.width, camera.height) +
                                 " image");
  }
  PerceivedObject obj;
  obj.detection = box;
  // Truncated: the box touches (or passes) the border within the margin.
  const double m = s.truncation_margin_px;
  obj.truncated = box.x1 <= m || box.y1 <= m || box.x2 >= W - m || box.y2 >= H - m;
  // The visible part of the box.
  const double x1 = std::max(0.0, box.x1), y1 = std::max(0.0, box.y1);
  const double x2 = std::min(W, box.x2), y2 = std::min(H, box.y2);
  const double w = x2 - x1, h = y2 - y1;
  const double u = 0.5 * (x1 + x2), v = 0.5 * (y1 + y2);  // box coordinates

  // Shrunken box: the central inner_fraction of each side, at least a pixel
  // (pixel i covers [i, i + 1) in box coordinates).
  const double f = std::clamp(s.inner_fraction, 0.0, 1.0);
  const int ix1 = static_cast<int>(std::floor(u - 0.5 * f * w)), iy1 = static_cast<int>(std::floor(v - 0.5 * f * h));
  const int ix2 = std::max(ix1 + 1, static_cast<int>(std::ceil(u + 0.5 * f * w)));
  const int iy2 = std::max(iy1 + 1, static_cast<int>(std::ceil(v + 0.5 * f * h)));
  const cv::Rect inner(ix1, iy1, ix2 - ix1, iy2 - iy1);
  auto est = RobustDepth(depth, inner, s.depth, what);
  if (!est.ok()) return est.status();
  obj.depth = *est;
  const double z = est->depth_m;

  // Back-projection in C: cam_p = z · (x, y, 1), (x, y) = undistort(u, v).
  // Boxes (COCO, Ultralytics) put pixel i on [i, i + 1): [0, W] is the whole
  // image; K puts pixel i's centre at i. Hence the half-pixel shift.
  const cv::Point2d n = UndistortPixel(camera, {u - 0.5, v - 0.5});
  obj.cam_p = Eigen::Vector3d(z * n.x, z * n.y, z);

  // σ_st = z²·σ_d/(f·B); σ_z² = σ_st² + σ_spread²
  const double baseline = camera.baseline_m.value_or(s.stereo.baseline_m);
  const double sigma_st = z * z * s.stereo.disparity_sigma_px / (camera.fx() * baseline);
  double sigma_z = std::sqrt(sigma_st * sigma_st + est->spread_m * est->spread_m);
  double sigma_u = std::max(s.min_pixel_sigma, s.centre_sigma_fraction * w);
  double sigma_v = std::max(s.min_pixel_sigma, s.centre_sigma_fraction * h);
  if (obj.truncated) {
    sigma_u *= s.truncated_lateral_scale;
    sigma_v *= s.truncated_lateral_scale;
    sigma_z *= s.truncated_depth_scale;
  }
  const double sigma_x = sigma_u / camera.fx(), sigma_y = sigma_v / camera.fy();
  // J = ∂(z·x, z·y, z)/∂(z, x, y);  Σ = J diag(σ_z², σ_x², σ_y²) Jᵀ
  Eigen::Matrix3d J;
  J << n.x, z, 0.0, n.y, 0.0, z, 1.0, 0.0, 0.0;
  const Eigen::Vector3d var(sigma_z * sigma_z, sigma_x * sigma_x, sigma_y * sigma_y);
  obj.cam_cov = J * var.asDiagonal() * J.transpose();
  obj.cam_cov = 0.5 * (obj.cam_cov + obj.cam_cov.transpose());

  // Extent: the box at depth z, and the cluster's depth range.
  obj.size = Eigen::Vector3d(w * z / camera.fx(), h * z / camera.fy(), std::max(0.0, est->far_m - est->near_m));

  if (bgr) {
    auto colour = DominantColour(*bgr, inner, &depth, est->lo_m, est->hi_m, s.colour_max_samples, what);
    if (colour.ok()) obj.colour = std::move(*colour);
  }
  return obj;
}

std::vector<core::Result<PerceivedObject>> PerceiveBoxes(const CameraModel& camera, const cv::Mat& depth,
                                                         const cv::Mat* bgr, const std::vector<BoxDetection>& boxes,
                                                         const PerceptionSettings& settings,
                                                         std::string_view depth_source) {
  std::vector<core::Result<PerceivedObject>> out;
  out.reserve(boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const std::string what =
        std::string(depth_source) + ": detection " + std::to_string(i) + " (" + boxes[i].class_name + ")";
    out.push_back(PerceiveBox(camera, depth, bgr, boxes[i], settings, what));
  }
  return out;
}

core::Detection ToCoreDetection(const PerceivedObject& object) {
  core::Detection d;
  d.class_name = object.detection.class_name;
  d.score = object.detection.score;
  d.centre = object.cam_p;
  d.covariance = object.cam_cov;
  d.size = object.size;
  if (object.colour) d.colour = object.colour->name;
  return d;
}

}  // namespace oltsm::perception
