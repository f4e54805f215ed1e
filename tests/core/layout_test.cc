#include "core/layout.h"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "tests/core/test_worlds.h"

namespace oltsm::core {
namespace {

// Exact edges recover known positions to < 1 cm (oldest node pinned at the origin).
TEST(LayoutTest, ExactEdgesRecoverKnownPositions) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-20, 20);
  Graph g;
  std::vector<Eigen::Vector3d> truth;
  for (int k = 0; k < 60; ++k) {
    Node n;
    n.class_id = ClassId{k % 5};
    g.AddNode(n);
    truth.emplace_back(u(rng), u(rng), 0.1 * u(rng));
  }
  // Each node to its 4 nearest.
  for (int a = 0; a < 60; ++a) {
    std::vector<std::pair<double, int>> near;
    for (int b = 0; b < 60; ++b)
      if (b != a) near.emplace_back((truth[b] - truth[a]).norm(), b);
    std::sort(near.begin(), near.end());
    for (int k = 0; k < 4; ++k) {
      Edge e;
      e.i = NodeId{a + 1};
      e.j = NodeId{near[k].second + 1};
      e.d = truth[near[k].second] - truth[a];
      e.cov = Eigen::Matrix3d::Identity() * 0.01;
      ASSERT_TRUE(g.SetEdge(e).ok());
    }
  }
  Result<Positions> p = SolveLayout(g, g.NodeIds(), {});
  ASSERT_TRUE(p.ok());
  for (int k = 0; k < 60; ++k) {
    const auto it = p->find(NodeId{k + 1});
    if (it == p->end()) continue;  // another component of the kNN graph
    EXPECT_LT((it->second - (truth[k] - truth[0])).norm(), 0.01) << "node " << k + 1;
  }
  EXPECT_GE(p->size(), 30u);
}

// The sparse solve equals the dense solve of the same normal equations
// (anisotropic covariances, two anchors, an anchor–anchor edge, a node off
// the anchors' component left out), to 1e-9 relative.
TEST(LayoutTest, SparseSolveMatchesDenseNormalEquations) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  Graph g;
  const int count = 40;
  for (int k = 0; k < count + 2; ++k) {
    Node n;
    n.class_id = ClassId{k % 3};
    g.AddNode(n);
  }
  std::vector<Edge> edges;
  const auto add = [&](int a, int c) {
    Edge e;
    e.i = NodeId{a + 1};
    e.j = NodeId{c + 1};
    e.d = Eigen::Vector3d(5 * u(rng), 5 * u(rng), u(rng));
    Eigen::Matrix3d m = Eigen::Matrix3d::Identity() * 0.05;
    for (int r = 0; r < 3; ++r)
      for (int q = 0; q < 3; ++q) m(r, q) += 0.1 * u(rng);
    e.cov = m * m.transpose() + Eigen::Matrix3d::Identity() * 0.01;
    ASSERT_TRUE(g.SetEdge(e).ok());
    edges.push_back(e);
  };
  for (int k = 1; k < count; ++k) add(k - 1, k);  // a chain, then chords
  for (int k = 0; k + 5 < count; k += 3) add(k, k + 5);
  add(count, count + 1);  // a pair off the anchors' component
  const std::vector<LayoutAnchor> anchors{{NodeId{1}, Eigen::Vector3d(1, 2, 0)},
                                          {NodeId{2}, Eigen::Vector3d(4, -1, 0.5)}};
  std::vector<NodeId> nodes = g.NodeIds();
  std::shuffle(nodes.begin(), nodes.end(), rng);
  Result<Positions> p = SolveLayout(g, nodes, anchors);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->size(), static_cast<std::size_t>(count));
  EXPECT_EQ(p->count(NodeId{count + 1}), 0u);
  // Dense normal equations over nodes 3..count (0-based 2..count-1).
  const int nf = count - 2, n = 3 * nf;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  const auto fixed = [&](int k) { return k < 2 ? anchors[static_cast<std::size_t>(k)].position : Eigen::Vector3d(); };
  for (const Edge& e : edges) {
    const int a = static_cast<int>(e.i.value) - 1, c = static_cast<int>(e.j.value) - 1;
    if (a >= count) continue;
    const Eigen::Matrix3d W = e.cov.inverse();
    // r = x_c − x_a − d: free blocks x_k at 3(k − 2).
    if (a >= 2) {
      H.block<3, 3>(3 * (a - 2), 3 * (a - 2)) += W;
      b.segment<3>(3 * (a - 2)) -= W * e.d;
    }
    if (c >= 2) {
      H.block<3, 3>(3 * (c - 2), 3 * (c - 2)) += W;
      b.segment<3>(3 * (c - 2)) += W * e.d;
    }
    if (a >= 2 && c >= 2) {
      H.block<3, 3>(3 * (a - 2), 3 * (c - 2)) -= W;
      H.block<3, 3>(3 * (c - 2), 3 * (a - 2)) -= W;
    } else if (a < 2 && c >= 2) {
      b.segment<3>(3 * (c - 2)) += W * fixed(a);
    } else if (c < 2 && a >= 2) {
      b.segment<3>(3 * (a - 2)) += W * fixed(c);
    }
  }
  const Eigen::VectorXd x = H.ldlt().solve(b);
  for (int k = 0; k < count; ++k) {
    const Eigen::Vector3d want = k < 2 ? fixed(k) : Eigen::Vector3d(x.segment<3>(3 * (k - 2)));
    const auto it = p->find(NodeId{k + 1});
    ASSERT_NE(it, p->end()) << "node " << k + 1;
    EXPECT_LE((it->second - want).norm(), 1e-9 * std::max(1.0, want.norm())) << "node " << k + 1;
  }
}

// Component frames: every node in its component's frame, named by and
// pinned at its smallest id; exact edges give the world's layout back; a
// node without edges is a component of its own at its origin.
TEST(LayoutTest, ComponentFramesPlaceEveryNodeInItsComponent) {
  testing::World w = testing::RandomWorld(400, 5, 0.05);
  Node lone;
  lone.class_id = ClassId{1};
  const NodeId alone = w.graph.AddNode(lone);
  Result<ComponentFrames> frames = SolveComponentFrames(w.graph, 42);
  ASSERT_TRUE(frames.ok());
  EXPECT_EQ(frames->revision, 42);
  EXPECT_EQ(frames->positions.size(), w.graph.node_count());
  EXPECT_EQ(frames->component.size(), w.graph.node_count());
  std::unordered_map<std::int64_t, NodeId> smallest;
  for (const auto& [n, c] : frames->component) {
    auto [it, inserted] = smallest.emplace(c.value, n);
    if (!inserted) it->second = std::min(it->second, n);
  }
  EXPECT_EQ(smallest.size(), frames->component_count);
  EXPECT_GE(frames->component_count, 2u);
  for (const auto& [c, n] : smallest) {
    EXPECT_EQ(c, n.value) << "a component is named by its smallest id";
    EXPECT_LT(frames->positions.at(n).norm(), 1e-9);
  }
  for (const auto& [n, p] : w.layout) {
    EXPECT_LT((frames->positions.at(n) - p).norm(), 1e-6) << "node " << n.value;
    for (NodeId k : w.graph.Neighbours(n)) EXPECT_EQ(frames->ComponentOf(k), frames->ComponentOf(n));
  }
  EXPECT_EQ(frames->ComponentOf(alone), ComponentId{alone.value});
  EXPECT_LT(frames->positions.at(alone).norm(), 1e-12);
  EXPECT_EQ(frames->ComponentOf(NodeId{999999}), ComponentId{});
}

// A node the frames hold is where they put it; a node newer than them is
// placed through its edges to nodes they hold; a new node with no placed
// neighbour is not placed.
TEST(LayoutTest, PlaceInFramesThroughPlacedNeighbours) {
  testing::World w = testing::RandomWorld(300, 8);
  Result<ComponentFrames> frames = SolveComponentFrames(w.graph, 3);
  ASSERT_TRUE(frames.ok());
  const NodeId old = w.ids[10];
  auto at = PlaceInFrames(w.graph, *frames, old);
  ASSERT_TRUE(at.has_value());
  EXPECT_EQ(at->position, frames->positions.at(old));
  EXPECT_EQ(at->component, frames->ComponentOf(old));
  // A new node 1 m east of objects 10 and 11's midpoint, joined to both by
  // exact edges after the frames were solved.
  const Eigen::Vector3d truth = 0.5 * (w.layout.at(w.ids[10]) + w.layout.at(w.ids[11])) + Eigen::Vector3d(1, 0, 0);
  Node n;
  n.class_id = ClassId{2};
  const NodeId fresh = w.graph.AddNode(n);
  for (int k : {10, 11}) {
    Edge e;
    e.i = w.ids[static_cast<std::size_t>(k)];
    e.j = fresh;
    e.d = truth - w.layout.at(e.i);
    ASSERT_TRUE(w.graph.SetEdge(e).ok());
  }
  at = PlaceInFrames(w.graph, *frames, fresh);
  ASSERT_TRUE(at.has_value());
  EXPECT_LT((at->position - truth).norm(), 1e-6);
  EXPECT_EQ(at->component, frames->ComponentOf(w.ids[10]));
  const NodeId lone = w.graph.AddNode(n);
  EXPECT_FALSE(PlaceInFrames(w.graph, *frames, lone).has_value());
}

}  // namespace
}  // namespace oltsm::core
