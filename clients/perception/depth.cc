#include "clients/perception/depth.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "clients/perception/file_text.h"

namespace oltsm::perception {
namespace {

struct Run {
  int lo = 0, hi = 0;  // bins, inclusive
  int mass = 0;
};

}  // namespace

core::Status CheckDepthImage(const cv::Mat& depth, std::string_view source) {
  if (depth.empty()) return core::InvalidArgument(std::string(source) + ": empty depth image");
  if (depth.type() != CV_16UC1 && depth.type() != CV_32FC1) {
    return core::InvalidArgument(std::string(source) +
                                 ": a depth image must be 16-bit millimetres or 32-bit float metres, one channel "
                                 "(got OpenCV type " +
                                 std::to_string(depth.type()) + ", " + std::to_string(depth.channels()) +
                                 " channels)");
  }
  return core::Status::Ok();
}

core::Result<cv::Mat> LoadDepthImage(const std::string& path) {
  auto bytes = ReadFileText(path, "depth image");
  if (!bytes.ok()) return bytes.status();
  cv::Mat depth;
  try {
    const cv::Mat buf(1, static_cast<int>(bytes->size()), CV_8UC1, bytes->data());
    depth = cv::imdecode(buf, cv::IMREAD_UNCHANGED | cv::IMREAD_ANYDEPTH);
  } catch (const cv::Exception& e) {
    return core::InvalidArgument(path + ": cannot decode the depth image (" + e.err + ")");
  }
  if (depth.empty()) return core::InvalidArgument(path + ": cannot decode the depth image (not PNG, TIFF or EXR?)");
  OLTSM_RETURN_IF_ERROR(CheckDepthImage(depth, path));
  return depth;
}

core::Result<DepthEstimate> RobustDepth(const cv::Mat& depth, const cv::Rect& roi_in, const DepthClusterSettings& s,
                                        std::string_view what) {
  const cv::Rect roi = roi_in & cv::Rect(0, 0, depth.cols, depth.rows);
  if (roi.area() <= 0) return core::FailedPrecondition(std::string(what) + ": the box lies outside the depth image");
  // Grid sampling: stride t in both directions keeps ≤ ~max_samples pixels.
  const int stride = std::max(
      1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(roi.area()) / std::max(1, s.max_samples)))));
  DepthEstimate est;
  std::vector<float> z;
  z.reserve(static_cast<std::size_t>(roi.area() / (stride * stride) + roi.width + roi.height + 1));
  for (int y = roi.y; y < roi.y + roi.height; y += stride) {
    for (int x = roi.x; x < roi.x + roi.width; x += stride) {
      ++est.sampled;
      const double d = DepthAt(depth, x, y);
      if (d >= s.min_depth_m && d <= s.max_depth_m) z.push_back(static_cast<float>(d));
    }
  }
  est.valid = static_cast<int>(z.size());
  if (z.empty()) {
    return core::FailedPrecondition(std::string(what) + ": no valid depth in the box (" +
                                    std::to_string(est.sampled) + " pixels sampled, all NaN, zero or outside [" +
                                    std::to_string(s.min_depth_m) + ", " + std::to_string(s.max_depth_m) + "] m)");
  }

  // Log-depth histogram: bin(z) = ⌊ln(z / z_min) / ln(1 + bin_rel)⌋, so a bin
  // is bin_rel of its depth wide at every range.
  const double log_step = std::log1p(s.bin_rel);
  const int n_bins = static_cast<int>(std::ceil(std::log(s.max_depth_m / s.min_depth_m) / log_step)) + 1;
  auto bin_of = [&](float d) {
    return std::clamp(static_cast<int>(std::log(d / s.min_depth_m) / log_step), 0, n_bins - 1);
  };
  std::vector<int> counts(static_cast<std::size_t>(n_bins), 0);
  std::vector<int> bins(z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    bins[i] = bin_of(z[i]);
    ++counts[static_cast<std::size_t>(bins[i])];
  }
  const int occupied = std::max(2, static_cast<int>(std::ceil(s.occupied_fraction * est.valid)));

  // Runs of occupied bins, bridging ≤ gap_bins bins below the threshold.
  std::vector<Run> runs;
  for (int b = 0; b < n_bins; ++b) {
    if (counts[static_cast<std::size_t>(b)] < occupied) continue;
    if (!runs.empty() && b - runs.back().hi - 1 <= s.gap_bins) {
      for (int k = runs.back().hi + 1; k <= b; ++k) runs.back().mass += counts[static_cast<std::size_t>(k)];
      runs.back().hi = b;
    } else {
      runs.push_back({b, b, counts[static_cast<std::size_t>(b)]});
    }
  }
  Run chosen{0, n_bins - 1, est.valid};
  if (!runs.empty()) {
    const double dominant = s.min_cluster_fraction * est.valid;
    const auto nearest = std::find_if(runs.begin(), runs.end(), [&](const Run& r) { return r.mass >= dominant; });
    chosen = nearest != runs.end()
                 ? *nearest
                 : *std::max_element(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.mass < b.mass; });
  }
  std::vector<float> c;
  c.reserve(static_cast<std::size_t>(chosen.mass));
  for (std::size_t i = 0; i < z.size(); ++i) {
    if (bins[i] >= chosen.lo && bins[i] <= chosen.hi) c.push_back(z[i]);
  }
  est.in_cluster = static_cast<int>(c.size());
  est.lo_m = s.min_depth_m * std::exp(chosen.lo * log_step);
  est.hi_m = s.min_depth_m * std::exp((chosen.hi + 1) * log_step);
  std::sort(c.begin(), c.end());
  auto quantile = [&c](double q) {
    const double pos = q * static_cast<double>(c.size() - 1);
    const std::size_t i = static_cast<std::size_t>(pos);
    const double f = pos - static_cast<double>(i);
    return i + 1 < c.size() ? c[i] * (1.0 - f) + c[i + 1] * f : static_cast<double>(c[i]);
  };
  est.depth_m = quantile(0.5);
  est.near_m = quantile(0.1);
  est.far_m = quantile(0.9);
  // σ ≈ 1.4826 · median |z − median z|   (MAD of a Gaussian)
  std::vector<float> dev(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) dev[i] = std::abs(c[i] - static_cast<float>(est.depth_m));
  std::nth_element(dev.begin(), dev.begin() + static_cast<std::ptrdiff_t>(dev.size() / 2), dev.end());
  est.spread_m = 1.4826 * dev[dev.size() / 2];
  return est;
}

}  // namespace oltsm::perception
