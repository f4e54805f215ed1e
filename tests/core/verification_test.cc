#include "core/verification.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/core/test_worlds.h"

namespace oltsm::core {
namespace {

// Random cases: k inliers under a random yaw and translation, plus outliers.
std::vector<Correspondence> RandomCase(std::mt19937_64& rng, int inliers, int outliers, double yaw_deg) {
  std::uniform_real_distribution<double> u(-10, 10);
  std::normal_distribution<double> noise(0, 0.05);
  const Eigen::Vector3d t(u(rng), u(rng), 0);
  std::vector<Correspondence> out;
  for (int i = 0; i < inliers + outliers; ++i) {
    Correspondence c;
    c.query_index = i;
    c.node = NodeId{i + 1};
    c.component = ComponentId{1};
    c.query_p = Eigen::Vector3d(u(rng), u(rng), 0.3 * u(rng));
    if (i < inliers) {
      c.map_p = testing::RotZDeg(yaw_deg, c.query_p) + t + Eigen::Vector3d(noise(rng), noise(rng), 0);
    } else {
      c.map_p = Eigen::Vector3d(3 * u(rng), 3 * u(rng), u(rng));
    }
    out.push_back(c);
  }
  std::shuffle(out.begin(), out.end(), rng);
  return out;
}

// The exact max clique and the 1-point RANSAC fast path find the same
// inlier sets on random cases.
TEST(VerificationTest, MaxCliqueAndRansacAgreeOnRandomCases) {
  std::mt19937_64 rng(17);
  std::uniform_int_distribution<int> n_in(3, 12), n_out(0, 20);
  std::uniform_real_distribution<double> yaw(-20, 20);
  VerificationOptions o;
  int agree = 0;
  const int cases = 100;
  for (int k = 0; k < cases; ++k) {
    const double y = yaw(rng);
    const auto pairs = RandomCase(rng, n_in(rng), n_out(rng), y);
    const auto clique = MaxConsistentSet(pairs, y * M_PI / 180, o);
    const auto ransac = RansacTranslation(pairs, y * M_PI / 180, o);
    agree += clique == ransac ? 1 : 0;
    // Both through the full yaw search give the same pose.
    const VerificationResult a = Verify(pairs, o, true);
    const VerificationResult b = Verify(pairs, o, false);
    ASSERT_TRUE(a.ok && b.ok);
    EXPECT_EQ(a.inliers, b.inliers);
    EXPECT_NEAR(a.yaw_rad, y * M_PI / 180, 1.5 * M_PI / 180);
  }
  EXPECT_GE(agree, cases * 95 / 100);
}

// Beyond ~40 pairs the greedy clique still finds a planted clique.
TEST(VerificationTest, GreedyCliqueFindsPlantedSetBeyondExactLimit) {
  std::mt19937_64 rng(3);
  const auto pairs = RandomCase(rng, 15, 45, 5.0);
  const auto set = MaxConsistentSet(pairs, 5.0 * M_PI / 180, VerificationOptions{});
  EXPECT_GE(set.size(), 14u);
}

// Classes match (true correspondences) but the geometry is mirrored: no
// rotation within the window makes three of them consistent.
TEST(VerificationTest, MirroredGeometryIsRejected) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> u(-8, 8);
  int accepted = 0;
  for (int k = 0; k < 50; ++k) {
    std::vector<Correspondence> pairs;
    for (int i = 0; i < 10; ++i) {
      Correspondence c;
      c.query_index = i;
      c.node = NodeId{i + 1};
      c.component = ComponentId{1};
      // x spread in distinct 1.6 m bins so no two points mirror onto each other.
      c.map_p = Eigen::Vector3d(-8 + 1.6 * i + 0.2 * u(rng) / 8, u(rng), 0);
      c.query_p = Eigen::Vector3d(-c.map_p.x(), c.map_p.y(), 0);  // mirrored
      pairs.push_back(c);
    }
    accepted += Verify(pairs, VerificationOptions{}).ok ? 1 : 0;
    // The unmirrored geometry is accepted.
    for (auto& c : pairs) c.query_p = c.map_p;
    EXPECT_TRUE(Verify(pairs, VerificationOptions{}).ok);
  }
  EXPECT_EQ(accepted, 0);
}

// Pairs in different components are never consistent.
TEST(VerificationTest, DifferentComponentsNeverConsistent) {
  Correspondence a{0, NodeId{1}, ComponentId{1}, {0, 0, 0}, {0, 0, 0}, 1};
  Correspondence b{1, NodeId{2}, ComponentId{1}, {1, 0, 0}, {1, 0, 0}, 1};
  EXPECT_TRUE(PairsConsistent(a, b, 0, VerificationOptions{}));
  b.component = ComponentId{7};
  EXPECT_FALSE(PairsConsistent(a, b, 0, VerificationOptions{}));
}

}  // namespace
}  // namespace oltsm::core
