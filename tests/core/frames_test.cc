#include "core/frames.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace oltsm::core {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

void ExpectNear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol = 1e-9) {
  EXPECT_NEAR(a.x(), b.x(), tol);
  EXPECT_NEAR(a.y(), b.y(), tol);
  EXPECT_NEAR(a.z(), b.z(), tol);
}

// A standard forward-looking optical camera: optical z → body x, x → −y, y → −z.
Eigen::Matrix3d BodyRotationOfForwardCamera() {
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(0, -1, 0);
  R.col(1) = Eigen::Vector3d(0, 0, -1);
  R.col(2) = Eigen::Vector3d(1, 0, 0);
  return R;
}

// The paper's Algorithm 1 (NWU) and our ENU path give the same point at the
// headings DESIGN §2 names.
TEST(FramesTest, Algorithm1NwuAgreesWithEnuAtSeveralHeadings) {
  const Eigen::Vector3d body_p(3.0, 1.5, 0.4);
  for (double heading : {0.0, 90.0, 200.0}) {
    Attitude att;
    att.compass_heading_deg = heading;
    const Eigen::Vector3d enu = HeadingRotationFromBody(att) * body_p;
    const Eigen::Vector3d paper = EnuFromNwu(PaperAlgorithm1Nwu(body_p, heading));
    ExpectNear(enu, paper);
  }
}

// Heading 0 faces north, 90 faces east: a point straight ahead lands there.
TEST(FramesTest, CompassHeadingPointsBodyForwardAlongIt) {
  Attitude north;
  north.compass_heading_deg = 0.0;
  ExpectNear(HeadingRotationFromBody(north) * Eigen::Vector3d(2, 0, 0), Eigen::Vector3d(0, 2, 0));
  Attitude east;
  east.compass_heading_deg = 90.0;
  ExpectNear(HeadingRotationFromBody(east) * Eigen::Vector3d(2, 0, 0), Eigen::Vector3d(2, 0, 0));
  // Body left (y) at heading 90 is north.
  ExpectNear(HeadingRotationFromBody(east) * Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 1, 0));
}

// The extrinsic is the camera's pose in the body (B = R·C + T); applying its
// inverse instead lands the point somewhere else, and this test sees it.
TEST(FramesTest, InvertedExtrinsicIsCaught) {
  Extrinsics ext;
  const Eigen::Matrix3d pitch_down = Eigen::AngleAxisd(15.0 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  ext.body_T_cam.linear() = pitch_down * BodyRotationOfForwardCamera();
  ext.body_T_cam.translation() = Eigen::Vector3d(0.3, 0, 0);
  const Eigen::Vector3d cam_p(0, 0, 2.0);  // 2 m along the optical axis
  const Eigen::Vector3d expected(0.3 + 2.0 * std::cos(15 * kDeg), 0, -2.0 * std::sin(15 * kDeg));
  Attitude att;
  att.compass_heading_deg = 90.0;  // facing east: ENU x = body x, ENU y = body y
  ExpectNear(HeadingPointFromCamera(HeadingRotationFromBody(att), ext, cam_p), expected);

  Extrinsics inverted;
  inverted.body_T_cam = ext.body_T_cam.inverse();
  const Eigen::Vector3d wrong = HeadingPointFromCamera(HeadingRotationFromBody(att), inverted, cam_p);
  EXPECT_GT((wrong - expected).norm(), 0.5);
}

// Roll and pitch from the orientation are used; yaw comes from the compass
// when both are given.
TEST(FramesTest, OrientationGivesRollPitchCompassGivesYaw) {
  Attitude att;
  const double roll = 5 * kDeg, pitch = -8 * kDeg, yaw = 30 * kDeg;
  att.enu_q_body = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                      Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                      Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
  const Eigen::Matrix3d from_q = HeadingRotationFromBody(att);
  EXPECT_TRUE(from_q.isApprox(att.enu_q_body->toRotationMatrix(), 1e-9));

  att.compass_heading_deg = 0.0;  // yaw_enu = 90°
  const Eigen::Matrix3d with_compass = HeadingRotationFromBody(att);
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(90 * kDeg, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                       .toRotationMatrix();
  EXPECT_TRUE(with_compass.isApprox(expected, 1e-9));
}

// Compass degrees and ENU yaw convert both ways.
TEST(FramesTest, CompassAndEnuYawRoundTrip) {
  for (double h : {0.0, 45.0, 90.0, 179.0, 200.0, 359.5}) {
    EXPECT_NEAR(CompassDegFromYawEnu(YawEnuFromCompassDeg(h)), h, 1e-9);
  }
  EXPECT_NEAR(WrapDeg180(190.0), -170.0, 1e-12);
  EXPECT_NEAR(WrapDeg180(-180.0), 180.0, 1e-12);
}

}  // namespace
}  // namespace oltsm::core
