#pragma once
// The dominant colour of a box (docs/PERCEPTION.md "Colour"): each sampled
// pixel is named by its HSV value with the map's palette (black, blue,
// brown, green, grey, red, white, yellow — the names the dataset and the map
// use), the most frequent name wins, and its RGB is the mean of the pixels
// that voted for it.

#include <opencv2/core.hpp>

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::perception {

struct Colour {
  std::string name;                  // a palette name
  std::array<int, 3> rgb = {0, 0, 0};  // 0–255, mean of the winning pixels
  double fraction = 0.0;             // share of the voting pixels with that name
};

// The palette, sorted by name.
const std::vector<std::string>& Palette();

// The palette name of one colour, hue in degrees [0, 360), saturation and
// value in [0, 1]:
//   v < 0.2 → black; s < 0.2 → white (v ≥ 0.75) or grey;
//   hue [345, 15) red, [15, 40) brown, [40, 75) yellow, [75, 165) green,
//   [165, 300) blue, [300, 345) red (magenta and pink read as red).
std::string PaletteName(double hue_deg, double saturation, double value);

// Reads an 8-bit colour image (PNG, JPEG, …) as BGR. NotFound when the file
// is missing; InvalidArgument when it cannot be decoded.
core::Result<cv::Mat> LoadColourImage(const std::string& path);

// The dominant colour of `bgr` (CV_8UC3, BGR order) inside `roi`, sampled on
// a grid down to about `max_samples` pixels. When `depth` is given (same
// size), only pixels whose depth lies in [lo_m, hi_m] vote, so the wall
// behind the object does not. FailedPrecondition naming `what` when no pixel
// votes; InvalidArgument when the image is not 8-bit BGR.
core::Result<Colour> DominantColour(const cv::Mat& bgr, const cv::Rect& roi, const cv::Mat* depth, double lo_m,
                                    double hi_m, int max_samples, std::string_view what);

}  // namespace oltsm::perception
