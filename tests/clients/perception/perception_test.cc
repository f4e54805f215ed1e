#include "clients/perception/perception.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <cmath>
#include <limits>

#include "tests/clients/perception/synthetic_scene.h"

namespace oltsm::perception {
namespace {

using testing::BoxOf;
using testing::Render;
using testing::SceneObject;
using testing::TestCamera;
using testing::ToMillimetres;

constexpr double kWallZ = 18.0;
const cv::Vec3b kWallBgr{200, 120, 40};  // a blue wall

// Objects at 1.2 … 15 m in distinct directions (normalized x/z, y/z), so that
// none hides another: left, centre and right, above, on and below the axis.
SceneObject At(double xn, double yn, double z, double w, double h, cv::Vec3b bgr, const char* cls) {
  return {{xn * z, yn * z, z}, w, h, bgr, cls};
}

std::vector<SceneObject> SpreadObjects() {
  return {
      At(-0.6, -0.3, 1.2, 0.2, 0.3, {0, 0, 220}, "fire_extinguisher"),
      At(0.0, -0.3, 2.5, 0.4, 0.6, {30, 60, 110}, "door"),
      At(0.6, -0.3, 4.0, 0.6, 0.8, {0, 200, 0}, "plant"),
      At(-0.6, 0.2, 6.5, 1.0, 1.2, {240, 240, 240}, "sign"),
      At(0.0, 0.2, 9.0, 1.2, 1.5, {0, 220, 230}, "billboard"),
      At(0.6, 0.2, 12.0, 1.5, 2.0, {90, 90, 90}, "pillar"),
      At(-0.3, 0.0, 15.0, 1.5, 1.5, {20, 20, 20}, "trash_can"),
  };
}

void ExpectCentresWithinOnePercent(const CameraModel& cam, const cv::Mat& depth, const std::vector<SceneObject>& objects) {
  const PerceptionSettings settings;
  for (const SceneObject& o : objects) {
    auto r = PerceiveBox(cam, depth, nullptr, BoxOf(cam, o), settings, o.class_name);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    const double range = o.centre.norm();
    EXPECT_LE((r->cam_p - o.centre).norm(), 0.01 * range)
        << o.class_name << " at " << range << " m: got " << r->cam_p.transpose();
    EXPECT_FALSE(r->truncated) << o.class_name;
  }
}

// Float-metre depth with stereo noise: every centre within 1 % of its range.
TEST(PerceptionTest, CentresWithinOnePercentOfRangeFloatDepth) {
  const CameraModel cam = TestCamera();
  const auto objects = SpreadObjects();
  const auto scene = Render(cam, kWallZ, kWallBgr, objects, 0.1, 7);
  ExpectCentresWithinOnePercent(cam, scene.depth, objects);
}

// The same scene as 16-bit millimetres gives the same centres.
TEST(PerceptionTest, CentresWithinOnePercentOfRangeMillimetreDepth) {
  const CameraModel cam = TestCamera();
  const auto objects = SpreadObjects();
  const auto scene = Render(cam, kWallZ, kWallBgr, objects, 0.1, 8);
  ExpectCentresWithinOnePercent(cam, ToMillimetres(scene.depth), objects);
}

// Through a distorted lens (plumb_bob), the undistorted pixel still gives the centre.
TEST(PerceptionTest, CentresWithinOnePercentThroughDistortedLens) {
  CameraModel cam = TestCamera(640, 480, 400.0);
  cam.distortion = DistortionModel::kPlumbBob;
  cam.D = {-0.28, 0.09, 0.001, -0.0005, -0.012};
  // Off-axis objects, where distortion moves the image most.
  const std::vector<SceneObject> objects = {{{-1.6, -0.8, 3.0}, 0.4, 0.4}, {{2.2, 1.0, 5.0}, 0.6, 0.6}};
  const auto scene = Render(cam, kWallZ, kWallBgr, objects, 0.1, 9);
  ExpectCentresWithinOnePercent(cam, scene.depth, objects);
  // Ignoring the distortion would be visibly wrong for the first object.
  CameraModel pinhole = cam;
  pinhole.D.clear();
  pinhole.distortion = DistortionModel::kNone;
  auto wrong = PerceiveBox(pinhole, scene.depth, nullptr, BoxOf(cam, objects[0]), {}, "pinhole");
  ASSERT_TRUE(wrong.ok());
  EXPECT_GT((wrong->cam_p - objects[0].centre).norm(), 0.01 * objects[0].centre.norm());
}

// A box that is mostly wall still gets the object's depth: the nearest dominant cluster.
TEST(PerceptionTest, HalfBackgroundBoxGetsTheObjectsDepth) {
  const CameraModel cam = TestCamera();
  const SceneObject chair{{0.3, 0.2, 2.0}, 0.5, 0.6};
  const auto scene = Render(cam, 5.0, kWallBgr, {chair}, 0.1, 3);
  BoxDetection box = BoxOf(cam, chair);
  // Widen the box to the right: the shrunken box is then 60 % wall.
  box.x2 += 1.5 * (box.x2 - box.x1);
  auto r = PerceiveBox(cam, scene.depth, nullptr, box, {}, "chair");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_NEAR(r->depth.depth_m, 2.0, 0.02);
  EXPECT_LT(r->depth.in_cluster, r->depth.valid / 2) << "the wall should have been the larger cluster";
  // A plain median of the box would have given the wall.
  EXPECT_GT(r->depth.valid - r->depth.in_cluster, r->depth.in_cluster);
}

// A thin near clutter (a pole) in front of the object is not dominant and is skipped.
TEST(PerceptionTest, SmallNearClutterDoesNotWin) {
  const CameraModel cam = TestCamera();
  const SceneObject table{{0.0, 0.3, 4.0}, 1.2, 0.8};
  const SceneObject pole{{0.0, 0.3, 1.5}, 0.03, 2.0};
  const auto scene = Render(cam, 9.0, kWallBgr, {table, pole}, 0.1, 4);
  auto r = PerceiveBox(cam, scene.depth, nullptr, BoxOf(cam, table), {}, "table");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_NEAR(r->depth.depth_m, 4.0, 0.04);
}

// Invalid pixels (zeros in millimetres, NaN in metres) are dropped, not averaged.
TEST(PerceptionTest, InvalidPixelsAreDropped) {
  const CameraModel cam = TestCamera();
  const SceneObject door{{-0.5, 0.0, 3.0}, 0.9, 1.8};
  auto scene = Render(cam, 8.0, kWallBgr, {door}, 0.0);
  const BoxDetection box = BoxOf(cam, door);
  // Knock out every other row of the box.
  for (int y = static_cast<int>(box.y1); y < static_cast<int>(box.y2); y += 2) {
    for (int x = static_cast<int>(box.x1); x < static_cast<int>(box.x2); ++x) {
      scene.depth.at<float>(y, x) = std::numeric_limits<float>::quiet_NaN();
    }
  }
  for (const cv::Mat& depth : {scene.depth, ToMillimetres(scene.depth)}) {
    auto r = PerceiveBox(cam, depth, nullptr, box, {}, "door");
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_NEAR(r->cam_p.z(), 3.0, 0.003);
    EXPECT_LT(r->depth.valid, r->depth.sampled);
  }
}

// σ along the axis follows σ_z = z²·σ_d/(f·B): four times the depth, sixteen times σ.
TEST(PerceptionTest, DepthSigmaFollowsTheStereoModel) {
  const CameraModel cam = TestCamera();
  const SceneObject near{{0.0, 0.0, 2.0}, 0.6, 0.6}, far{{0.0, 0.0, 8.0}, 2.4, 2.4};
  const PerceptionSettings settings;
  auto a = PerceiveBox(cam, Render(cam, 15.0, kWallBgr, {near}).depth, nullptr, BoxOf(cam, near), settings, "near");
  auto b = PerceiveBox(cam, Render(cam, 15.0, kWallBgr, {far}).depth, nullptr, BoxOf(cam, far), settings, "far");
  ASSERT_TRUE(a.ok() && b.ok());
  const double expected_near = 2.0 * 2.0 * settings.stereo.disparity_sigma_px / (cam.fx() * settings.stereo.baseline_m);
  // Noise-free flat faces: no spread, the stereo term alone (float rounding aside).
  EXPECT_NEAR(std::sqrt(a->cam_cov(2, 2)), expected_near, 1e-4);
  EXPECT_NEAR(std::sqrt(b->cam_cov(2, 2)) / std::sqrt(a->cam_cov(2, 2)), 16.0, 0.1);
  // The covariance is symmetric positive definite.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(b->cam_cov);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  // A calibration's own baseline is used: twice the baseline, half the σ.
  CameraModel wide = cam;
  wide.baseline_m = 2 * settings.stereo.baseline_m;
  auto c = PerceiveBox(wide, Render(cam, 15.0, kWallBgr, {near}).depth, nullptr, BoxOf(cam, near), settings, "wide");
  ASSERT_TRUE(c.ok());
  EXPECT_NEAR(std::sqrt(c->cam_cov(2, 2)), expected_near / 2, 1e-4);
}

// A deep, tilted object (spread in depth) gets a wider σ than a flat one at the same range.
TEST(PerceptionTest, DepthSpreadWidensTheSigma) {
  const CameraModel cam = TestCamera();
  const SceneObject o{{0.0, 0.0, 3.0}, 0.8, 0.8};
  auto flat = Render(cam, 10.0, kWallBgr, {o});
  auto ramp = flat.depth.clone();
  const BoxDetection box = BoxOf(cam, o);
  for (int y = static_cast<int>(box.y1); y < static_cast<int>(box.y2); ++y) {
    for (int x = static_cast<int>(box.x1); x < static_cast<int>(box.x2); ++x) {
      ramp.at<float>(y, x) = static_cast<float>(3.0 + 0.3 * (x - box.x1) / (box.x2 - box.x1));
    }
  }
  auto a = PerceiveBox(cam, flat.depth, nullptr, box, {}, "flat");
  auto b = PerceiveBox(cam, ramp, nullptr, box, {}, "ramp");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(b->depth.spread_m, 0.02);
  EXPECT_GT(b->cam_cov(2, 2), 10 * a->cam_cov(2, 2));
  EXPECT_NEAR(b->depth.depth_m, 3.15, 0.02);
}

// A box touching the border is flagged truncated and gets a wider covariance.
TEST(PerceptionTest, BorderBoxIsTruncatedWithWiderSigma) {
  const CameraModel cam = TestCamera();
  const SceneObject inside{{1.0, 0.0, 3.0}, 0.5, 0.5};
  const auto scene = Render(cam, 10.0, kWallBgr, {inside});
  const BoxDetection box = BoxOf(cam, inside);
  BoxDetection at_edge = box;
  at_edge.x2 = cam.width;  // as if the object ran off the right edge
  auto a = PerceiveBox(cam, scene.depth, nullptr, box, {}, "inside");
  auto b = PerceiveBox(cam, scene.depth, nullptr, at_edge, {}, "edge");
  ASSERT_TRUE(a.ok() && b.ok()) << b.status().ToString();
  EXPECT_FALSE(a->truncated);
  EXPECT_TRUE(b->truncated);
  EXPECT_GT(b->cam_cov.trace(), a->cam_cov.trace());
  // A box partly outside the image is clipped to it, and also truncated.
  BoxDetection past = box;
  past.x1 = -40.0;
  auto c = PerceiveBox(cam, scene.depth, nullptr, past, {}, "past");
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(c->truncated);
}

// A box wholly outside the image is an error naming the detection, not a crash.
TEST(PerceptionTest, BoxOutsideTheImageIsAnError) {
  const CameraModel cam = TestCamera();
  const auto scene = Render(cam, 10.0, kWallBgr, {});
  BoxDetection box;
  box.class_name = "door";
  box.x1 = cam.width + 10, box.x2 = cam.width + 50, box.y1 = 10, box.y2 = 50;
  auto r = PerceiveBoxes(cam, scene.depth, nullptr, {box}, {}, "d.png");
  ASSERT_EQ(r.size(), 1u);
  ASSERT_FALSE(r[0].ok());
  EXPECT_EQ(r[0].status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(r[0].status().message().find("d.png: detection 0 (door)"), std::string::npos) << r[0].status().ToString();
  EXPECT_NE(r[0].status().message().find("outside"), std::string::npos);
  box.x1 = 100, box.x2 = 100, box.y1 = 10, box.y2 = 50;  // empty
  EXPECT_FALSE(PerceiveBox(cam, scene.depth, nullptr, box, {}, "x").ok());
  box.x2 = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(PerceiveBox(cam, scene.depth, nullptr, box, {}, "x").ok());
}

// A box whose depth is all NaN is a FailedPrecondition naming the input.
TEST(PerceptionTest, NanDepthIsAClearError) {
  const CameraModel cam = TestCamera();
  cv::Mat depth(cam.height, cam.width, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  BoxDetection box;
  box.class_name = "sign";
  box.x1 = 100, box.x2 = 200, box.y1 = 100, box.y2 = 200;
  auto r = PerceiveBoxes(cam, depth, nullptr, {box, box}, {}, "nan.tiff");
  ASSERT_EQ(r.size(), 2u);
  for (std::size_t i = 0; i < r.size(); ++i) {
    ASSERT_FALSE(r[i].ok());
    EXPECT_EQ(r[i].status().code(), core::StatusCode::kFailedPrecondition);
    EXPECT_NE(r[i].status().message().find("nan.tiff: detection " + std::to_string(i) + " (sign)"), std::string::npos);
    EXPECT_NE(r[i].status().message().find("no valid depth"), std::string::npos);
  }
  // Zeros in a millimetre image are the same.
  cv::Mat zeros(cam.height, cam.width, CV_16UC1, cv::Scalar(0));
  EXPECT_EQ(PerceiveBox(cam, zeros, nullptr, box, {}, "z").status().code(), core::StatusCode::kFailedPrecondition);
}

// Images of the wrong size or type are refused, naming both inputs.
TEST(PerceptionTest, MismatchedInputsNameTheFiles) {
  const CameraModel cam = TestCamera();
  const cv::Mat small(480, 640, CV_32FC1, cv::Scalar(1.0f));
  core::Status st = CheckFrameInputs(cam, "cam.json", small, "d.png", nullptr, "");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("d.png"), std::string::npos);
  EXPECT_NE(st.message().find("cam.json"), std::string::npos);
  const cv::Mat rgb8(cam.height, cam.width, CV_8UC3);
  EXPECT_FALSE(CheckFrameInputs(cam, "cam.json", rgb8, "d.png", nullptr, "").ok());  // colour as depth
  const cv::Mat depth(cam.height, cam.width, CV_16UC1, cv::Scalar(1000));
  EXPECT_TRUE(CheckFrameInputs(cam, "cam.json", depth, "d.png", &rgb8, "c.png").ok());
  const cv::Mat grey(cam.height, cam.width, CV_8UC1);
  st = CheckFrameInputs(cam, "cam.json", depth, "d.png", &grey, "c.png");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("c.png"), std::string::npos);
}

// The colour is the object's, not the wall's, even when the wall fills most of the box.
TEST(ColourTest, DominantColourIsTheObjectsNotTheWalls) {
  const CameraModel cam = TestCamera();
  const SceneObject hydrant{{0.0, 0.4, 2.5}, 0.35, 0.7, {20, 30, 210}, "fire_hydrant"};
  const auto scene = Render(cam, 6.0, kWallBgr, {hydrant}, 0.1, 5);
  BoxDetection box = BoxOf(cam, hydrant);
  box.x2 += 1.5 * (box.x2 - box.x1);
  auto r = PerceiveBox(cam, scene.depth, &scene.bgr, box, {}, "hydrant");
  ASSERT_TRUE(r.ok());
  ASSERT_TRUE(r->colour.has_value());
  EXPECT_EQ(r->colour->name, "red");
  EXPECT_EQ(r->colour->rgb, (std::array<int, 3>{210, 30, 20}));
  // Without the depth mask the wall would win.
  auto blind = DominantColour(scene.bgr, cv::Rect(static_cast<int>(box.x1), static_cast<int>(box.y1),
                                                  static_cast<int>(box.x2 - box.x1), static_cast<int>(box.y2 - box.y1)),
                              nullptr, 0, 0, 2048, "blind");
  ASSERT_TRUE(blind.ok());
  EXPECT_EQ(blind->name, "blue");
}

// Each palette colour is named from a typical RGB.
TEST(ColourTest, PaletteNamesTypicalColours) {
  struct Case {
    cv::Vec3b bgr;
    const char* name;
  };
  const Case cases[] = {{{0, 0, 0}, "black"},       {{255, 255, 255}, "white"}, {{128, 128, 128}, "grey"},
                        {{0, 0, 200}, "red"},       {{0, 200, 0}, "green"},     {{200, 0, 0}, "blue"},
                        {{0, 220, 230}, "yellow"},  {{30, 70, 130}, "brown"},   {{180, 0, 200}, "red"}};
  for (const Case& c : cases) {
    const cv::Mat img(8, 8, CV_8UC3, cv::Scalar(c.bgr[0], c.bgr[1], c.bgr[2]));
    auto r = DominantColour(img, cv::Rect(0, 0, 8, 8), nullptr, 0, 0, 64, "patch");
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->name, c.name) << "bgr " << c.bgr;
    EXPECT_EQ(r->rgb[0], c.bgr[2]);
  }
  for (const std::string& name : Palette()) EXPECT_FALSE(name.empty());
}

// The core detection carries the camera-frame centre, covariance, size and colour name.
TEST(PerceptionTest, CoreDetectionCarriesTheResult) {
  const CameraModel cam = TestCamera();
  const SceneObject o{{0.5, 0.1, 3.0}, 0.5, 0.8, {0, 200, 0}, "plant"};
  const auto scene = Render(cam, 9.0, kWallBgr, {o});
  auto r = PerceiveBox(cam, scene.depth, &scene.bgr, BoxOf(cam, o, 1.0, 0.77), {}, "plant");
  ASSERT_TRUE(r.ok());
  const core::Detection d = ToCoreDetection(*r);
  EXPECT_EQ(d.class_name, "plant");
  EXPECT_DOUBLE_EQ(d.score, 0.77);
  EXPECT_EQ(d.centre, r->cam_p);
  ASSERT_TRUE(d.covariance.has_value());
  EXPECT_EQ(*d.covariance, r->cam_cov);
  EXPECT_EQ(d.colour, "green");
  ASSERT_TRUE(d.size.has_value());
  EXPECT_NEAR(d.size->x(), 0.5, 0.01);
  EXPECT_NEAR(d.size->y(), 0.8, 0.01);
}

}  // namespace
}  // namespace oltsm::perception
