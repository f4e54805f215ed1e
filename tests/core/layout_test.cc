#include "core/layout.h"

#include <gtest/gtest.h>

#include <random>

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

}  // namespace
}  // namespace oltsm::core
