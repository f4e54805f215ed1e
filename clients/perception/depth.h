#pragma once
// Depth images and the robust depth of a box (docs/PERCEPTION.md "Depth").
// A depth image is registered pixel for pixel to the detector's image and
// holds z along the optical axis (REP 118): CV_16UC1 in millimetres (0 = no
// depth) or CV_32FC1 in metres (NaN, ±inf and ≤ 0 = no depth).

#include <opencv2/core.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include "core/status.h"

namespace oltsm::perception {

// InvalidArgument naming `source` unless `depth` is a non-empty single-channel
// CV_16UC1 or CV_32FC1 image.
core::Status CheckDepthImage(const cv::Mat& depth, std::string_view source);

// Reads a 16-bit PNG (millimetres) or a 32-bit float TIFF/EXR (metres).
// NotFound when the file is missing; InvalidArgument when it cannot be
// decoded or is not one of the two depth types.
core::Result<cv::Mat> LoadDepthImage(const std::string& path);

struct DepthClusterSettings {
  double min_depth_m = 0.1;          // depths outside [min, max] are invalid
  double max_depth_m = 30.0;
  double bin_rel = 0.01;             // log-depth histogram bin: 1 % of depth
  int gap_bins = 2;                  // empty bins a cluster may bridge
  double occupied_fraction = 0.005;  // a bin is occupied with ≥ this share of samples (and ≥ 2)
  double min_cluster_fraction = 0.15;  // a dominant cluster holds ≥ this share of valid samples
  int max_samples = 4096;            // the box is sampled on a grid down to about this many pixels
};

struct DepthEstimate {
  double depth_m = 0.0;    // median z of the chosen cluster
  double spread_m = 0.0;   // 1.4826 · MAD of the cluster (σ of a Gaussian)
  double near_m = 0.0;     // 10th and 90th percentiles of the cluster
  double far_m = 0.0;
  double lo_m = 0.0;       // the cluster's histogram bounds (pixels inside are the object's)
  double hi_m = 0.0;
  int sampled = 0;         // pixels looked at
  int valid = 0;           // of which with a valid depth
  int in_cluster = 0;      // of which in the chosen cluster
};

// The nearest dominant depth cluster of the pixels of `roi` (clipped to the
// image): valid depths are binned on a log scale (bin width bin_rel); runs of
// occupied bins, bridging up to gap_bins empty ones, are clusters; among the
// clusters holding ≥ min_cluster_fraction of the valid samples the nearest
// wins (the largest when none does; all samples when no bin is occupied).
// FailedPrecondition naming `what` when the box has no valid depth (all
// NaN, zero or out of range) or lies outside the image.
core::Result<DepthEstimate> RobustDepth(const cv::Mat& depth, const cv::Rect& roi, const DepthClusterSettings& settings,
                                        std::string_view what);

// The depth (metres) of pixel (x, y), NaN when invalid. No bounds check.
inline double DepthAt(const cv::Mat& depth, int x, int y) {
  if (depth.type() == CV_16UC1) {
    const std::uint16_t mm = depth.at<std::uint16_t>(y, x);
    return mm == 0 ? std::numeric_limits<double>::quiet_NaN() : mm * 1e-3;
  }
  const float m = depth.at<float>(y, x);
  return std::isfinite(m) && m > 0.0f ? static_cast<double>(m) : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace oltsm::perception
