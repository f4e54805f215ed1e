#include "core/detection_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace oltsm::core {
namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;

// Unit horizontal direction ⊥ to `d` (x east, y north); east if d is vertical.
Eigen::Vector3d HorizontalPerpendicular(const Eigen::Vector3d& d) {
  const Eigen::Vector2d h(d.x(), d.y());
  if (h.norm() < 1e-9) return Eigen::Vector3d::UnitX();
  return Eigen::Vector3d(-h.y(), h.x(), 0.0) / h.norm();
}
}  // namespace

double StereoDepthSigma(double range_m, const SensorNoise& noise) {
  // σ_z = z² · σ_d / (f · B)
  return range_m * range_m * noise.disparity_sigma_px / (noise.focal_px * noise.baseline_m);
}

Eigen::Matrix3d ObservationCovariance(const Eigen::Vector3d& heading_p, double range_m,
                                      const SensorNoise& noise, bool with_heading) {
  const double s0 = noise.floor_sigma_m;
  const double sz = StereoDepthSigma(range_m, noise);
  Eigen::Vector3d u = heading_p.norm() > 1e-9 ? Eigen::Vector3d(heading_p.normalized()) : Eigen::Vector3d::UnitX();
  // Σ = σ_0² I + σ_z² u uᵀ + σ_⊥² v vᵀ
  Eigen::Matrix3d cov = s0 * s0 * Eigen::Matrix3d::Identity() + sz * sz * u * u.transpose();
  if (with_heading) {
    const double sp = noise.heading_sigma_deg * kDegToRad * range_m;
    const Eigen::Vector3d v = HorizontalPerpendicular(heading_p);
    cov += sp * sp * v * v.transpose();
  }
  return cov;
}

Eigen::Matrix3d EdgeCovariance(const Eigen::Matrix3d& sensor_cov_a, const Eigen::Matrix3d& sensor_cov_b,
                               const Eigen::Vector3d& d, const SensorNoise& noise) {
  // Σ_d = Σ_a + Σ_b + (σ_ψ |d|)² v vᵀ, v horizontal ⊥ d.
  const double sp = noise.heading_sigma_deg * kDegToRad * d.norm();
  const Eigen::Vector3d v = HorizontalPerpendicular(d);
  return sensor_cov_a + sensor_cov_b + sp * sp * v * v.transpose();
}

double EuclideanGate(double range_m, const SensorNoise& noise) {
  // S^D(r) = k · sqrt(σ_0² + σ_z(r)² + (σ_ψ r)²)
  const double s0 = noise.floor_sigma_m;
  const double sz = StereoDepthSigma(range_m, noise);
  const double sp = noise.heading_sigma_deg * kDegToRad * range_m;
  return noise.gate_sigmas * std::sqrt(s0 * s0 + sz * sz + sp * sp);
}

ObservedFrame ObserveFrame(const Frame& frame, const MapSettings& settings, const SensorNoise& noise) {
  ObservedFrame out;
  out.heading_R_body = HeadingRotationFromBody(frame.attitude);
  const MappingThresholds& t = settings.thresholds;
  for (std::size_t i = 0; i < frame.detections.size(); ++i) {
    const Detection& det = frame.detections[i];
    if (settings.IsDynamic(det.class_name)) {
      out.dynamic.push_back(i);
      continue;
    }
    const ClassId cls = settings.Classify(det.class_name);
    if (!cls.valid()) {
      out.unknown.push_back(i);
      continue;
    }
    if (det.score < t.min_score) {
      ++out.dropped_score;
      continue;
    }
    // Range from the sensor: |cam_p| in the camera frame, |body_p| otherwise.
    Eigen::Vector3d heading_p;
    Eigen::Matrix3d heading_R_sensor;
    if (frame.detections_frame == SensorFrame::kCamera) {
      heading_p = HeadingPointFromCamera(out.heading_R_body, frame.extrinsics, det.centre);
      heading_R_sensor = out.heading_R_body * frame.extrinsics.body_T_cam.linear();
    } else {
      heading_p = out.heading_R_body * det.centre;
      heading_R_sensor = out.heading_R_body;
    }
    const double range = det.centre.norm();
    if (range < t.min_range_m || range > t.max_range_m) {
      ++out.dropped_range;
      continue;
    }
    Observation o;
    o.detection_index = i;
    o.class_id = cls;
    o.score = det.score;
    o.colour = det.colour;
    o.heading_p = heading_p;
    o.range_m = range;
    if (det.covariance) {
      // A detector's own covariance replaces the stereo model; the heading
      // term is still ours.
      o.sensor_cov = RotateCovariance(heading_R_sensor, *det.covariance);
      o.cov = o.sensor_cov + ObservationCovariance(heading_p, range, noise, true) -
              ObservationCovariance(heading_p, range, noise, false);
    } else {
      o.sensor_cov = ObservationCovariance(heading_p, range, noise, false);
      o.cov = ObservationCovariance(heading_p, range, noise, true);
    }
    o.gate_m = EuclideanGate(range, noise);
    out.landmarks.push_back(std::move(o));
  }
  return out;
}

}  // namespace oltsm::core
