#pragma once
// A 2D detector's output for one image (docs/PERCEPTION.md "Detector
// outputs"): Ultralytics results JSON (Results.to_json()/tojson(): a list of
// {"name", "class", "confidence", "box": {"x1", "y1", "x2", "y2"}}, extra
// keys such as "track_id" or "segments" ignored) or COCO detection results (a
// list of {"image_id", "category_id", "bbox": [x, y, w, h], "score"}, class
// names from the COCO 2017 category table). Boxes are in pixels of the
// detector's image, x right and y down, corners (x1, y1) top-left and
// (x2, y2) bottom-right.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::perception {

enum class DetectionFormat { kUltralytics, kCoco };

struct BoxDetection {
  std::string class_name;
  int class_id = -1;         // the detector's numeric class
  double score = 0.0;        // [0, 1]
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;  // pixels
};

struct DetectionsOptions {
  // COCO results may hold several images; pick this one. Required when the
  // file holds more than one image_id.
  std::optional<long long> image_id;
};

// Parses detector output; the format is recognised from the first element
// ("box" → Ultralytics, "bbox" → COCO); an empty list is no detections.
// InvalidArgument naming `source` and the JSON pointer of the fault: invalid
// JSON, a non-list top level, a missing or non-finite field, a score outside
// [0, 1], a box with x2 ≤ x1 or y2 ≤ y1, an unknown COCO category, mixed
// formats, several COCO images without `image_id`.
core::Result<std::vector<BoxDetection>> DetectionsFromJson(std::string_view text, std::string_view source,
                                                           const DetectionsOptions& options = {});

// Reads and parses `path`. NotFound when unreadable.
core::Result<std::vector<BoxDetection>> LoadDetections(const std::string& path, const DetectionsOptions& options = {});

// The COCO 2017 name of `category_id` (1 = "person" … 90 = "toothbrush"),
// spaces written as '_' so names match the map's class vocabulary
// ("fire_hydrant"); empty for an id COCO does not use.
std::string CocoCategoryName(int category_id);

}  // namespace oltsm::perception
