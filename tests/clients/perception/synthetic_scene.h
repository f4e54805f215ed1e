#pragma once
// Synthetic depth and colour images with known objects for the perception
// tests and the benchmark: fronto-parallel rectangles in front of a wall,
// seen by a pinhole camera (optionally distorted), depth z per pixel (REP
// 118) with the stereo noise σ_z = z²·σ_d/(f·B) added when asked.

#include <Eigen/Core>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "clients/perception/camera_model.h"
#include "clients/perception/detections.h"

namespace oltsm::perception::testing {

struct SceneObject {
  Eigen::Vector3d centre;  // centre of the front face, camera optical frame (m)
  double width = 0.5;      // metres, along x
  double height = 0.5;     // metres, along y
  cv::Vec3b bgr{0, 0, 255};
  std::string class_name = "chair";
};

struct Scene {
  cv::Mat depth;  // CV_32FC1 metres
  cv::Mat bgr;    // CV_8UC3
};

inline CameraModel TestCamera(int width = 1280, int height = 720, double f = 700.0) {
  CameraModel cam;
  cam.width = width;
  cam.height = height;
  cam.K = cv::Matx33d(f, 0, width / 2.0 - 0.5, 0, f, height / 2.0 - 0.5, 0, 0, 1);
  return cam;
}

// Renders `objects` before a wall at `wall_z`. `noise_sigma_d` > 0 adds
// stereo depth noise with disparity σ_d (pixels) and baseline 0.12 m.
inline Scene Render(const CameraModel& cam, double wall_z, cv::Vec3b wall_bgr, const std::vector<SceneObject>& objects,
                    double noise_sigma_d = 0.0, unsigned seed = 1) {
  Scene s;
  s.depth.create(cam.height, cam.width, CV_32FC1);
  s.bgr.create(cam.height, cam.width, CV_8UC3);
  // Each pixel's ray through the lens; OpenCV's inverse only when distorted.
  std::vector<cv::Point2d> rays;
  if (!cam.D.empty()) {
    std::vector<cv::Point2d> pixels;
    pixels.reserve(static_cast<std::size_t>(cam.width) * cam.height);
    for (int y = 0; y < cam.height; ++y) {
      for (int x = 0; x < cam.width; ++x) pixels.emplace_back(x, y);
    }
    cv::undistortPoints(pixels, rays, cv::Mat(cam.K), cv::Mat(cam.D), cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-10));
  }
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const cv::Point2d r = rays.empty() ? cv::Point2d((x - cam.K(0, 2)) / cam.fx(), (y - cam.K(1, 2)) / cam.fy())
                                         : rays[static_cast<std::size_t>(y) * cam.width + x];
      double z = wall_z;
      cv::Vec3b c = wall_bgr;
      for (const SceneObject& o : objects) {
        const double Z = o.centre.z();
        if (Z >= z) continue;
        if (std::abs(r.x * Z - o.centre.x()) <= o.width / 2 && std::abs(r.y * Z - o.centre.y()) <= o.height / 2) {
          z = Z;
          c = o.bgr;
        }
      }
      if (noise_sigma_d > 0.0) z += gauss(rng) * z * z * noise_sigma_d / (cam.fx() * 0.12);
      s.depth.ptr<float>(y)[x] = static_cast<float>(z);
      s.bgr.ptr<cv::Vec3b>(y)[x] = c;
    }
  }
  return s;
}

// The detector's box of `o` (box coordinates: pixel i covers [i, i + 1)),
// `scale` times the object's projected size, centred on its projection.
inline BoxDetection BoxOf(const CameraModel& cam, const SceneObject& o, double scale = 1.0, double score = 0.9) {
  std::vector<cv::Point3d> pts = {{o.centre.x(), o.centre.y(), o.centre.z()}};
  std::vector<cv::Point2d> px;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(cam.K),
                    cam.D.empty() ? cv::Mat() : cv::Mat(cam.D), px);
  const double hw = 0.5 * scale * o.width * cam.fx() / o.centre.z();
  const double hh = 0.5 * scale * o.height * cam.fy() / o.centre.z();
  BoxDetection d;
  d.class_name = o.class_name;
  d.score = score;
  d.x1 = px[0].x + 0.5 - hw, d.x2 = px[0].x + 0.5 + hw;
  d.y1 = px[0].y + 0.5 - hh, d.y2 = px[0].y + 0.5 + hh;
  return d;
}

// CV_16UC1 millimetres of a float-metre depth image (0 where invalid).
inline cv::Mat ToMillimetres(const cv::Mat& depth_m) {
  cv::Mat mm(depth_m.size(), CV_16UC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    for (int x = 0; x < depth_m.cols; ++x) {
      const float z = depth_m.at<float>(y, x);
      mm.at<std::uint16_t>(y, x) = std::isfinite(z) && z > 0 ? static_cast<std::uint16_t>(std::lround(z * 1000)) : 0;
    }
  }
  return mm;
}

}  // namespace oltsm::perception::testing
