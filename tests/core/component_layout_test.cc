#include "core/component_layout.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

Graph Chain(int n, double step, NodeId* first) {
  Graph g;
  NodeId prev;
  for (int k = 0; k < n; ++k) {
    const NodeId id = g.AddNode(Node{});
    if (k == 0) *first = id;
    if (prev.valid()) {
      Edge e;
      e.i = prev;
      e.j = id;
      e.d = {step, 0, 0};
      e.cov = Eigen::Matrix3d::Identity() * 0.01;
      EXPECT_TRUE(g.SetEdge(e).ok());
    }
    prev = id;
  }
  return g;
}

// Each component's oldest node is its origin and names it; a rebuild solves it exactly.
TEST(ComponentLayoutTest, OldestNodePinnedAtOriginAndNamesComponent) {
  NodeId first;
  Graph g = Chain(5, 2.0, &first);
  ComponentLayouts l;
  ASSERT_TRUE(l.Rebuild(g).ok());
  EXPECT_EQ(l.component_count(), 1u);
  EXPECT_EQ(l.ComponentOf(NodeId{4}), ComponentId{1});
  EXPECT_NEAR(l.Position(NodeId{1})->norm(), 0.0, 1e-12);
  EXPECT_NEAR(l.Position(NodeId{5})->x(), 8.0, 1e-9);
  EXPECT_EQ(l.Version(ComponentId{1}), 1);
}

// A merge keeps the older frame, shifts the younger, and bumps the version.
TEST(ComponentLayoutTest, MergeKeepsOlderFrameAndBumpsVersion) {
  ComponentLayouts l;
  l.AddNode(NodeId{1}, std::nullopt, Eigen::Vector3d::Zero());
  l.AddNode(NodeId{2}, ComponentId{1}, {3, 0, 0});
  l.AddNode(NodeId{3}, std::nullopt, Eigen::Vector3d::Zero());  // a second component at its own origin
  l.AddNode(NodeId{4}, ComponentId{3}, {1, 0, 0});
  ASSERT_EQ(l.component_count(), 2u);
  // Component 3's frame is component 1's shifted by (10, 5, 0).
  const ComponentId kept = l.Merge(ComponentId{3}, ComponentId{1}, Eigen::Vector3d(-10, -5, 0));
  EXPECT_EQ(kept, ComponentId{1});
  EXPECT_EQ(l.component_count(), 1u);
  EXPECT_NEAR((*l.Position(NodeId{4}) - Eigen::Vector3d(11, 5, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(l.Position(NodeId{2})->x(), 3.0, 1e-12);
  EXPECT_EQ(l.Version(ComponentId{1}), 2);
  EXPECT_EQ(l.Version(ComponentId{3}), 0);
}

}  // namespace
}  // namespace oltsm::core
