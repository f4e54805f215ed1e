#include "core/tentatives.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

Observation Obs(double score) {
  Observation o;
  o.class_id = ClassId{0};
  o.score = score;
  o.gate_m = 0.5;
  return o;
}

// Promotion after m = 3 frames spanning ≥ 0.3 s, and not before.
TEST(TentativesTest, PromotedAfterThreeFramesSpanningPointThreeSeconds) {
  MappingThresholds th;  // m = 3, 0.3 s, min score 0.5
  TentativeSet set;
  const Eigen::Vector3d p(2, 1, 0);
  int id = set.Observe(Obs(0.8), p, Stamp::FromSeconds(0.0), 0);
  EXPECT_TRUE(set.Ready(th, 0).empty());
  EXPECT_EQ(set.Observe(Obs(0.8), p, Stamp::FromSeconds(0.1), 1), id);
  EXPECT_EQ(set.Observe(Obs(0.8), p, Stamp::FromSeconds(0.2), 2), id);
  EXPECT_TRUE(set.Ready(th, 2).empty());  // 3 frames but only 0.2 s
  set.Observe(Obs(0.8), p, Stamp::FromSeconds(0.3), 3);
  ASSERT_EQ(set.Ready(th, 3).size(), 1u);
  EXPECT_EQ(set.Ready(th, 3)[0], id);
}

// Three frames over a long span are not enough below the mean score threshold.
TEST(TentativesTest, LowMeanScoreIsNotPromoted) {
  MappingThresholds th;
  TentativeSet set;
  for (int k = 0; k < 3; ++k) set.Observe(Obs(k == 0 ? 0.9 : 0.2), {1, 1, 0}, Stamp::FromSeconds(0.2 * k), k);
  EXPECT_TRUE(set.Ready(th, 2).empty());  // mean 0.433 < 0.5
}

// Observations beyond the gate start a new tentative; stale ones expire.
TEST(TentativesTest, GateSeparatesAndGapExpires) {
  TentativeSet set;
  const int a = set.Observe(Obs(0.8), {0, 0, 0}, Stamp::FromSeconds(0), 0);
  const int b = set.Observe(Obs(0.8), {2, 0, 0}, Stamp::FromSeconds(0), 0);
  EXPECT_NE(a, b);
  set.Observe(Obs(0.8), {2.1, 0, 0}, Stamp::FromSeconds(2.0), 1);
  set.Expire(Stamp::FromSeconds(2.0), 1.0);
  ASSERT_EQ(set.items().size(), 1u);
  EXPECT_EQ(set.items()[0].id, b);
  EXPECT_NEAR(set.items()[0].position().x(), 2.05, 1e-12);
}

// Co-observed tentatives become co-observed nodes when one is promoted.
TEST(TentativesTest, PromotionTurnsTentativeRelationsIntoNodeRelations) {
  TentativeSet set;
  const int a = set.Observe(Obs(0.8), {0, 0, 0}, Stamp::FromSeconds(0), 0);
  const int b = set.Observe(Obs(0.8), {3, 0, 0}, Stamp::FromSeconds(0), 0);
  set.CoObserveTentatives(a, b, {3, 0, 0}, Eigen::Matrix3d::Identity());
  set.Promoted(a, NodeId{7});
  const Tentative* tb = set.Find(b);
  ASSERT_NE(tb, nullptr);
  ASSERT_EQ(tb->co_observed.count(NodeId{7}), 1u);
  EXPECT_NEAR(tb->co_observed.at(NodeId{7}).mean().x(), -3.0, 1e-12);
  EXPECT_EQ(set.Find(a), nullptr);
}

}  // namespace
}  // namespace oltsm::core
