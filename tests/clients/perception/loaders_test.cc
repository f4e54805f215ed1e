// Camera models, detector outputs and depth images from files: formats read,
// and every malformed input refused with an error that names it.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "clients/perception/camera_model.h"
#include "clients/perception/depth.h"
#include "clients/perception/detections.h"

namespace oltsm::perception {
namespace {

namespace fs = std::filesystem;

std::string TmpDir(const std::string& name) {
  const fs::path dir = fs::path(OLTSM_TEST_TMP) / ("loaders-" + std::to_string(::getpid())) / name;
  fs::create_directories(dir);
  return dir.string();
}

std::string WriteFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

const char* kCameraInfo = R"({
  "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "zed_left_optical"},
  "height": 720, "width": 1280, "distortion_model": "plumb_bob",
  "d": [-0.1, 0.02, 0.001, -0.002, 0.0],
  "k": [700.5, 0, 640.2, 0, 701.5, 360.1, 0, 0, 1],
  "r": [1, 0, 0, 0, 1, 0, 0, 0, 1],
  "p": [700.5, 0, 640.2, -84.06, 0, 701.5, 360.1, 0, 0, 0, 1, 0],
  "binning_x": 0, "binning_y": 0,
  "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": false}})";

// A CameraInfo JSON gives K, D, size, frame id and the baseline from P[3] = −fx·B.
TEST(CameraModelTest, ReadsCameraInfoJson) {
  auto cam = CameraModelFromCameraInfoJson(kCameraInfo, "cam.json");
  ASSERT_TRUE(cam.ok()) << cam.status().ToString();
  EXPECT_EQ(cam->width, 1280);
  EXPECT_EQ(cam->height, 720);
  EXPECT_DOUBLE_EQ(cam->fx(), 700.5);
  EXPECT_DOUBLE_EQ(cam->fy(), 701.5);
  EXPECT_DOUBLE_EQ(cam->K(0, 2), 640.2);
  EXPECT_EQ(cam->distortion, DistortionModel::kPlumbBob);
  ASSERT_EQ(cam->D.size(), 5u);
  EXPECT_DOUBLE_EQ(cam->D[0], -0.1);
  ASSERT_TRUE(cam->baseline_m.has_value());
  EXPECT_NEAR(*cam->baseline_m, 0.12, 1e-12);
  EXPECT_EQ(cam->frame_id, "zed_left_optical");
}

// The OpenCV calibration YAML and the ROS calibration YAML give the same model as the JSON.
TEST(CameraModelTest, OpenCvAndRosYamlAgreeWithJson) {
  const std::string opencv = R"(%YAML:1.0
---
image_width: 1280
image_height: 720
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 700.5, 0., 640.2, 0., 701.5, 360.1, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.1, 0.02, 0.001, -0.002, 0. ]
)";
  const std::string ros = R"(image_width: 1280
image_height: 720
camera_name: zed_left_optical
camera_matrix:
  rows: 3
  cols: 3
  data: [700.5, 0, 640.2, 0, 701.5, 360.1, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.1, 0.02, 0.001, -0.002, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [700.5, 0, 640.2, -84.06, 0, 701.5, 360.1, 0, 0, 0, 1, 0]
)";
  auto json = CameraModelFromCameraInfoJson(kCameraInfo, "cam.json");
  auto a = CameraModelFromYaml(opencv, "opencv.yaml");
  auto b = CameraModelFromYaml(ros, "ros.yaml");
  ASSERT_TRUE(json.ok());
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  for (const CameraModel* m : {&*a, &*b}) {
    EXPECT_EQ(m->width, json->width);
    EXPECT_EQ(m->height, json->height);
    EXPECT_EQ(m->K, json->K);
    EXPECT_EQ(m->D, json->D);
    EXPECT_EQ(m->distortion, DistortionModel::kPlumbBob);
  }
  EXPECT_FALSE(a->baseline_m.has_value());
  ASSERT_TRUE(b->baseline_m.has_value());
  EXPECT_NEAR(*b->baseline_m, 0.12, 1e-12);
  // And from files, chosen by extension.
  const std::string dir = TmpDir("yaml");
  auto from_file = LoadCameraModel(WriteFile(dir + "/ros.yml", ros));
  ASSERT_TRUE(from_file.ok()) << from_file.status().ToString();
  EXPECT_EQ(from_file->K, json->K);
}

// A missing or broken calibration is an error naming the file and the field.
TEST(CameraModelTest, BadCalibrationNamesTheInput) {
  auto missing = LoadCameraModel("/nonexistent/cam.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), core::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/cam.json"), std::string::npos);

  struct Case {
    const char* text;
    const char* field;
  };
  const Case cases[] = {
      {R"({"width": 640, "height": 480, "k": [1, 0, 3)", ""},                             // truncated JSON
      {R"([1, 2])", ""},                                                                   // not an object
      {R"({"width": 640, "height": 480})", "/k"},                                           // no intrinsics
      {R"({"width": 640, "height": 480, "k": [0,0,0,0,0,0,0,0,0]})", "/k"},                  // uncalibrated
      {R"({"width": 640, "height": 480, "k": [500, 0, 320, 0, 500, 240, 0, 0]})", "/k"},    // 8 numbers
      {R"({"width": -1, "height": 480, "k": [500, 0, 320, 0, 500, 240, 0, 0, 1]})", "/width"},
      {R"({"width": 640, "height": 480, "k": [500, 0, 320, 0, "x", 240, 0, 0, 1]})", "/k/4"},
      {R"({"width": 640, "height": 480, "k": [500, 0, 320, 0, 500, 240, 0, 0, 1], "d": [0.1, 0.2, 0.3],
          "distortion_model": "plumb_bob"})", "/d"},
      {R"({"width": 640, "height": 480, "k": [500, 0, 320, 0, 500, 240, 0, 0, 1], "d": [0.1],
          "distortion_model": "kannala"})", "/distortion_model"},
      {R"({"width": 640, "height": 480, "k": [500, 0, 320, 0, 500, 240, 0, 0, 1], "fx": 3})", "/fx"},
  };
  for (const Case& c : cases) {
    auto r = CameraModelFromCameraInfoJson(c.text, "bad.json");
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_EQ(r.status().code(), core::StatusCode::kInvalidArgument);
    EXPECT_EQ(r.status().message().rfind("bad.json: ", 0), 0u) << r.status().ToString();
    EXPECT_EQ(r.status().field(), c.field) << c.text << " → " << r.status().ToString();
  }
  for (const char* yaml : {"image_width: 640\n", "image_width: [640\n", "camera_matrix: {rows: 3, cols: 3, data: [1, 2]}\n"}) {
    auto r = CameraModelFromYaml(yaml, "bad.yaml");
    ASSERT_FALSE(r.ok()) << yaml;
    EXPECT_EQ(r.status().message().rfind("bad.yaml: ", 0), 0u) << r.status().ToString();
  }
  auto unknown = LoadCameraModel(WriteFile(TmpDir("ext") + "/cam.txt", kCameraInfo));
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("cam.txt"), std::string::npos);
}

// Undistortion inverts OpenCV's projection for the plumb_bob, rational and fisheye models.
TEST(CameraModelTest, UndistortInvertsProjection) {
  CameraModel cam;
  cam.width = 1280, cam.height = 720;
  cam.K = cv::Matx33d(700, 0, 640, 0, 700, 360, 0, 0, 1);
  const std::vector<cv::Point3d> pts = {{0.3, -0.2, 1.0}, {-0.6, 0.35, 1.0}, {0.8, 0.45, 1.0}};
  struct Case {
    DistortionModel model;
    std::vector<double> d;
  };
  const Case cases[] = {{DistortionModel::kPlumbBob, {-0.28, 0.09, 0.001, -0.0005, -0.012}},
                        {DistortionModel::kRationalPolynomial, {0.2, -0.1, 0.001, 0.0005, 0.01, 0.5, -0.05, 0.02}},
                        {DistortionModel::kEquidistant, {-0.02, 0.01, -0.005, 0.001}}};
  for (const Case& c : cases) {
    cam.distortion = c.model;
    cam.D = c.d;
    std::vector<cv::Point2d> px;
    if (c.model == DistortionModel::kEquidistant) {
      cv::fisheye::projectPoints(pts, px, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cam.K, c.d);
    } else {
      cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(cam.K), cv::Mat(c.d), px);
    }
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const cv::Point2d n = UndistortPixel(cam, px[i]);
      EXPECT_NEAR(n.x, pts[i].x, 1e-6) << static_cast<int>(c.model);
      EXPECT_NEAR(n.y, pts[i].y, 1e-6) << static_cast<int>(c.model);
    }
  }
}

// Ultralytics results JSON (Results.to_json()) is read with names, ids, scores and corners.
TEST(DetectionsTest, ReadsUltralyticsResults) {
  const char* text = R"([
    {"name": "chair", "class": 56, "confidence": 0.91,
     "box": {"x1": 100.5, "y1": 200.0, "x2": 180.0, "y2": 330.25}, "track_id": 4},
    {"name": "potted plant", "class": 58, "confidence": 0.40, "box": {"x1": 1, "y1": 2, "x2": 3, "y2": 4},
     "segments": {"x": [], "y": []}}])";
  auto r = DetectionsFromJson(text, "det.json");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].class_name, "chair");
  EXPECT_EQ((*r)[0].class_id, 56);
  EXPECT_DOUBLE_EQ((*r)[0].score, 0.91);
  EXPECT_DOUBLE_EQ((*r)[0].x1, 100.5);
  EXPECT_DOUBLE_EQ((*r)[0].y2, 330.25);
  EXPECT_EQ((*r)[1].class_name, "potted plant");
  auto empty = DetectionsFromJson("[]", "none.json");
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->empty());
}

// COCO results: [x, y, w, h] boxes become corners, category ids become names.
TEST(DetectionsTest, ReadsCocoResults) {
  const char* text = R"([
    {"image_id": 42, "category_id": 11, "bbox": [10, 20, 30, 40], "score": 0.8},
    {"image_id": 42, "category_id": 62, "bbox": [100.5, 50, 10, 5], "score": 0.55},
    {"image_id": 43, "category_id": 1, "bbox": [0, 0, 5, 5], "score": 0.9}])";
  auto both = DetectionsFromJson(text, "coco.json");
  ASSERT_FALSE(both.ok()) << "two images without an image id must be refused";
  EXPECT_NE(both.status().message().find("coco.json"), std::string::npos);
  DetectionsOptions options;
  options.image_id = 42;
  auto r = DetectionsFromJson(text, "coco.json", options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].class_name, "fire_hydrant");
  EXPECT_EQ((*r)[0].class_id, 11);
  EXPECT_DOUBLE_EQ((*r)[0].x1, 10);
  EXPECT_DOUBLE_EQ((*r)[0].y1, 20);
  EXPECT_DOUBLE_EQ((*r)[0].x2, 40);
  EXPECT_DOUBLE_EQ((*r)[0].y2, 60);
  EXPECT_EQ((*r)[1].class_name, "chair");
  EXPECT_EQ(CocoCategoryName(1), "person");
  EXPECT_EQ(CocoCategoryName(90), "toothbrush");
  EXPECT_EQ(CocoCategoryName(12), "");
  EXPECT_EQ(CocoCategoryName(91), "");
}

// Malformed detector JSON: each fault an InvalidArgument naming the file and the JSON pointer.
TEST(DetectionsTest, MalformedJsonNamesFileAndPointer) {
  struct Case {
    const char* text;
    const char* field;
  };
  const Case cases[] = {
      {R"([{"name": "chair", "confidence": 0.9, "box": {"x1": 1)", ""},
      {R"({"name": "chair"})", ""},
      {R"([42])", "/0"},
      {R"([{"name": "chair", "confidence": 0.9}])", "/0/box"},
      {R"([{"name": "", "confidence": 0.9, "box": {"x1": 1, "y1": 1, "x2": 2, "y2": 2}}])", "/0/name"},
      {R"([{"name": "chair", "box": {"x1": 1, "y1": 1, "x2": 2, "y2": 2}}])", "/0/confidence"},
      {R"([{"name": "chair", "confidence": 1.5, "box": {"x1": 1, "y1": 1, "x2": 2, "y2": 2}}])", "/0/confidence"},
      {R"([{"name": "chair", "confidence": 0.5, "box": {"x1": 1, "y1": 1, "x2": "2", "y2": 2}}])", "/0/box/x2"},
      {R"([{"name": "chair", "confidence": 0.5, "box": {"x1": 5, "y1": 1, "x2": 2, "y2": 2}}])", "/0/box"},
      {R"([{"name": "chair", "confidence": 0.5, "box": {"x1": 1, "y1": 1, "x2": 2, "y2": 2}},
           {"category_id": 1, "bbox": [0, 0, 1, 1], "score": 0.5}])", "/1/box"},
      {R"([{"category_id": 12, "bbox": [0, 0, 1, 1], "score": 0.5}])", "/0/category_id"},
      {R"([{"category_id": 1, "bbox": [0, 0, 1], "score": 0.5}])", "/0/bbox"},
      {R"([{"category_id": 1, "bbox": [0, 0, -1, 1], "score": 0.5}])", "/0/bbox"},
      {R"([{"category_id": 1, "bbox": [0, 0, 1, null], "score": 0.5}])", "/0/bbox/3"},
      {R"([{"category_id": 1, "bbox": [0, 0, 1, 1], "score": -0.1}])", "/0/score"},
  };
  for (const Case& c : cases) {
    auto r = DetectionsFromJson(c.text, "det.json");
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_EQ(r.status().code(), core::StatusCode::kInvalidArgument);
    EXPECT_EQ(r.status().message().rfind("det.json: ", 0), 0u) << r.status().ToString();
    EXPECT_EQ(r.status().field(), c.field) << c.text << " → " << r.status().ToString();
  }
  auto missing = LoadDetections("/nonexistent/det.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("/nonexistent/det.json"), std::string::npos);
}

// 16-bit PNG and 32-bit float TIFF depth images load with their type; others are refused.
TEST(DepthTest, LoadsSixteenBitPngAndFloatTiff) {
  const std::string dir = TmpDir("depth");
  cv::Mat mm(48, 64, CV_16UC1, cv::Scalar(2500));
  mm.at<std::uint16_t>(3, 5) = 0;
  ASSERT_TRUE(cv::imwrite(dir + "/d.png", mm));
  auto a = LoadDepthImage(dir + "/d.png");
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->type(), CV_16UC1);
  EXPECT_DOUBLE_EQ(DepthAt(*a, 0, 0), 2.5);
  EXPECT_TRUE(std::isnan(DepthAt(*a, 5, 3)));

  cv::Mat m(48, 64, CV_32FC1, cv::Scalar(1.25f));
  m.at<float>(1, 1) = std::numeric_limits<float>::quiet_NaN();
  ASSERT_TRUE(cv::imwrite(dir + "/d.tiff", m));
  auto b = LoadDepthImage(dir + "/d.tiff");
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(b->type(), CV_32FC1);
  EXPECT_DOUBLE_EQ(DepthAt(*b, 0, 0), 1.25);
  EXPECT_TRUE(std::isnan(DepthAt(*b, 1, 1)));

  ASSERT_TRUE(cv::imwrite(dir + "/colour.png", cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3))));
  auto c = LoadDepthImage(dir + "/colour.png");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("colour.png"), std::string::npos);
  auto d = LoadDepthImage(WriteFile(dir + "/junk.png", "not an image"));
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("junk.png"), std::string::npos);
  auto e = LoadDepthImage(dir + "/missing.png");
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), core::StatusCode::kNotFound);
}

}  // namespace
}  // namespace oltsm::perception
