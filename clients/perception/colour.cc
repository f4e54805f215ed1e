#include "clients/perception/colour.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgcodecs.hpp>

#include "clients/perception/depth.h"
#include "clients/perception/file_text.h"

namespace oltsm::perception {

const std::vector<std::string>& Palette() {
  static const std::vector<std::string> kPalette = {"black", "blue", "brown", "green",
                                                    "grey",  "red",  "white", "yellow"};
  return kPalette;
}

namespace {

// Indices into Palette().
enum PaletteIndex { kBlack, kBlue, kBrown, kGreen, kGrey, kRed, kWhite, kYellow, kPaletteSize };

PaletteIndex PaletteIndexOf(double hue_deg, double saturation, double value) {
  if (value < 0.2) return kBlack;
  if (saturation < 0.2) return value >= 0.75 ? kWhite : kGrey;
  if (hue_deg < 15.0 || hue_deg >= 345.0) return kRed;
  if (hue_deg < 40.0) return kBrown;
  if (hue_deg < 75.0) return kYellow;
  if (hue_deg < 165.0) return kGreen;
  if (hue_deg < 300.0) return kBlue;
  return kRed;
}

}  // namespace

std::string PaletteName(double hue_deg, double saturation, double value) {
  return Palette()[PaletteIndexOf(hue_deg, saturation, value)];
}

core::Result<cv::Mat> LoadColourImage(const std::string& path) {
  auto bytes = ReadFileText(path, "colour image");
  if (!bytes.ok()) return bytes.status();
  cv::Mat bgr;
  try {
    const cv::Mat buf(1, static_cast<int>(bytes->size()), CV_8UC1, bytes->data());
    bgr = cv::imdecode(buf, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return core::InvalidArgument(path + ": cannot decode the colour image (" + e.err + ")");
  }
  if (bgr.empty()) return core::InvalidArgument(path + ": cannot decode the colour image");
  return bgr;
}

core::Result<Colour> DominantColour(const cv::Mat& bgr, const cv::Rect& roi_in, const cv::Mat* depth, double lo_m,
                                    double hi_m, int max_samples, std::string_view what) {
  if (bgr.type() != CV_8UC3) return core::InvalidArgument(std::string(what) + ": the colour image must be 8-bit BGR");
  const cv::Rect roi = roi_in & cv::Rect(0, 0, bgr.cols, bgr.rows);
  if (roi.area() <= 0) return core::FailedPrecondition(std::string(what) + ": the box lies outside the colour image");
  const int stride = std::max(
      1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(roi.area()) / std::max(1, max_samples)))));
  struct Tally {
    int n = 0;
    double r = 0, g = 0, b = 0;
  };
  std::array<Tally, kPaletteSize> votes{};
  int total = 0;
  for (int y = roi.y; y < roi.y + roi.height; y += stride) {
    const cv::Vec3b* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = roi.x; x < roi.x + roi.width; x += stride) {
      if (depth) {
        const double d = DepthAt(*depth, x, y);
        if (!(d >= lo_m && d <= hi_m)) continue;
      }
      const double b = row[x][0] / 255.0, g = row[x][1] / 255.0, r = row[x][2] / 255.0;
      // HSV: v = max, s = (max − min) / max, hue from the largest channel.
      const double mx = std::max({r, g, b}), mn = std::min({r, g, b}), c = mx - mn;
      const double s = mx > 0.0 ? c / mx : 0.0;
      double h = 0.0;
      if (c > 0.0) {
        if (mx == r) h = 60.0 * std::fmod((g - b) / c + 6.0, 6.0);
        else if (mx == g) h = 60.0 * ((b - r) / c + 2.0);
        else h = 60.0 * ((r - g) / c + 4.0);
      }
      Tally& t = votes[PaletteIndexOf(h, s, mx)];
      ++t.n;
      t.r += row[x][2], t.g += row[x][1], t.b += row[x][0];
      ++total;
    }
  }
  if (total == 0) {
    return core::FailedPrecondition(std::string(what) + ": no pixel of the box at the object's depth to take a colour from");
  }
  const auto best =
      std::max_element(votes.begin(), votes.end(), [](const Tally& a, const Tally& b) { return a.n < b.n; });
  Colour out;
  out.name = Palette()[static_cast<std::size_t>(best - votes.begin())];
  const Tally& t = *best;
  out.rgb = {static_cast<int>(std::lround(t.r / t.n)), static_cast<int>(std::lround(t.g / t.n)),
             static_cast<int>(std::lround(t.b / t.n))};
  out.fraction = static_cast<double>(t.n) / total;
  return out;
}

}  // namespace oltsm::perception
