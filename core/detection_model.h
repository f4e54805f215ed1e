#pragma once
// Step 1 of mapping (DESIGN §3.1): every detection of a validated frame is
// moved into the heading-aligned robot frame M_t (through core/frames.h),
// classified (aliases, dynamic classes), filtered by score and range, and
// given a range-dependent covariance:
//
//   σ_z(z)   = z² · σ_d / (f · B)          stereo depth noise along the ray
//   σ_⊥(r)   = σ_ψ · r                      heading noise × range, horizontal, ⊥ the ray
//   Σ        = σ_0² I + σ_z² u uᵀ + σ_⊥² v vᵀ   (u ray, v horizontal ⊥ u)
//
// Defaults are a ZED2-class stereo camera (f = 700 px at HD720, B = 0.12 m,
// σ_d = 0.1 px) and a 3° heading noise; see docs/MAPPING.md.

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "core/frame.h"
#include "core/ids.h"
#include "core/map_settings.h"

namespace oltsm::core {

struct SensorNoise {
  double disparity_sigma_px = 0.1;  // σ_d
  double focal_px = 700.0;          // f
  double baseline_m = 0.12;         // B
  double floor_sigma_m = 0.05;      // σ_0, isotropic floor (centre of a box)
  double heading_sigma_deg = 3.0;   // σ_ψ, white heading noise of one frame
  double gate_sigmas = 3.0;         // S^D = gate_sigmas · σ(r)
};

// σ_z = z² σ_d / (f B), metres.
double StereoDepthSigma(double range_m, const SensorNoise& noise);

// Covariance of a point at `heading_p` (M_t, metres from the body) seen at
// `range_m`. `with_heading` adds the heading term σ_ψ·r (for gating against
// the map); without it, the sensor part only (for edges between objects
// co-observed in one frame, where the heading error is shared and enters
// through the vector's own length, see EdgeCovariance).
Eigen::Matrix3d ObservationCovariance(const Eigen::Vector3d& heading_p, double range_m,
                                      const SensorNoise& noise, bool with_heading);

// Covariance of d = p_b − p_a measured in one frame: the two sensor parts plus
// the shared heading error rotating d, σ_ψ·|d| horizontal ⊥ d.
Eigen::Matrix3d EdgeCovariance(const Eigen::Matrix3d& sensor_cov_a, const Eigen::Matrix3d& sensor_cov_b,
                               const Eigen::Vector3d& d, const SensorNoise& noise);

// The Euclidean gate S^D (metres) at `range_m`: gate_sigmas times the RMS
// of σ_0, σ_z(r) and σ_ψ·r. Grows with range, quadratically far away.
double EuclideanGate(double range_m, const SensorNoise& noise);

// One landmark detection in M_t.
struct Observation {
  std::size_t detection_index = 0;  // index into Frame::detections
  ClassId class_id;
  double score = 0.0;
  std::string colour;
  Eigen::Vector3d heading_p = Eigen::Vector3d::Zero();  // M_t, metres
  double range_m = 0.0;            // distance from the sensor
  Eigen::Matrix3d sensor_cov = Eigen::Matrix3d::Identity();  // without heading term
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();         // with heading term
  double gate_m = 0.0;             // S^D at range_m
};

struct ObservedFrame {
  Eigen::Matrix3d heading_R_body = Eigen::Matrix3d::Identity();
  std::vector<Observation> landmarks;
  std::vector<std::size_t> dynamic;  // detections of dynamic classes (reported, not mapped)
  std::vector<std::size_t> unknown;  // classes the map does not know
  std::size_t dropped_score = 0;
  std::size_t dropped_range = 0;
};

// Step 1 for a frame that passed ValidateFrame. Pure; never fails.
ObservedFrame ObserveFrame(const Frame& frame, const MapSettings& settings, const SensorNoise& noise);

}  // namespace oltsm::core
