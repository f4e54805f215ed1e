#include "core/similarity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace oltsm::core {
namespace {

SimilarityOptions NoYaw() {
  SimilarityOptions o;
  o.yaw_window_deg = 0.0;
  return o;
}

// eq. 4 on hand-computed vectors.
TEST(SimilarityTest, EdgeCosineMatchesHandComputation) {
  EXPECT_NEAR(EdgeCosine({1, 0, 0}, {1, 1, 0}), 1.0 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(EdgeCosine({1, 2, 2}, {2, 0, 0}), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(EdgeCosine({1, 0, 0}, {-3, 0, 0}), -1.0, 1e-12);
  EXPECT_EQ(EdgeCosine({0, 0, 0}, {1, 0, 0}), 0.0);
}

// eq. 5 × the metric term on hand-computed vectors.
TEST(SimilarityTest, WalkScoreMatchesHandComputation) {
  const std::vector<Eigen::Vector3d> q{{1, 0, 0}, {0, 2, 0}};
  const std::vector<Eigen::Vector3d> m{{1, 1, 0}, {0, 2, 0}};
  const SimilarityOptions o = NoYaw();
  const WalkPairScore s = ScoreEdgeVectors(q, m, o);
  ASSERT_TRUE(s.accepted);
  const double s_mn = (1.0 / std::sqrt(2.0) + 1.0) / 2.0;
  const double sigma1 = o.sigma0_m * o.sigma0_m + std::pow(o.sigma_per_m * std::sqrt(2.0), 2);
  const double metric = std::exp(-(1.0 / (2.0 * sigma1)));
  EXPECT_NEAR(s.s_theta, s_mn, 1e-12);
  EXPECT_NEAR(s.metric, metric, 1e-12);
  EXPECT_NEAR(s.score, s_mn * metric, 1e-12);
}

// Equal codes and directions but 2 m vs 8 m edges: eq. 5 alone ties, the
// metric term does not.
TEST(SimilarityTest, EdgeLengthSeparatesScaledWalks) {
  const std::vector<Eigen::Vector3d> q{{2, 0, 0}, {0, 2, 0}};
  const std::vector<Eigen::Vector3d> short_m{{2, 0, 0}, {0, 2, 0}};
  const std::vector<Eigen::Vector3d> long_m{{8, 0, 0}, {0, 8, 0}};
  const WalkPairScore a = ScoreEdgeVectors(q, short_m, SimilarityOptions{});
  const WalkPairScore b = ScoreEdgeVectors(q, long_m, SimilarityOptions{});
  EXPECT_NEAR(a.s_theta, b.s_theta, 1e-12);  // scale-invariant part equal
  EXPECT_GT(a.score, 0.9);
  EXPECT_LT(b.score, 1e-3);
}

// A reversed walk (every edge negated) has S^θ < 0 and is rejected, even
// with the ±20° yaw allowance.
TEST(SimilarityTest, ReversedWalkIsRejected) {
  const std::vector<Eigen::Vector3d> q{{2, 1, 0}, {1, 3, 0}, {-2, 1, 0}};
  std::vector<Eigen::Vector3d> rev;
  for (const auto& v : q) rev.push_back(-v);
  const WalkPairScore s = ScoreEdgeVectors(q, rev, SimilarityOptions{});
  EXPECT_FALSE(s.accepted);
  EXPECT_EQ(s.score, 0.0);
  EXPECT_TRUE(ScoreEdgeVectors(q, q, SimilarityOptions{}).accepted);
}

// A small heading error is absorbed inside the window, a large one is not.
TEST(SimilarityTest, YawWithinWindowIsAbsorbed) {
  const std::vector<Eigen::Vector3d> m{{4, 0, 0}, {0, 3, 0}};
  auto rot = [](double deg, const Eigen::Vector3d& v) {
    const double a = deg * M_PI / 180;
    return Eigen::Vector3d(std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y(), v.z());
  };
  const std::vector<Eigen::Vector3d> q15{rot(15, m[0]), rot(15, m[1])};
  const std::vector<Eigen::Vector3d> q60{rot(60, m[0]), rot(60, m[1])};
  const WalkPairScore a = ScoreEdgeVectors(q15, m, SimilarityOptions{});
  EXPECT_GT(a.score, 0.99);
  EXPECT_NEAR(a.yaw_rad, -15 * M_PI / 180, 1e-9);
  EXPECT_LT(ScoreEdgeVectors(q60, m, SimilarityOptions{}).score, 0.01);
}

// Colour: equal or unknown is compatible.
TEST(SimilarityTest, ColourCompatibility) {
  EXPECT_TRUE(ColoursCompatible("red", "red"));
  EXPECT_TRUE(ColoursCompatible("", "red"));
  EXPECT_FALSE(ColoursCompatible("red", "blue"));
}

// eq. 6: the node score is normalised by the query node's walks, so map
// walks the query cannot see cost nothing, unmatched query walks do.
TEST(SimilarityTest, NodeScoreIsNormalisedByQueryWalks) {
  auto walk = [](std::uint64_t code, Eigen::Vector3d a, Eigen::Vector3d b) {
    Walk w;
    w.length = 3;
    w.code = ClassCode{3, code};
    w.code_hash = MixHash(code);
    w.vectors[0] = a;
    w.vectors[1] = b;
    return w;
  };
  const Walk w1 = walk(11, {2, 0, 0}, {0, 2, 0});
  const Walk w2 = walk(22, {1, 1, 0}, {3, 0, 0});
  const Walk w3 = walk(33, {0, 4, 0}, {1, 0, 0});
  auto by_hash = [](const Walk& a, const Walk& b) { return a.code_hash < b.code_hash; };
  std::vector<Walk> q2, q3, m2, m3;
  q2.push_back(w1);
  q2.push_back(w2);
  q3 = q2;
  q3.push_back(w3);
  m2 = q2;
  m3 = q3;
  std::sort(m2.begin(), m2.end(), by_hash);
  std::sort(m3.begin(), m3.end(), by_hash);
  const NodeSimilarity exact = ScoreNode(q2, m2, SimilarityOptions{});
  const NodeSimilarity extra_map = ScoreNode(q2, m3, SimilarityOptions{});
  const NodeSimilarity extra_query = ScoreNode(q3, m2, SimilarityOptions{});
  EXPECT_NEAR(exact.score, 1.0, 1e-12);
  EXPECT_NEAR(extra_map.score, 1.0, 1e-12);
  EXPECT_NEAR(extra_query.score, 2.0 / 3.0, 1e-12);
  EXPECT_EQ(exact.matched_walks, 2);
}

}  // namespace
}  // namespace oltsm::core
