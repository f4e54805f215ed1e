#include "clients/perception/camera_model.h"

#include <opencv2/calib3d.hpp>

#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "clients/perception/file_text.h"

namespace oltsm::perception {
namespace {

using core::InvalidArgument;
using nlohmann::json;

std::string Prefix(std::string_view source) { return std::string(source) + ": "; }

// Coefficient counts OpenCV accepts for each model.
bool CountFits(DistortionModel model, std::size_t n) {
  switch (model) {
    case DistortionModel::kNone: return n == 0;
    case DistortionModel::kPlumbBob: return n == 4 || n == 5;
    case DistortionModel::kRationalPolynomial: return n == 8;
    case DistortionModel::kEquidistant: return n == 4;
  }
  return false;
}

core::Result<DistortionModel> ModelFromName(const std::string& name, std::size_t n_coeffs, std::string_view source,
                                            const std::string& field) {
  if (name == "plumb_bob" || name == "radtan") return DistortionModel::kPlumbBob;
  if (name == "rational_polynomial") return DistortionModel::kRationalPolynomial;
  if (name == "equidistant" || name == "fisheye") return DistortionModel::kEquidistant;
  if (name.empty() || name == "none") {
    if (n_coeffs == 0) return DistortionModel::kNone;
    // OpenCV's own files carry no model name: the count decides.
    if (n_coeffs == 4 || n_coeffs == 5) return DistortionModel::kPlumbBob;
    if (n_coeffs == 8) return DistortionModel::kRationalPolynomial;
  }
  return InvalidArgument(Prefix(source) + "unsupported distortion model \"" + name + "\" with " +
                             std::to_string(n_coeffs) +
                             " coefficients (plumb_bob 5, rational_polynomial 8, equidistant 4)",
                         field);
}

// An all-zero coefficient vector is no distortion.
void DropZeroDistortion(CameraModel* camera) {
  for (const double d : camera->D) {
    if (d != 0.0) return;
  }
  camera->D.clear();
  camera->distortion = DistortionModel::kNone;
}

core::Result<std::vector<double>> NumberArray(const json& obj, const std::string& key, std::size_t min_n,
                                              std::size_t max_n, std::string_view source) {
  const json& v = obj.at(key);
  const std::string field = std::string("/").append(key);
  if (!v.is_array()) return InvalidArgument(Prefix(source) + "must be an array of numbers", field);
  if (v.size() < min_n || v.size() > max_n) {
    return InvalidArgument(Prefix(source) + "must have " +
                               (min_n == max_n ? std::to_string(min_n)
                                               : std::to_string(min_n) + " to " + std::to_string(max_n)) +
                               " numbers (got " + std::to_string(v.size()) + ")",
                           field);
  }
  std::vector<double> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>())) {
      return InvalidArgument(Prefix(source) + "must be a finite number", field + "/" + std::to_string(i));
    }
    out.push_back(v[i].get<double>());
  }
  return out;
}

// A ROS-style {rows, cols, data} matrix or an OpenCV !!opencv-matrix, as a
// flat row-major vector.
core::Result<std::vector<double>> ReadYamlMatrix(const cv::FileNode& node, const std::string& key,
                                                 std::string_view source) {
  std::vector<double> out;
  if (node.isSeq()) {
    for (const auto& e : node) {
      if (!e.isReal() && !e.isInt()) return InvalidArgument(Prefix(source) + "must hold numbers", key);
      out.push_back(static_cast<double>(e));
    }
    return out;
  }
  if (!node.isMap()) return InvalidArgument(Prefix(source) + "must be a matrix", key);
  if (!node["dt"].empty()) {
    cv::Mat m;
    node >> m;
    if (m.empty()) return InvalidArgument(Prefix(source) + "unreadable matrix", key);
    m.convertTo(m, CV_64F);
    m = m.reshape(1, 1);
    out.assign(m.begin<double>(), m.end<double>());
    return out;
  }
  const cv::FileNode data = node["data"];
  if (!data.isSeq()) return InvalidArgument(Prefix(source) + "a matrix needs rows, cols and a data list", key);
  for (const auto& e : data) {
    if (!e.isReal() && !e.isInt()) return InvalidArgument(Prefix(source) + "matrix data must be numbers", key + "/data");
    out.push_back(static_cast<double>(e));
  }
  const int rows = node["rows"].empty() ? -1 : static_cast<int>(node["rows"]);
  const int cols = node["cols"].empty() ? -1 : static_cast<int>(node["cols"]);
  if (rows >= 0 && cols >= 0 && static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols) != out.size()) {
    return InvalidArgument(Prefix(source) + "rows × cols (" + std::to_string(rows) + " × " + std::to_string(cols) +
                               ") does not match the " + std::to_string(out.size()) + " data values",
                           key);
  }
  return out;
}

core::Result<CameraModel> FromYamlStorage(const cv::FileStorage& fs, std::string_view source) {
  CameraModel cam;
  const cv::FileNode w = fs["image_width"], h = fs["image_height"], k = fs["camera_matrix"];
  if (w.empty() || !w.isInt()) return InvalidArgument(Prefix(source) + "image_width is required (an integer)", "image_width");
  if (h.empty() || !h.isInt()) return InvalidArgument(Prefix(source) + "image_height is required (an integer)", "image_height");
  if (k.empty()) return InvalidArgument(Prefix(source) + "camera_matrix is required", "camera_matrix");
  cam.width = static_cast<int>(w);
  cam.height = static_cast<int>(h);
  auto kv = ReadYamlMatrix(k, "camera_matrix", source);
  if (!kv.ok()) return kv.status();
  if (kv->size() != 9) return InvalidArgument(Prefix(source) + "camera_matrix must be 3 × 3", "camera_matrix");
  for (int i = 0; i < 9; ++i) cam.K(i / 3, i % 3) = (*kv)[static_cast<std::size_t>(i)];
  std::vector<double> d;
  if (const cv::FileNode dn = fs["distortion_coefficients"]; !dn.empty()) {
    auto dv = ReadYamlMatrix(dn, "distortion_coefficients", source);
    if (!dv.ok()) return dv.status();
    d = std::move(*dv);
  }
  std::string model_name;
  if (const cv::FileNode mn = fs["distortion_model"]; !mn.empty()) {
    if (!mn.isString()) return InvalidArgument(Prefix(source) + "distortion_model must be a string", "distortion_model");
    model_name = static_cast<std::string>(mn);
  }
  auto model = ModelFromName(model_name, d.size(), source, "distortion_model");
  if (!model.ok()) return model.status();
  cam.distortion = *model;
  cam.D = std::move(d);
  if (const cv::FileNode pn = fs["projection_matrix"]; !pn.empty()) {
    auto pv = ReadYamlMatrix(pn, "projection_matrix", source);
    if (!pv.ok()) return pv.status();
    if (pv->size() != 12) return InvalidArgument(Prefix(source) + "projection_matrix must be 3 × 4", "projection_matrix");
    // P[3] = −fx'·B for the right camera of a stereo pair.
    if ((*pv)[3] != 0.0 && (*pv)[0] > 0.0) cam.baseline_m = -(*pv)[3] / (*pv)[0];
  }
  if (const cv::FileNode cn = fs["camera_name"]; !cn.empty() && cn.isString()) cam.frame_id = static_cast<std::string>(cn);
  return cam;
}

}  // namespace

core::Status ValidateCameraModel(const CameraModel& camera, std::string_view source) {
  if (camera.width <= 0 || camera.height <= 0) {
    return InvalidArgument(Prefix(source) + "image size must be positive (got " + std::to_string(camera.width) +
                               " × " + std::to_string(camera.height) + ")",
                           "width");
  }
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(camera.K(i / 3, i % 3))) return InvalidArgument(Prefix(source) + "K must be finite", "k");
  }
  if (!(camera.fx() > 0.0) || !(camera.fy() > 0.0)) {
    return InvalidArgument(Prefix(source) + "focal lengths fx, fy must be positive (is the calibration all zeros?)", "k");
  }
  const double cx = camera.K(0, 2), cy = camera.K(1, 2);
  if (cx < 0.0 || cx > camera.width || cy < 0.0 || cy > camera.height) {
    return InvalidArgument(Prefix(source) + "principal point (" + std::to_string(cx) + ", " + std::to_string(cy) +
                               ") lies outside the image",
                           "k");
  }
  if (!CountFits(camera.distortion, camera.D.size())) {
    return InvalidArgument(Prefix(source) + std::to_string(camera.D.size()) +
                               " distortion coefficients do not fit the distortion model",
                           "d");
  }
  for (const double d : camera.D) {
    if (!std::isfinite(d)) return InvalidArgument(Prefix(source) + "distortion coefficients must be finite", "d");
  }
  if (camera.baseline_m && !(*camera.baseline_m > 0.0 && std::isfinite(*camera.baseline_m))) {
    return InvalidArgument(Prefix(source) + "stereo baseline from P must be positive", "p");
  }
  return core::Status::Ok();
}

core::Result<CameraModel> CameraModelFromCameraInfoJson(std::string_view text, std::string_view source) {
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    return InvalidArgument(Prefix(source) + "not valid JSON (byte " + std::to_string(e.byte) + ")");
  }
  if (!doc.is_object()) return InvalidArgument(Prefix(source) + "a CameraInfo must be a JSON object", "");
  static const std::set<std::string> kKnown = {"header", "height", "width", "distortion_model", "d", "k", "r", "p",
                                               "binning_x", "binning_y", "roi", "D", "K", "R", "P"};
  for (auto it = doc.begin(); it != doc.end(); ++it) {
    if (!kKnown.count(it.key())) return InvalidArgument(Prefix(source) + "unknown CameraInfo field", std::string("/").append(it.key()));
  }
  auto key = [&doc](const char* lower, const char* upper) -> std::string {
    return doc.contains(lower) ? lower : (doc.contains(upper) ? upper : "");
  };
  CameraModel cam;
  for (const char* dim : {"width", "height"}) {
    if (!doc.contains(dim)) return InvalidArgument(Prefix(source) + "required field missing", std::string("/") + dim);
    const json& v = doc[dim];
    if (!v.is_number_integer() || v.get<std::int64_t>() <= 0 || v.get<std::int64_t>() > 100000) {
      return InvalidArgument(Prefix(source) + "must be a positive integer", std::string("/") + dim);
    }
    (std::string(dim) == "width" ? cam.width : cam.height) = v.get<int>();
  }
  const std::string k_key = key("k", "K");
  if (k_key.empty()) return InvalidArgument(Prefix(source) + "required field missing (the 3 × 3 intrinsics)", "/k");
  auto k = NumberArray(doc, k_key, 9, 9, source);
  if (!k.ok()) return k.status();
  for (int i = 0; i < 9; ++i) cam.K(i / 3, i % 3) = (*k)[static_cast<std::size_t>(i)];
  std::vector<double> d;
  if (const std::string d_key = key("d", "D"); !d_key.empty()) {
    auto dv = NumberArray(doc, d_key, 0, 14, source);
    if (!dv.ok()) return dv.status();
    d = std::move(*dv);
  }
  std::string model_name;
  if (doc.contains("distortion_model")) {
    if (!doc["distortion_model"].is_string()) {
      return InvalidArgument(Prefix(source) + "must be a string", "/distortion_model");
    }
    model_name = doc["distortion_model"].get<std::string>();
  }
  auto model = ModelFromName(model_name, d.size(), source, "/distortion_model");
  if (!model.ok()) return model.status();
  cam.distortion = *model;
  cam.D = std::move(d);
  if (const std::string p_key = key("p", "P"); !p_key.empty()) {
    auto p = NumberArray(doc, p_key, 12, 12, source);
    if (!p.ok()) return p.status();
    // P[3] = −fx'·B for the right camera of a stereo pair.
    if ((*p)[3] != 0.0 && (*p)[0] > 0.0) cam.baseline_m = -(*p)[3] / (*p)[0];
  }
  if (doc.contains("header") && doc["header"].is_object() && doc["header"].contains("frame_id") &&
      doc["header"]["frame_id"].is_string()) {
    cam.frame_id = doc["header"]["frame_id"].get<std::string>();
  }
  DropZeroDistortion(&cam);
  if (core::Status st = ValidateCameraModel(cam, source); !st.ok()) return st.WithFieldPrefix("/");
  return cam;
}

core::Result<CameraModel> CameraModelFromYaml(std::string_view text, std::string_view source) {
  std::string body(text);
  // FileStorage recognises YAML in memory by its directive; ROS files have none.
  if (body.rfind("%YAML", 0) != 0) body = "%YAML:1.0\n" + body;
  core::Result<CameraModel> cam = InvalidArgument(Prefix(source) + "unreadable");
  try {
    cv::FileStorage fs(body, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) return InvalidArgument(Prefix(source) + "not a readable YAML calibration");
    cam = FromYamlStorage(fs, source);
  } catch (const cv::Exception& e) {
    return InvalidArgument(Prefix(source) + "not a valid YAML calibration (" + e.err + ")");
  }
  if (!cam.ok()) return cam.status();
  DropZeroDistortion(&*cam);
  OLTSM_RETURN_IF_ERROR(ValidateCameraModel(*cam, source));
  return cam;
}

core::Result<CameraModel> LoadCameraModel(const std::string& path) {
  auto text = ReadFileText(path, "camera calibration");
  if (!text.ok()) return text.status();
  if (HasSuffix(path, ".json")) return CameraModelFromCameraInfoJson(*text, path);
  if (HasSuffix(path, ".yaml") || HasSuffix(path, ".yml")) return CameraModelFromYaml(*text, path);
  return InvalidArgument(path + ": unknown calibration format (expected .json CameraInfo or .yaml/.yml)");
}

cv::Point2d UndistortPixel(const CameraModel& camera, cv::Point2d pixel) {
  if (camera.distortion == DistortionModel::kNone || camera.D.empty()) {
    return {(pixel.x - camera.K(0, 2)) / camera.fx(), (pixel.y - camera.K(1, 2)) / camera.fy()};
  }
  const cv::Mat src(1, 1, CV_64FC2, &pixel);
  cv::Mat dst;
  const cv::Mat K(camera.K);
  const cv::Mat D(camera.D);
  if (camera.distortion == DistortionModel::kEquidistant) {
    cv::fisheye::undistortPoints(src, dst, K, D);
  } else {
    // More iterations than OpenCV's default 5: wide lenses need them.
    cv::undistortPoints(src, dst, K, D, cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-10));
  }
  return dst.at<cv::Point2d>(0, 0);
}

}  // namespace oltsm::perception
