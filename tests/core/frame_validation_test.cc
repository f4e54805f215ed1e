#include <gtest/gtest.h>

#include <limits>

#include "core/frame.h"

namespace oltsm::core {
namespace {

Frame Good() {
  Frame f;
  f.robot_id = "r1";
  f.boot_id = "b1";
  f.attitude.compass_heading_deg = 90.0;
  Detection d;
  d.class_name = "door";
  d.score = 0.9;
  d.centre = Eigen::Vector3d(0.5, 0.2, 4.0);
  f.detections.push_back(d);
  return f;
}

MapSettings Settings() {
  MapSettings s;
  s.name = "m";
  s.landmark_classes = DefaultLandmarkClasses();
  return s;
}

// Each invalid input is refused with the offending field named.
TEST(FrameValidationTest, NamesTheOffendingField) {
  const MapSettings s = Settings();
  EXPECT_TRUE(ValidateFrame(Good(), s).ok());
  struct Case {
    void (*mutate)(Frame&);
    const char* field;
  };
  const Case cases[] = {
      {[](Frame& f) { f.robot_id.clear(); }, "/robot_id"},
      {[](Frame& f) { f.boot_id.clear(); }, "/boot_id"},
      {[](Frame& f) { f.seq = -1; }, "/seq"},
      {[](Frame& f) { f.attitude = Attitude{}; }, "/compass_heading_deg"},
      {[](Frame& f) { f.attitude.compass_heading_deg = std::numeric_limits<double>::quiet_NaN(); },
       "/compass_heading_deg"},
      {[](Frame& f) { f.attitude.enu_q_body = Eigen::Quaterniond(2, 0, 0, 0); }, "/orientation"},
      {[](Frame& f) { f.detections[0].score = 1.01; }, "/detections/0/score"},
      {[](Frame& f) { f.detections[0].score = -0.1; }, "/detections/0/score"},
      {[](Frame& f) { f.detections[0].class_name.clear(); }, "/detections/0/class_id"},
      {[](Frame& f) { f.detections[0].centre.x() = std::numeric_limits<double>::infinity(); }, "/detections/0/center"},
      {[](Frame& f) { f.detections[0].centre.z() = 500.0; }, "/detections/0/center"},
      {[](Frame& f) { f.detections[0].centre.z() = -1.0; }, "/detections/0/center"},
      {[](Frame& f) {
         Eigen::Matrix3d c = Eigen::Matrix3d::Identity();
         c(0, 1) = 0.5;
         f.detections[0].covariance = c;
       },
       "/detections/0/covariance"},
      {[](Frame& f) { f.detections[0].covariance = -Eigen::Matrix3d::Identity(); }, "/detections/0/covariance"},
  };
  for (const Case& c : cases) {
    Frame f = Good();
    c.mutate(f);
    const Status st = ValidateFrame(f, s);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << c.field;
    EXPECT_EQ(st.field(), c.field);
  }
}

// A body-frame centre may be behind the robot; only camera centres must be in front.
TEST(FrameValidationTest, BodyFrameCentreBehindIsAccepted) {
  Frame f = Good();
  f.detections_frame = SensorFrame::kBody;
  f.detections[0].centre = Eigen::Vector3d(-3, 0, 0);
  EXPECT_TRUE(ValidateFrame(f, Settings()).ok());
}

}  // namespace
}  // namespace oltsm::core
