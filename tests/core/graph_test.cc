#include "core/graph.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

Node MakeNode(int cls) {
  Node n;
  n.class_id = ClassId{cls};
  n.observations = 1;
  return n;
}

Edge MakeEdge(NodeId a, NodeId b, Eigen::Vector3d d, double var = 0.01) {
  Edge e;
  e.i = a;
  e.j = b;
  e.d = d;
  e.cov = Eigen::Matrix3d::Identity() * var;
  e.n_obs = 1;
  return e;
}

// Ids are serial in insertion order, starting at 1.
TEST(GraphTest, AddNodeAssignsSerialIds) {
  Graph g;
  EXPECT_EQ(g.AddNode(MakeNode(0)).value, 1);
  EXPECT_EQ(g.AddNode(MakeNode(1)).value, 2);
  EXPECT_EQ(g.node_count(), 2u);
  EXPECT_EQ(g.FindNode(NodeId{3}), nullptr);
  EXPECT_FALSE(g.GetNode(NodeId{3}).ok());
  EXPECT_EQ(g.GetNode(NodeId{2}).value().class_id.value, 1);
}

// An edge is stored once with i < j; reading it j → i gives −d_ij.
TEST(GraphTest, EdgeStoredOnceAndReversedOnWalk) {
  Graph g;
  const NodeId a = g.AddNode(MakeNode(0));
  const NodeId b = g.AddNode(MakeNode(0));
  ASSERT_TRUE(g.SetEdge(MakeEdge(b, a, Eigen::Vector3d(1, 2, 0))).ok());
  const Edge* e = g.FindEdge(a, b);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->i, a);
  EXPECT_EQ(e->j, b);
  EXPECT_TRUE(e->d.isApprox(Eigen::Vector3d(-1, -2, 0)));
  EXPECT_TRUE(g.Vector(b, a)->isApprox(Eigen::Vector3d(1, 2, 0)));
  EXPECT_EQ(g.edge_count(), 1u);
  EXPECT_FALSE(g.SetEdge(MakeEdge(a, a, Eigen::Vector3d(1, 0, 0))).ok());
  EXPECT_FALSE(g.SetEdge(MakeEdge(a, NodeId{9}, Eigen::Vector3d(1, 0, 0))).ok());
}

// Compass bearing: north 0°, east 90°, south 180°, west 270°.
TEST(GraphTest, CompassBearingIsClockwiseFromNorth) {
  EXPECT_NEAR(CompassBearingDeg({0, 1, 0}), 0.0, 1e-12);
  EXPECT_NEAR(CompassBearingDeg({1, 0, 0}), 90.0, 1e-12);
  EXPECT_NEAR(CompassBearingDeg({0, -1, 0}), 180.0, 1e-12);
  EXPECT_NEAR(CompassBearingDeg({-1, 0, 0}), 270.0, 1e-12);
}

// A merged-away id resolves to its survivor; its edges move over, shifted by
// the measured offset, and a shared neighbour's edges are fused.
TEST(GraphTest, MergedAwayIdResolvesToSurvivor) {
  Graph g;
  const NodeId s = g.AddNode(MakeNode(0));
  const NodeId m = g.AddNode(MakeNode(0));
  const NodeId k = g.AddNode(MakeNode(1));
  const NodeId q = g.AddNode(MakeNode(2));
  ASSERT_TRUE(g.SetEdge(MakeEdge(s, k, Eigen::Vector3d(2, 0, 0))).ok());
  ASSERT_TRUE(g.SetEdge(MakeEdge(m, k, Eigen::Vector3d(2.2, 0, 0))).ok());
  ASSERT_TRUE(g.SetEdge(MakeEdge(m, q, Eigen::Vector3d(0, 3, 0))).ok());
  ASSERT_TRUE(g.MergeNodes(s, m).ok());
  EXPECT_EQ(g.Resolve(m), s);
  EXPECT_TRUE(g.IsAlias(m));
  EXPECT_EQ(g.FindNode(m), g.FindNode(s));
  EXPECT_EQ(g.node_count(), 3u);
  EXPECT_EQ(g.alias_count(), 1u);
  EXPECT_EQ(g.FindNode(s)->observations, 2);
  // Equal variances: the fused vector is the mean.
  EXPECT_NEAR(g.Vector(s, k)->x(), 2.1, 1e-9);
  EXPECT_EQ(g.FindEdge(s, k)->n_obs, 2);
  EXPECT_TRUE(g.Vector(s, q)->isApprox(Eigen::Vector3d(0, 3, 0)));
  EXPECT_EQ(g.edge_count(), 2u);
}

// A copy is a snapshot: writes to the original do not show in it.
TEST(GraphTest, CopyIsAnIndependentSnapshot) {
  Graph g;
  for (int i = 0; i < 200; ++i) g.AddNode(MakeNode(i % 3));
  const Graph snapshot = g;
  g.MutableNode(NodeId{5})->observations = 42;
  g.AddNode(MakeNode(0));
  EXPECT_EQ(snapshot.FindNode(NodeId{5})->observations, 1);
  EXPECT_EQ(snapshot.node_count(), 200u);
  EXPECT_EQ(g.FindNode(NodeId{5})->observations, 42);
  EXPECT_EQ(g.node_count(), 201u);
}

// Components are named by their oldest node and join through edges.
TEST(GraphTest, ComponentIsNamedByOldestNode) {
  Graph g;
  const NodeId a = g.AddNode(MakeNode(0));
  const NodeId b = g.AddNode(MakeNode(0));
  const NodeId c = g.AddNode(MakeNode(0));
  ASSERT_TRUE(g.SetEdge(MakeEdge(b, c, Eigen::Vector3d(1, 0, 0))).ok());
  EXPECT_EQ(g.ComponentOf(c).value, b.value);
  EXPECT_EQ(g.ComponentOf(a).value, a.value);
  ASSERT_TRUE(g.SetEdge(MakeEdge(a, c, Eigen::Vector3d(1, 0, 0))).ok());
  EXPECT_EQ(g.ComponentOf(b).value, a.value);
}

// Storage loads nodes with their ids and aliases; duplicates are refused.
TEST(GraphTest, InsertNodeKeepsGivenIds) {
  Graph g;
  Node n = MakeNode(0);
  n.id = NodeId{7};
  ASSERT_TRUE(g.InsertNode(n).ok());
  EXPECT_EQ(g.InsertNode(n).code(), StatusCode::kAlreadyExists);
  ASSERT_TRUE(g.InsertAlias(NodeId{3}, NodeId{7}).ok());
  EXPECT_EQ(g.Resolve(NodeId{3}).value, 7);
  EXPECT_EQ(g.AddNode(MakeNode(1)).value, 8);
  EXPECT_EQ(g.NodeIds().size(), 2u);
}

}  // namespace
}  // namespace oltsm::core
