#include "core/association.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace oltsm::core {
namespace {

Observation Obs(ClassId c, Eigen::Vector3d p, const SensorNoise& noise = {}) {
  Observation o;
  o.class_id = c;
  o.heading_p = p;
  o.range_m = p.norm();
  o.gate_m = EuclideanGate(o.range_m, noise);
  return o;
}

// S^D by hand: 3·sqrt(σ0² + (z²σd/(fB))² + (σψ z)²) near (2 m) and far (15 m).
TEST(AssociationTest, EuclideanGateGrowsWithRangeAsComputedByHand) {
  SensorNoise n;  // σ0 0.05, σd 0.1 px, f 700, B 0.12, σψ 3°, k 3
  const double sp = 3.0 * std::numbers::pi / 180.0;
  // z = 2: σz = 4·0.1/84 = 0.004762; σψ z = 0.104720.
  const double near = 3.0 * std::sqrt(0.05 * 0.05 + 0.004762 * 0.004762 + (sp * 2) * (sp * 2));
  // z = 15: σz = 225·0.1/84 = 0.267857; σψ z = 0.785398.
  const double far = 3.0 * std::sqrt(0.05 * 0.05 + 0.267857 * 0.267857 + (sp * 15) * (sp * 15));
  EXPECT_NEAR(EuclideanGate(2.0, n), near, 1e-5);
  EXPECT_NEAR(EuclideanGate(15.0, n), far, 1e-5);
  EXPECT_NEAR(near, 0.3484, 1e-3);
  EXPECT_NEAR(far, 2.4940, 1e-3);
  EXPECT_NEAR(StereoDepthSigma(10.0, n), 100 * 0.1 / 84.0, 1e-12);
}

// A near detection 0.5 m off its node is outside S^D; a far one 0.5 m off is inside.
TEST(AssociationTest, GateRejectsNearOffsetAcceptsSameOffsetFar) {
  const ClassId door{0};
  const ClassId sign{1};
  std::vector<AssociationCandidate> cands = {
      {NodeId{1}, door, {2.0, 0, 0}}, {NodeId{2}, sign, {0, 3, 0}}, {NodeId{3}, sign, {0, -3, 0}}};
  const MotionPrior prior{Eigen::Vector3d::Zero(), 0.2};
  // Robot at the origin, door at 2 m seen at 2.5 m (S^D(2.5) = 0.42); two signs pin the translation.
  const std::vector<Observation> signs = {Obs(sign, {0, 3, 0}), Obs(sign, {0, -3, 0})};
  std::vector<Observation> obs = signs;
  obs.push_back(Obs(door, {2.5, 0, 0}));
  AssociationResult r = Associate(obs, cands, prior);
  ASSERT_TRUE(r.accepted);
  EXPECT_EQ(r.pairs.size(), 2u);  // the signs only
  // The same 0.5 m offset at 15 m (S^D(15.5) = 2.6) is inside the gate.
  cands[0].position = {15.0, 0, 0};
  obs = signs;
  obs.push_back(Obs(door, {15.5, 0, 0}));
  r = Associate(obs, cands, prior);
  ASSERT_TRUE(r.accepted);
  EXPECT_EQ(r.pairs.size(), 3u);
}

// Two inliers are needed when the gate leaves several hypotheses; one suffices when it leaves one.
TEST(AssociationTest, SingleInlierOnlyWhenGateLeavesOneCandidate) {
  const ClassId door{0};
  const MotionPrior prior{Eigen::Vector3d::Zero(), 0.5};
  AssociationResult one = Associate({Obs(door, {3, 1, 0})}, {{NodeId{1}, door, {3.1, 1, 0}}}, prior);
  EXPECT_TRUE(one.accepted);
  EXPECT_EQ(one.hypotheses, 1u);
  // Two doors 0.6 m apart both inside the gate: one detection cannot decide.
  AssociationResult two =
      Associate({Obs(door, {3, 1, 0})}, {{NodeId{1}, door, {3.1, 1, 0}}, {NodeId{2}, door, {3.1, 1.6, 0}}}, prior);
  EXPECT_FALSE(two.accepted);
}

// Doors every 3 m: the translation found is the true one, never one spacing off.
TEST(AssociationTest, DoorCorridorTranslationIsNotShiftedBySpacing) {
  const ClassId door{0};
  std::vector<AssociationCandidate> cands;
  for (int k = 0; k < 10; ++k) cands.push_back({NodeId{k + 1}, door, {3.0 * k, 1.5, 0}});
  const Eigen::Vector3d robot(7.9, 0, 0);
  std::vector<Observation> obs;
  for (int k = 3; k < 7; ++k) obs.push_back(Obs(door, Eigen::Vector3d(3.0 * k, 1.5, 0) - robot));
  // Predicted 0.4 m behind the truth, v_max·Δt gate.
  const MotionPrior prior{Eigen::Vector3d(7.5, 0, 0), MotionGateRadius(false, 0, 2.0, 0.1, 0.5)};
  const AssociationResult r = Associate(obs, cands, prior);
  ASSERT_TRUE(r.accepted);
  EXPECT_LT((r.robot_p - robot).norm(), 1e-9);
  for (std::size_t i = 0; i < r.pairs.size(); ++i) EXPECT_EQ(r.pairs[i].second, NodeId{static_cast<std::int64_t>(i) + 4});
}

// The motion gate follows odometry (base + 10 % of the delta) or v_max·Δt.
TEST(AssociationTest, MotionGateRadiusFromOdometryOrVmax) {
  EXPECT_DOUBLE_EQ(MotionGateRadius(true, 2.0, 2.0, 10.0, 0.5), 0.7);
  EXPECT_DOUBLE_EQ(MotionGateRadius(false, 0.0, 2.0, 0.1, 0.5), 0.7);
  EXPECT_DOUBLE_EQ(MotionGateRadius(false, 0.0, 2.0, 1.0, 0.5), 2.5);
}

// A heading error of 4° is estimated from well-spread inliers and corrected.
TEST(AssociationTest, YawErrorIsEstimatedFromInliers) {
  const ClassId c{0};
  std::vector<AssociationCandidate> cands = {
      {NodeId{1}, c, {4, 3, 0}}, {NodeId{2}, c, {6, -3, 0}}, {NodeId{3}, c, {2, -4, 0}}, {NodeId{4}, c, {8, 4, 0}}};
  const double err = 4.0 * std::numbers::pi / 180.0;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(-err, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::vector<Observation> obs;
  for (const auto& cand : cands) obs.push_back(Obs(c, R * cand.position));
  const AssociationResult r = Associate(obs, cands, MotionPrior{Eigen::Vector3d::Zero(), 0.5});
  ASSERT_TRUE(r.accepted);
  EXPECT_EQ(r.pairs.size(), 4u);
  EXPECT_NEAR(r.yaw_correction_rad, err, 1e-6);
  EXPECT_LT(r.robot_p.norm(), 1e-6);
}

}  // namespace
}  // namespace oltsm::core
