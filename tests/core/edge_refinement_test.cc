#include "core/edge_refinement.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

// Inverse-variance weighting by hand: σ² 0.04 and 0.01 → d = (0.04·1.5 + 0.01·1.0)/0.05... per axis.
TEST(EdgeRefinementTest, InverseVarianceWeightedMeanByHand) {
  Edge e;
  e.i = NodeId{1};
  e.j = NodeId{2};
  e.d = Eigen::Vector3d(1.0, 0, 0);
  e.cov = Eigen::Matrix3d::Identity() * 0.04;
  e.n_obs = 1;
  // Measurement 1.2 with variance 0.01: d' = (1.0/0.04 + 1.2/0.01) / (1/0.04 + 1/0.01) = 1.16.
  ASSERT_EQ(RefineEdge(e, NodeId{1}, {1.2, 0, 0}, Eigen::Matrix3d::Identity() * 0.01), RefineOutcome::kRefined);
  EXPECT_NEAR(e.d.x(), 1.16, 1e-12);
  EXPECT_NEAR(e.cov(0, 0), 0.008, 1e-12);  // (25 + 100)⁻¹
  EXPECT_EQ(e.n_obs, 2);
  // The same measurement from j's side is negated.
  Edge f = e;
  ASSERT_EQ(RefineEdge(f, NodeId{2}, {-1.16, 0, 0}, Eigen::Matrix3d::Identity() * 0.008), RefineOutcome::kRefined);
  EXPECT_NEAR(f.d.x(), 1.16, 1e-12);
}

// A measurement beyond 3σ (Mahalanobis on Σ_d + Σ_m) is rejected and counted; 2.9σ is kept.
TEST(EdgeRefinementTest, BeyondThreeSigmaIsRejectedAndCounted) {
  Edge e;
  e.i = NodeId{1};
  e.j = NodeId{2};
  e.d = Eigen::Vector3d(2.0, 0, 0);
  e.cov = Eigen::Matrix3d::Identity() * 0.005;
  const Eigen::Matrix3d m = Eigen::Matrix3d::Identity() * 0.005;  // S = 0.01 → σ = 0.1
  EXPECT_EQ(RefineEdge(e, NodeId{1}, {2.31, 0, 0}, m), RefineOutcome::kRejected);
  EXPECT_EQ(e.rejected, 1);
  EXPECT_EQ(e.d.x(), 2.0);
  EXPECT_NEAR(EdgeMahalanobis(e, {2.29, 0, 0}, m), 2.9, 1e-9);
  EXPECT_EQ(RefineEdge(e, NodeId{1}, {2.29, 0, 0}, m), RefineOutcome::kRefined);
  EXPECT_EQ(e.rejected, 1);
}

}  // namespace
}  // namespace oltsm::core
