#include "clients/perception/detections.h"

#include <array>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "clients/perception/file_text.h"

namespace oltsm::perception {
namespace {

using core::InvalidArgument;
using nlohmann::json;

std::string Prefix(std::string_view source) { return std::string(source) + ": "; }

// A finite number at obj[key]; InvalidArgument naming pointer/key otherwise.
core::Result<double> Finite(const json& obj, const char* key, const std::string& pointer, std::string_view source) {
  if (!obj.contains(key)) return InvalidArgument(Prefix(source) + "required field missing", pointer + "/" + key);
  const json& v = obj[key];
  if (!v.is_number()) return InvalidArgument(Prefix(source) + "must be a number", pointer + "/" + key);
  const double d = v.get<double>();
  if (!std::isfinite(d)) return InvalidArgument(Prefix(source) + "must be finite", pointer + "/" + key);
  return d;
}

core::Status CheckScoreAndBox(const BoxDetection& d, const std::string& score_field, const std::string& box_field,
                              std::string_view source) {
  if (d.score < 0.0 || d.score > 1.0) {
    return InvalidArgument(Prefix(source) + "score must be in [0, 1] (got " + std::to_string(d.score) + ")",
                           score_field);
  }
  if (!(d.x2 > d.x1) || !(d.y2 > d.y1)) {
    return InvalidArgument(Prefix(source) + "empty box (x2 must exceed x1 and y2 exceed y1)", box_field);
  }
  return core::Status::Ok();
}

core::Result<BoxDetection> FromUltralytics(const json& e, const std::string& pointer, std::string_view source) {
  BoxDetection d;
  if (!e.contains("name") || !e["name"].is_string() || e["name"].get<std::string>().empty()) {
    return InvalidArgument(Prefix(source) + "a non-empty class name is required", pointer + "/name");
  }
  d.class_name = e["name"].get<std::string>();
  if (e.contains("class")) {
    if (!e["class"].is_number_integer()) return InvalidArgument(Prefix(source) + "must be an integer", pointer + "/class");
    d.class_id = e["class"].get<int>();
  }
  auto score = Finite(e, "confidence", pointer, source);
  if (!score.ok()) return score.status();
  d.score = *score;
  if (!e.contains("box") || !e["box"].is_object()) {
    return InvalidArgument(Prefix(source) + "box {x1, y1, x2, y2} is required", pointer + "/box");
  }
  const json& b = e["box"];
  const std::string bp = pointer + "/box";
  auto x1 = Finite(b, "x1", bp, source), y1 = Finite(b, "y1", bp, source), x2 = Finite(b, "x2", bp, source),
       y2 = Finite(b, "y2", bp, source);
  for (const auto* r : {&x1, &y1, &x2, &y2}) {
    if (!r->ok()) return r->status();
  }
  d.x1 = *x1, d.y1 = *y1, d.x2 = *x2, d.y2 = *y2;
  OLTSM_RETURN_IF_ERROR(CheckScoreAndBox(d, pointer + "/confidence", bp, source));
  return d;
}

core::Result<BoxDetection> FromCoco(const json& e, const std::string& pointer, std::string_view source) {
  BoxDetection d;
  if (!e.contains("category_id") || !e["category_id"].is_number_integer()) {
    return InvalidArgument(Prefix(source) + "an integer category_id is required", pointer + "/category_id");
  }
  d.class_id = e["category_id"].get<int>();
  d.class_name = CocoCategoryName(d.class_id);
  if (d.class_name.empty()) {
    return InvalidArgument(Prefix(source) + "unknown COCO category " + std::to_string(d.class_id),
                           pointer + "/category_id");
  }
  auto score = Finite(e, "score", pointer, source);
  if (!score.ok()) return score.status();
  d.score = *score;
  if (!e.contains("bbox") || !e["bbox"].is_array() || e["bbox"].size() != 4) {
    return InvalidArgument(Prefix(source) + "bbox must be [x, y, width, height]", pointer + "/bbox");
  }
  std::array<double, 4> v{};
  for (std::size_t i = 0; i < 4; ++i) {
    const json& x = e["bbox"][i];
    if (!x.is_number() || !std::isfinite(x.get<double>())) {
      return InvalidArgument(Prefix(source) + "must be a finite number", pointer + "/bbox/" + std::to_string(i));
    }
    v[i] = x.get<double>();
  }
  d.x1 = v[0], d.y1 = v[1], d.x2 = v[0] + v[2], d.y2 = v[1] + v[3];
  if (v[2] <= 0.0 || v[3] <= 0.0) {
    return InvalidArgument(Prefix(source) + "bbox width and height must be positive", pointer + "/bbox");
  }
  OLTSM_RETURN_IF_ERROR(CheckScoreAndBox(d, pointer + "/score", pointer + "/bbox", source));
  return d;
}

}  // namespace

core::Result<std::vector<BoxDetection>> DetectionsFromJson(std::string_view text, std::string_view source,
                                                           const DetectionsOptions& options) {
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    return InvalidArgument(Prefix(source) + "not valid JSON (byte " + std::to_string(e.byte) + ")");
  }
  if (!doc.is_array()) {
    return InvalidArgument(Prefix(source) + "detector output must be a JSON list (Ultralytics or COCO results)", "");
  }
  std::vector<BoxDetection> out;
  if (doc.empty()) return out;
  const DetectionFormat format = doc[0].is_object() && doc[0].contains("bbox") ? DetectionFormat::kCoco
                                                                                : DetectionFormat::kUltralytics;
  std::set<long long> image_ids;
  for (std::size_t i = 0; i < doc.size(); ++i) {
    const json& e = doc[i];
    const std::string pointer = std::string("/").append(std::to_string(i));
    if (!e.is_object()) return InvalidArgument(Prefix(source) + "each detection must be an object", pointer);
    if (format == DetectionFormat::kUltralytics) {
      if (!e.contains("box")) {
        return InvalidArgument(Prefix(source) + "mixed formats: expected an Ultralytics \"box\" like element 0",
                               pointer + "/box");
      }
      auto d = FromUltralytics(e, pointer, source);
      if (!d.ok()) return d.status();
      out.push_back(std::move(*d));
      continue;
    }
    if (!e.contains("bbox")) {
      return InvalidArgument(Prefix(source) + "mixed formats: expected a COCO \"bbox\" like element 0",
                             pointer + "/bbox");
    }
    long long image_id = 0;
    if (e.contains("image_id")) {
      if (!e["image_id"].is_number_integer()) {
        return InvalidArgument(Prefix(source) + "must be an integer", pointer + "/image_id");
      }
      image_id = e["image_id"].get<long long>();
    }
    image_ids.insert(image_id);
    if (options.image_id && image_id != *options.image_id) continue;
    auto d = FromCoco(e, pointer, source);
    if (!d.ok()) return d.status();
    out.push_back(std::move(*d));
  }
  if (format == DetectionFormat::kCoco && !options.image_id && image_ids.size() > 1) {
    return InvalidArgument(Prefix(source) + "holds " + std::to_string(image_ids.size()) +
                               " COCO images: choose one with an image id",
                           "/0/image_id");
  }
  return out;
}

core::Result<std::vector<BoxDetection>> LoadDetections(const std::string& path, const DetectionsOptions& options) {
  auto text = ReadFileText(path, "detections");
  if (!text.ok()) return text.status();
  return DetectionsFromJson(*text, path, options);
}

std::string CocoCategoryName(int category_id) {
  // COCO 2017 ids 1–90 (80 used; the gaps are categories COCO never labelled).
  static const std::array<const char*, 91> kNames = {
      "",           "person",        "bicycle",      "car",          "motorcycle",  "airplane",     "bus",
      "train",      "truck",         "boat",         "traffic light", "fire hydrant", "",            "stop sign",
      "parking meter", "bench",      "bird",         "cat",          "dog",         "horse",        "sheep",
      "cow",        "elephant",      "bear",         "zebra",        "giraffe",     "",             "backpack",
      "umbrella",   "",              "",             "handbag",      "tie",         "suitcase",     "frisbee",
      "skis",       "snowboard",     "sports ball",  "kite",         "baseball bat", "baseball glove", "skateboard",
      "surfboard",  "tennis racket", "bottle",       "",             "wine glass",  "cup",          "fork",
      "knife",      "spoon",         "bowl",         "banana",       "apple",       "sandwich",     "orange",
      "broccoli",   "carrot",        "hot dog",      "pizza",        "donut",       "cake",         "chair",
      "couch",      "potted plant",  "bed",          "",             "dining table", "",            "",
      "toilet",     "",              "tv",           "laptop",       "mouse",       "remote",       "keyboard",
      "cell phone", "microwave",     "oven",         "toaster",      "sink",        "refrigerator", "",
      "book",       "clock",         "vase",         "scissors",     "teddy bear",  "hair drier",   "toothbrush"};
  if (category_id < 0 || category_id >= static_cast<int>(kNames.size())) return "";
  std::string name = kNames[static_cast<std::size_t>(category_id)];
  for (char& c : name) {
    if (c == ' ') c = '_';
  }
  return name;
}

}  // namespace oltsm::perception
