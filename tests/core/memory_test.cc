#include "core/memory.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

// The STG keeps the last 5 nodes, most recent first; re-touching reorders without change.
TEST(MemoryTest, ShortTermGraphKeepsFiveMostRecent) {
  ShortTermGraph stg;
  for (int k = 1; k <= 7; ++k) EXPECT_TRUE(stg.Touch(NodeId{k}, Eigen::Vector3d(k, 0, 0)));
  EXPECT_EQ(stg.size(), kShortTermSize);
  EXPECT_EQ(stg.entries().front().node, NodeId{7});
  EXPECT_EQ(stg.entries().back().node, NodeId{3});
  EXPECT_FALSE(stg.Touch(NodeId{5}, Eigen::Vector3d(5, 0, 0)));
  EXPECT_EQ(stg.entries().front().node, NodeId{5});
}

// The WG holds nodes within 3 hops of the STG, laid out from the STG's positions.
TEST(MemoryTest, WorkingGraphIsThreeHopsAnchoredAtStg) {
  Graph g;
  for (int k = 0; k < 8; ++k) g.AddNode(Node{});
  for (int k = 1; k < 8; ++k) {
    Edge e;
    e.i = NodeId{k};
    e.j = NodeId{k + 1};
    e.d = {1, 0, 0};
    e.cov = Eigen::Matrix3d::Identity() * 0.01;
    ASSERT_TRUE(g.SetEdge(e).ok());
  }
  ShortTermGraph stg;
  stg.Touch(NodeId{1}, Eigen::Vector3d(10, 5, 0));
  Result<WorkingGraph> wg = BuildWorkingGraph(g, stg);
  ASSERT_TRUE(wg.ok());
  EXPECT_EQ(wg->nodes.size(), 4u);  // 1 + 3 hops
  EXPECT_NEAR((wg->positions.at(NodeId{4}) - Eigen::Vector3d(13, 5, 0)).norm(), 0.0, 1e-9);
  // Merged-away STG ids resolve to their survivors.
  ASSERT_TRUE(g.MergeNodes(NodeId{2}, NodeId{1}).ok());
  EXPECT_TRUE(stg.Resolve(g));
  EXPECT_EQ(stg.entries().front().node, NodeId{2});
}

}  // namespace
}  // namespace oltsm::core
