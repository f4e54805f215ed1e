// `oltsm perceive`: files in, frames out that the service's own decoder
// (api/frame_json.h) accepts, with the objects where the scene put them.
#include "clients/oltsm/perceive.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "api/frame_json.h"
#include "clients/oltsm/commands.h"
#include "core/frames.h"
#include "core/map_settings.h"
#include "tests/clients/perception/synthetic_scene.h"

namespace oltsm::tool {
namespace {

namespace fs = std::filesystem;
using perception::testing::BoxOf;
using perception::testing::Render;
using perception::testing::SceneObject;
using perception::testing::TestCamera;
using perception::testing::ToMillimetres;

struct Files {
  std::string dir, camera, depth, detections, image;
};

// One 640×480 scene written as a CameraInfo JSON, a 16-bit depth PNG, a
// colour PNG and an Ultralytics results file.
Files WriteScene(const std::string& name, const std::vector<SceneObject>& objects,
                 const std::vector<perception::BoxDetection>& extra = {}) {
  Files f;
  f.dir = (fs::path(OLTSM_TEST_TMP) / ("perceive-" + std::to_string(::getpid())) / name).string();
  fs::create_directories(f.dir);
  const perception::CameraModel cam = TestCamera(640, 480, 500.0);
  const auto scene = Render(cam, 8.0, {128, 128, 128}, objects, 0.1, 11);
  f.camera = f.dir + "/cam.json";
  std::ofstream(f.camera) << R"({"header": {"frame_id": "cam_optical"}, "width": 640, "height": 480,
      "distortion_model": "plumb_bob", "d": [0, 0, 0, 0, 0],
      "k": [500, 0, 319.5, 0, 500, 239.5, 0, 0, 1]})";
  f.depth = f.dir + "/depth.png";
  EXPECT_TRUE(cv::imwrite(f.depth, ToMillimetres(scene.depth)));
  f.image = f.dir + "/rgb.png";
  EXPECT_TRUE(cv::imwrite(f.image, scene.bgr));
  nlohmann::json dets = nlohmann::json::array();
  std::vector<perception::BoxDetection> boxes;
  for (const SceneObject& o : objects) boxes.push_back(BoxOf(cam, o));
  boxes.insert(boxes.end(), extra.begin(), extra.end());
  for (const auto& b : boxes) {
    dets.push_back({{"name", b.class_name}, {"class", 0}, {"confidence", b.score},
                    {"box", {{"x1", b.x1}, {"y1", b.y1}, {"x2", b.x2}, {"y2", b.y2}}}});
  }
  f.detections = f.dir + "/det.json";
  std::ofstream(f.detections) << dets.dump();
  return f;
}

PerceiveArgs ArgsFor(const Files& f) {
  PerceiveArgs a;
  a.camera = f.camera;
  a.depth = {f.depth};
  a.detections = {f.detections};
  a.images = {f.image};
  a.headings = {90.0};
  a.robot = "r1";
  return a;
}

// The frames decode with the service's decoder; the centres, in the heading frame, are where the scene put them.
TEST(PerceiveTest, FramesDecodeWithTheServiceDecoder) {
  const std::vector<SceneObject> objects = {{{0.5, 0.2, 2.0}, 0.4, 0.6, {0, 0, 210}, "fire_extinguisher"},
                                            {{-1.0, -0.2, 5.0}, 0.8, 1.2, {0, 180, 0}, "plant"}};
  const Files f = WriteScene("ok", objects);
  PerceiveArgs args = ArgsFor(f);
  args.depth.push_back(f.depth);  // two frames of the same view
  args.detections.push_back(f.detections);
  args.images.push_back(f.image);
  args.seq = 7;
  std::vector<std::string> warnings;
  auto lines = PerceiveFrames(args, &warnings);
  ASSERT_TRUE(lines.ok()) << lines.status().ToString();
  ASSERT_EQ(lines->size(), 2u);
  EXPECT_TRUE(warnings.empty());
  const core::MapSettings settings;
  for (std::size_t i = 0; i < lines->size(); ++i) {
    const nlohmann::json j = nlohmann::json::parse((*lines)[i]);
    EXPECT_EQ(j["detections"]["header"]["frame_id"], "cam_optical");
    EXPECT_EQ(j["extrinsics"]["child_frame_id"], "cam_optical");
    auto frame = api::FrameFromJson(j, "", settings);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_EQ(frame->robot_id, "r1");
    EXPECT_EQ(frame->seq, 7 + static_cast<std::int64_t>(i));
    EXPECT_EQ(frame->detections_frame, core::SensorFrame::kCamera);
    ASSERT_EQ(frame->detections.size(), 2u);
    EXPECT_EQ(frame->detections[0].colour, "red");
    EXPECT_EQ(frame->detections[1].colour, "green");
    // Heading 90° (east): the camera looks east; optical x (right) is south.
    const Eigen::Matrix3d heading_R_body = core::HeadingRotationFromBody(frame->attitude);
    for (std::size_t k = 0; k < objects.size(); ++k) {
      const core::Detection& d = frame->detections[k];
      ASSERT_TRUE(d.covariance.has_value());
      EXPECT_LE((d.centre - objects[k].centre).norm(), 0.01 * objects[k].centre.norm());
      const Eigen::Vector3d heading_p = core::HeadingPointFromCamera(heading_R_body, frame->extrinsics, d.centre);
      EXPECT_NEAR(heading_p.x(), objects[k].centre.z(), 0.01 * objects[k].centre.norm());   // east = forward
      EXPECT_NEAR(heading_p.y(), -objects[k].centre.x(), 0.01 * objects[k].centre.norm());  // north = left
      EXPECT_NEAR(heading_p.z(), -objects[k].centre.y(), 0.01 * objects[k].centre.norm());  // up
    }
  }
}

// A box without depth is dropped with a warning naming it; --strict makes it an error.
TEST(PerceiveTest, BoxWithoutDepthIsDroppedOrFatalWhenStrict) {
  perception::BoxDetection sky;
  sky.class_name = "sign";
  sky.score = 0.6;
  sky.x1 = 10, sky.y1 = 10, sky.x2 = 60, sky.y2 = 60;
  const Files f = WriteScene("nodepth", {{{0.0, 0.0, 3.0}, 0.6, 0.6}}, {sky});
  // Blank out the sign's corner of the depth image.
  cv::Mat depth = cv::imread(f.depth, cv::IMREAD_UNCHANGED);
  depth(cv::Rect(0, 0, 80, 80)).setTo(0);
  ASSERT_TRUE(cv::imwrite(f.depth, depth));
  PerceiveArgs args = ArgsFor(f);
  std::vector<std::string> warnings;
  auto lines = PerceiveFrames(args, &warnings);
  ASSERT_TRUE(lines.ok()) << lines.status().ToString();
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("detection 1 (sign)"), std::string::npos) << warnings[0];
  EXPECT_EQ(nlohmann::json::parse((*lines)[0])["detections"]["detections"].size(), 1u);
  args.strict = true;
  auto strict = PerceiveFrames(args, nullptr);
  ASSERT_FALSE(strict.ok());
  EXPECT_NE(strict.status().message().find(f.depth), std::string::npos);
}

// Bad inputs are errors naming the input; the command line exits 1 (refused) or 2 (usage), never crashes.
TEST(PerceiveTest, BadInputsAreNamedErrors) {
  const Files f = WriteScene("bad", {{{0.0, 0.0, 3.0}, 0.6, 0.6}});
  {
    PerceiveArgs a = ArgsFor(f);
    a.camera = f.dir + "/missing.yaml";
    auto r = PerceiveFrames(a, nullptr);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("missing.yaml"), std::string::npos);
  }
  {
    PerceiveArgs a = ArgsFor(f);
    const std::string broken = f.dir + "/broken.json";
    std::ofstream(broken) << R"([{"name": "chair", "confidence": 0.9, "box": )";
    a.detections = {broken};
    auto r = PerceiveFrames(a, nullptr);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("broken.json"), std::string::npos);
  }
  {
    PerceiveArgs a = ArgsFor(f);
    const std::string outside = f.dir + "/outside.json";
    std::ofstream(outside) << R"([{"name": "door", "confidence": 0.9, "box": {"x1": 700, "y1": 10, "x2": 760, "y2": 90}}])";
    a.detections = {outside};
    auto r = PerceiveFrames(a, nullptr);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("detection 0 (door)"), std::string::npos) << r.status().ToString();
  }
  {
    PerceiveArgs a = ArgsFor(f);
    a.images = {f.camera};
    auto r = PerceiveFrames(a, nullptr);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("cam.json"), std::string::npos);
  }
  std::vector<std::string> argv_text = {"perceive", "--camera", f.dir + "/nope.json", "--depth", f.depth,
                                        "--detections", f.detections, "--heading", "10", "--robot", "r1"};
  std::vector<char*> argv;
  for (auto& s : argv_text) argv.push_back(s.data());
  EXPECT_EQ(RunPerceiveCommand(static_cast<int>(argv.size()), argv.data()), kExitRefused);
  std::vector<std::string> usage_text = {"perceive", "--camera", f.camera};
  std::vector<char*> usage;
  for (auto& s : usage_text) usage.push_back(s.data());
  EXPECT_EQ(RunPerceiveCommand(static_cast<int>(usage.size()), usage.data()), kExitUsage);
}

}  // namespace
}  // namespace oltsm::tool
