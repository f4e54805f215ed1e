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

// MergeAgreement poses the WG in the target component and sorts each node:
// a same-class target node within the radius supports, only other classes
// there contradict, nothing there is unmapped; target members and retired
// nodes are not counted.
TEST(LoopClosureTest, MergeAgreementSortsThePosedWorkingGraph) {
  Graph g;
  ComponentLayouts l;
  auto add = [&](int cls, std::optional<ComponentId> c, Eigen::Vector3d p) {
    Node n;
    n.class_id = ClassId{cls};
    const NodeId id = g.AddNode(n);
    l.AddNode(id, c, p);
    return id;
  };
  // Target component: class 0 at (0,0), class 1 at (4,0), class 2 at (8,0).
  const NodeId t0 = add(0, std::nullopt, {0, 0, 0});
  const ComponentId target = l.ComponentOf(t0);
  add(1, target, {4, 0, 0});
  add(2, target, {8, 0, 0});
  // The session's WG, in a component of its own; its positions in W
  // (BuildWorkingGraph's) posed by q_to_target = (10, 0, 0).
  std::unordered_map<NodeId, Eigen::Vector3d> wg;
  auto wg_node = [&](int cls, Eigen::Vector3d p_w) {
    const NodeId id = add(cls, std::nullopt, Eigen::Vector3d::Zero());
    wg[id] = p_w;
    return id;
  };
  wg_node(0, {-10.5, 0, 0});  // → (−0.5, 0): class 0 there: support
  wg_node(2, {-6, 0.5, 0});   // → (4, 0.5): class 1 there: contradiction
  wg_node(1, {10, 0, 0});     // → (20, 0): nothing there: unmapped
  wg_node(2, {-3, 1.5, 0});   // → (7, 1.5): class 2 1.8 m away: support
  wg_node(0, {-10, 3, 0});    // → (0, 3): class 0 3 m away: unmapped
  const NodeId retired = wg_node(1, {-6, 0, 0});
  g.MutableNode(retired)->state = NodeState::kRetired;
  wg[t0] = Eigen::Vector3d(-10, 0, 0);  // already in the target: not evidence
  const MergeEvidence e = MergeAgreement(g, l, target, Eigen::Vector3d(10, 0, 0), wg, 2.0);
  EXPECT_EQ(e.support, 2);
  EXPECT_EQ(e.contradictions, 1);
  EXPECT_EQ(e.unmapped, 2);
  // A tighter radius: the class-2 node 1.8 m off no longer supports and lands on nothing.
  const MergeEvidence tight = MergeAgreement(g, l, target, Eigen::Vector3d(10, 0, 0), wg, 1.0);
  EXPECT_EQ(tight.support, 1);
  EXPECT_EQ(tight.contradictions, 1);
  EXPECT_EQ(tight.unmapped, 3);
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
