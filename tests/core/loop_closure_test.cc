#include "core/loop_closure.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

// Two chains of the same three objects in two components; a localized match merges them.
TEST(LoopClosureTest, CrossComponentMatchMergesAndAliasesResolve) {
  Graph g;
  ComponentLayouts l;
  for (int c = 0; c < 2; ++c) {
    NodeId prev;
    for (int k = 0; k < 3; ++k) {
      Node n;
      n.class_id = ClassId{k};
      const NodeId id = g.AddNode(n);
      l.AddNode(id, prev.valid() ? std::optional<ComponentId>(l.ComponentOf(prev)) : std::nullopt,
                Eigen::Vector3d(2.0 * k, 0, 0));
      if (prev.valid()) {
        Edge e;
        e.i = prev;
        e.j = id;
        e.d = {2, 0, 0};
        e.cov = Eigen::Matrix3d::Identity() * 0.01;
        ASSERT_TRUE(g.SetEdge(e).ok());
      }
      prev = id;
    }
  }
  ASSERT_EQ(l.component_count(), 2u);
  PlaceQuery q;
  for (int k = 0; k < 3; ++k) q.items.push_back({ClassId{k}, "", Eigen::Vector3d(2.0 * k, 0, 0), NodeId{4 + k}});
  PlaceMatch m;
  m.outcome = PlaceOutcome::kLocalized;
  m.component = ComponentId{1};
  for (std::size_t k = 0; k < 3; ++k) m.pairs.emplace_back(k, NodeId{static_cast<std::int64_t>(k) + 1});
  DeltaRecorder rec;
  Result<LoopClosureOutcome> out = ApplyLoopClosure(g, l, q, m, rec);
  ASSERT_TRUE(out.ok());
  EXPECT_TRUE(out->components_merged);
  EXPECT_EQ(out->merged.size(), 3u);
  EXPECT_EQ(l.component_count(), 1u);
  // No node lost: every id resolves; merged-away ids resolve to their survivors.
  EXPECT_EQ(g.node_count(), 3u);
  EXPECT_EQ(g.alias_count(), 3u);
  for (std::int64_t k = 0; k < 3; ++k) EXPECT_EQ(g.Resolve(NodeId{4 + k}), NodeId{1 + k});
  EXPECT_EQ(rec.Collect(g).aliases.size(), 3u);
}

// Same component: a pair within 3 hops is left alone; a pair farther away fuses.
TEST(LoopClosureTest, SameComponentFusesOnlyBeyondThreeHops) {
  Graph g;
  ComponentLayouts l;
  NodeId prev;
  for (int k = 0; k < 8; ++k) {
    Node n;
    n.class_id = ClassId{k == 0 || k == 6 || k == 2 ? 0 : 1};
    const NodeId id = g.AddNode(n);
    l.AddNode(id, prev.valid() ? std::optional<ComponentId>(ComponentId{1}) : std::nullopt, Eigen::Vector3d(k, 0, 0));
    if (prev.valid()) {
      Edge e;
      e.i = prev;
      e.j = id;
      e.d = {1, 0, 0};
      ASSERT_TRUE(g.SetEdge(e).ok());
    }
    prev = id;
  }
  EXPECT_TRUE(WithinHops(g, NodeId{1}, NodeId{3}, 3));
  EXPECT_FALSE(WithinHops(g, NodeId{1}, NodeId{7}, 3));
  PlaceQuery q;
  q.items.push_back({ClassId{0}, "", Eigen::Vector3d::Zero(), NodeId{7}});
  q.items.push_back({ClassId{0}, "", Eigen::Vector3d::Zero(), NodeId{3}});
  PlaceMatch m;
  m.outcome = PlaceOutcome::kLocalized;
  m.component = ComponentId{1};
  m.pairs = {{0, NodeId{1}}, {1, NodeId{1}}};
  DeltaRecorder rec;
  Result<LoopClosureOutcome> out = ApplyLoopClosure(g, l, q, m, rec);
  ASSERT_TRUE(out.ok());
  ASSERT_EQ(out->merged.size(), 1u);
  EXPECT_EQ(out->merged[0], std::make_pair(NodeId{7}, NodeId{1}));
  EXPECT_TRUE(g.FindNode(NodeId{3}) != nullptr);
  EXPECT_EQ(g.Resolve(NodeId{7}), NodeId{1});
}

// A non-localized answer changes nothing.
TEST(LoopClosureTest, AmbiguousAnswerChangesNothing) {
  Graph g;
  ComponentLayouts l;
  g.AddNode(Node{});
  PlaceMatch m;
  m.outcome = PlaceOutcome::kAmbiguous;
  DeltaRecorder rec;
  Result<LoopClosureOutcome> out = ApplyLoopClosure(g, l, PlaceQuery{}, m, rec);
  ASSERT_TRUE(out.ok());
  EXPECT_TRUE(out->merged.empty());
  EXPECT_TRUE(rec.empty());
}

}  // namespace
}  // namespace oltsm::core
