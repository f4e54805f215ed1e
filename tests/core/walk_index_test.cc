#include "core/walk_index.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <thread>

#include "core/localizer_place_matcher.h"
#include "tests/core/test_worlds.h"

namespace oltsm::core {
namespace {

// The postings of every key of a node's indexed walks, from `index`.
std::vector<std::vector<NodeId>> PostingsOf(const WalkIndex& index, const Graph& g, NodeId id) {
  WalkGraph wg = WalkGraph::OverMap(g);
  std::vector<std::vector<NodeId>> out;
  const int v = wg.VertexOf(id);
  if (v < 0) return out;
  const auto walks = EnumerateWalks(wg, v, index.options().walks);
  for (std::size_t w = 0; w < walks.size() && w < static_cast<std::size_t>(index.options().indexed_walks_per_node); ++w) {
    std::vector<NodeId> hits;
    (void)index.Lookup(WalkIndexKey(walks[w]), &hits);
    std::sort(hits.begin(), hits.end());
    out.push_back(hits);
  }
  return out;
}

// A node's own walks find it in the index.
TEST(WalkIndexTest, NodesAreFoundByTheirOwnWalks) {
  testing::World w = testing::RandomWorld(500, 11);
  Result<WalkIndex> index = WalkIndex::Build(w.graph);
  ASSERT_TRUE(index.ok());
  EXPECT_EQ(index->indexed_nodes(), 500u);
  for (int k = 0; k < 500; k += 37) {
    const auto postings = PostingsOf(*index, w.graph, w.ids[static_cast<std::size_t>(k)]);
    ASSERT_FALSE(postings.empty());
    for (const auto& p : postings) EXPECT_TRUE(std::binary_search(p.begin(), p.end(), w.ids[static_cast<std::size_t>(k)]));
  }
  EXPECT_EQ(index->ComponentOf(w.ids[10]), ComponentId{1});
}

// Incremental updates (adds, a merge, a retirement) leave the index answering
// exactly like one rebuilt from scratch.
TEST(WalkIndexTest, IncrementalUpdateMatchesRebuild) {
  testing::World w = testing::RandomWorld(400, 12);
  Result<WalkIndex> index = WalkIndex::Build(w.graph);
  ASSERT_TRUE(index.ok());
  Graph& g = w.graph;
  // Add a node connected to two neighbours.
  Node n;
  n.class_id = ClassId{3};
  const NodeId added = g.AddNode(n);
  ASSERT_TRUE(g.SetEdge(Edge{w.ids[5], added, {1.0, 0.5, 0}, Eigen::Matrix3d::Identity() * 0.01, 1, 0}).ok());
  ASSERT_TRUE(g.SetEdge(Edge{w.ids[6], added, {-0.5, 1.0, 0}, Eigen::Matrix3d::Identity() * 0.01, 1, 0}).ok());
  ASSERT_TRUE(index->Update(g, {added, w.ids[5], w.ids[6]}).ok());
  EXPECT_GT(index->last_update_recomputed(), 0u);
  // Merge two nodes; retire one.
  ASSERT_TRUE(g.MergeNodes(w.ids[20], w.ids[21]).ok());
  ASSERT_TRUE(index->Update(g, {w.ids[20], w.ids[21]}).ok());
  g.MutableNode(w.ids[40])->state = NodeState::kRetired;
  ASSERT_TRUE(index->Update(g, {w.ids[40]}).ok());
  Result<WalkIndex> rebuilt = WalkIndex::Build(g);
  ASSERT_TRUE(rebuilt.ok());
  EXPECT_EQ(index->indexed_nodes(), rebuilt->indexed_nodes());
  for (NodeId id : g.NodeIds()) {
    EXPECT_EQ(PostingsOf(*index, g, id), PostingsOf(*rebuilt, g, id)) << id.value;
  }
  std::vector<NodeId> hits;
  for (const auto& p : PostingsOf(*index, g, w.ids[20]))
    EXPECT_FALSE(std::binary_search(p.begin(), p.end(), w.ids[21]));
  EXPECT_EQ(index->ComponentOf(added), index->ComponentOf(w.ids[5]));
}

// The pace hook (what the map's index thread sleeps in past capacity) is
// called once per WalkIndex::kPaceNodes recomputed roots and changes nothing
// in the index.
TEST(WalkIndexTest, PaceIsCalledPerSliceOfRootsAndChangesNothing) {
  testing::World w = testing::RandomWorld(600, 21);
  Result<WalkIndex> paced = WalkIndex::Build(w.graph);
  Result<WalkIndex> plain = WalkIndex::Build(w.graph);
  ASSERT_TRUE(paced.ok() && plain.ok());
  Graph& g = w.graph;
  // Retire a spread of nodes: every one changes its neighbours' walks.
  std::vector<NodeId> changed;
  for (std::size_t k = 0; k < w.ids.size(); k += 9) {
    g.MutableNode(w.ids[k])->state = NodeState::kRetired;
    changed.push_back(w.ids[k]);
  }
  std::size_t calls = 0;
  const std::function<void()> pace = [&calls] { ++calls; };
  ASSERT_TRUE(paced->Update(g, changed, &pace).ok());
  ASSERT_TRUE(plain->Update(g, changed).ok());
  ASSERT_GT(paced->last_update_recomputed(), 2 * WalkIndex::kPaceNodes);
  EXPECT_EQ(calls, paced->last_update_recomputed() / WalkIndex::kPaceNodes);
  EXPECT_EQ(paced->indexed_nodes(), plain->indexed_nodes());
  EXPECT_EQ(paced->posting_count(), plain->posting_count());
  for (NodeId id : g.NodeIds()) EXPECT_EQ(PostingsOf(*paced, g, id), PostingsOf(*plain, g, id)) << id.value;
}

// A random sequence of the changes mapping makes — nodes added and joined,
// edges added, removed and turned into other sectors, nodes retired and
// restored, merges — each followed by an Update with the ids the server
// notes (AppendTouchedNodes: upserted nodes, both ends of upserted and
// removed edges, both sides of aliases): after every step the index answers
// exactly like one rebuilt from scratch. Checks the update's region (R − 2
// hops around what changed, plus the neighbours of a node that changed
// activity or was merged into): a region one hop short of what is needed
// leaves stale postings this finds.
TEST(WalkIndexTest, RandomChangesMatchRebuildAfterEveryStep) {
  testing::World w = testing::RandomWorld(300, 21);
  Result<WalkIndex> index = WalkIndex::Build(w.graph);
  ASSERT_TRUE(index.ok());
  Graph& g = w.graph;
  std::mt19937 rng(5);
  auto pick = [&]() {
    const std::vector<NodeId> ids = g.NodeIds();
    return ids[rng() % ids.size()];
  };
  auto vec = [&]() {
    std::uniform_real_distribution<double> u(-4.0, 4.0);
    return Eigen::Vector3d(u(rng), u(rng), 0.0);
  };
  std::size_t recomputed = 0;
  for (int step = 0; step < 60; ++step) {
    GraphDelta delta;
    const int kind = static_cast<int>(rng() % 6);
    if (kind == 0) {  // a new node joined to two others
      Node n;
      n.class_id = ClassId{static_cast<std::int32_t>(rng() % 10)};
      const NodeId added = g.AddNode(n);
      delta.upserted_nodes.push_back(*g.FindNode(added));
      for (int k = 0; k < 2; ++k) {
        const NodeId other = pick();
        if (other == added || g.Resolve(other) != other) continue;
        Edge e{other, added, vec(), Eigen::Matrix3d::Identity() * 0.01, 1, 0};
        if (g.SetEdge(e).ok()) delta.upserted_edges.push_back(e);
      }
    } else if (kind == 1 || kind == 2) {  // an edge added, or an existing one turned
      const NodeId a = pick(), b = pick();
      if (a == b || g.Resolve(a) != a || g.Resolve(b) != b) continue;
      Edge e{a, b, vec(), Eigen::Matrix3d::Identity() * 0.01, 1, 0};
      if (!g.SetEdge(e).ok()) continue;
      delta.upserted_edges.push_back(e);
    } else if (kind == 3) {  // an edge removed
      const NodeId a = pick();
      const std::vector<NodeId> nbrs = g.Neighbours(a);
      if (nbrs.empty()) continue;
      const NodeId b = nbrs[rng() % nbrs.size()];
      if (!g.RemoveEdge(a, b).ok()) continue;
      delta.removed_edges.emplace_back(a, b);
    } else if (kind == 4) {  // retired, or restored
      const NodeId a = pick();
      Node* n = g.MutableNode(a);
      if (!n) continue;
      n->state = n->state == NodeState::kActive ? NodeState::kRetired : NodeState::kActive;
      delta.upserted_nodes.push_back(*n);
    } else {  // two nodes of one class merged
      const NodeId a = pick();
      const Node* na = g.FindNode(a);
      NodeId b;
      for (NodeId c : g.NodeIds())
        if (c != a && g.FindNode(c)->class_id == na->class_id && rng() % 8 == 0) b = c;
      if (!b.valid()) continue;
      const std::vector<NodeId> moved = g.Neighbours(b);
      if (!g.MergeNodes(a, b).ok()) continue;
      delta.aliases.emplace_back(b, a);
      for (NodeId k : moved) {  // b's edges, now a's
        delta.removed_edges.emplace_back(b, k);
        if (k != a) delta.upserted_edges.push_back(Edge{a, k, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero(), 1, 0});
      }
    }
    std::vector<NodeId> touched;
    AppendTouchedNodes(delta, &touched);
    ASSERT_TRUE(index->Update(g, touched).ok());
    recomputed += index->last_update_recomputed();
    Result<WalkIndex> rebuilt = WalkIndex::Build(g);
    ASSERT_TRUE(rebuilt.ok());
    ASSERT_EQ(index->indexed_nodes(), rebuilt->indexed_nodes()) << "step " << step;
    for (NodeId id : g.NodeIds()) {
      ASSERT_EQ(PostingsOf(*index, g, id), PostingsOf(*rebuilt, g, id)) << "step " << step << " node " << id.value;
      for (int l = 0; l < 2; ++l) ASSERT_EQ(index->DescriptorBound(id, l), rebuilt->DescriptorBound(id, l));
    }
  }
  EXPECT_GT(recomputed, 0u);
}

// A node's descriptor bound is the sampling hash of its cap-th walk when it
// has that many (~0 when it has fewer, or is not indexed), per descriptor
// length, and stays so through incremental updates.
TEST(WalkIndexTest, DescriptorBoundIsTheCapthWalksHash) {
  testing::World w = testing::RandomWorld(400, 14);
  Graph& g = w.graph;
  Result<WalkIndex> index = WalkIndex::Build(g);
  ASSERT_TRUE(index.ok());
  const std::vector<WalkOptions> lengths = DescriptorWalkOptions(index->options());
  ASSERT_EQ(lengths.size(), 2u);
  auto expect_bounds = [&](const WalkIndex& idx) {
    WalkGraph wg = WalkGraph::OverMap(g);
    int capped = 0, uncapped = 0;
    for (NodeId id : g.NodeIds()) {
      const int v = wg.VertexOf(id);
      for (std::size_t l = 0; l < lengths.size(); ++l) {
        if (v < 0) {
          EXPECT_EQ(idx.DescriptorBound(id, l), ~std::uint64_t{0}) << id.value;
          continue;
        }
        const std::vector<Walk> walks = EnumerateWalks(wg, v, lengths[l]);
        if (walks.size() >= static_cast<std::size_t>(lengths[l].cap)) {
          ++capped;
          EXPECT_EQ(idx.DescriptorBound(id, l), walks.back().code_hash) << id.value;
          // The bound lies below the hash of some walk the cap dropped.
          WalkOptions all = lengths[l];
          all.cap = 1 << 20;
          const std::vector<Walk> every = EnumerateWalks(wg, v, all);
          if (every.size() > walks.size()) {
            EXPECT_LE(idx.DescriptorBound(id, l), every[walks.size()].code_hash);
          }
        } else {
          ++uncapped;
          EXPECT_EQ(idx.DescriptorBound(id, l), ~std::uint64_t{0}) << id.value;
        }
      }
    }
    EXPECT_GT(capped, 0);
    EXPECT_GT(uncapped, 0);
  };
  expect_bounds(*index);
  // Densify a corner and retire a node: the updated bounds are a rebuild's.
  for (int k = 1; k < 8; ++k) {
    ASSERT_TRUE(g.SetEdge(Edge{w.ids[0], w.ids[static_cast<std::size_t>(10 * k)], {1.0 * k, 0.5, 0},
                               Eigen::Matrix3d::Identity() * 0.01, 1, 0}).ok());
  }
  std::vector<NodeId> changed{w.ids[0]};
  for (int k = 1; k < 8; ++k) changed.push_back(w.ids[static_cast<std::size_t>(10 * k)]);
  ASSERT_TRUE(index->Update(g, changed).ok());
  g.MutableNode(w.ids[40])->state = NodeState::kRetired;
  ASSERT_TRUE(index->Update(g, {w.ids[40]}).ok());
  expect_bounds(*index);
  EXPECT_EQ(index->DescriptorBound(w.ids[40], 0), ~std::uint64_t{0});
  EXPECT_EQ(index->DescriptorBound(NodeId{999999}, 0), ~std::uint64_t{0});
}

// Built in parts — run in any order, or at once on as many threads — the
// index is Build's: the same postings for every node's walks, the same
// descriptor bounds, components and counts (retired nodes included).
TEST(WalkIndexTest, BuildInPartsIsTheSameIndex) {
  testing::World w = testing::RandomWorld(600, 31);
  Graph& g = w.graph;
  for (int k = 0; k < 600; k += 41) g.MutableNode(w.ids[static_cast<std::size_t>(k)])->state = NodeState::kRetired;
  Result<WalkIndex> whole = WalkIndex::Build(g);
  ASSERT_TRUE(whole.ok());
  auto expect_same = [&](const WalkIndex& parts, const std::string& how) {
    EXPECT_EQ(parts.indexed_nodes(), whole->indexed_nodes()) << how;
    EXPECT_EQ(parts.posting_count(), whole->posting_count()) << how;
    for (NodeId id : g.NodeIds()) {
      EXPECT_EQ(PostingsOf(parts, g, id), PostingsOf(*whole, g, id)) << how << " node " << id.value;
      for (std::size_t l = 0; l < 2; ++l) EXPECT_EQ(parts.DescriptorBound(id, l), whole->DescriptorBound(id, l)) << how;
      EXPECT_EQ(parts.ComponentOf(id), whole->ComponentOf(id)) << how;
    }
  };
  for (std::size_t n : {1u, 2u, 3u, 7u}) {
    WalkIndex::Builder backwards(g, {}, n);
    for (std::size_t k = n; k-- > 0;) backwards.Enumerate(k);
    Result<WalkIndex> built = std::move(backwards).Finish();
    ASSERT_TRUE(built.ok());
    expect_same(*built, std::to_string(n) + " parts, last first");
  }
  WalkIndex::Builder threaded(g, {}, 3);
  std::vector<std::thread> threads;
  for (std::size_t k = 0; k < 3; ++k) threads.emplace_back([&threaded, k] { threaded.Enumerate(k); });
  for (std::thread& t : threads) t.join();
  Result<WalkIndex> built = std::move(threaded).Finish();
  ASSERT_TRUE(built.ok());
  expect_same(*built, "3 parts on 3 threads");
  // Build's errors.
  WalkIndexOptions bad;
  bad.walks.length = 12;
  WalkIndex::Builder refused(g, bad, 2);
  refused.Enumerate(0);
  refused.Enumerate(1);
  EXPECT_EQ(std::move(refused).Finish().status().code(), StatusCode::kInvalidArgument);
}

// A refinement that keeps every bearing sector does not touch the index; one
// that moves an edge into another sector does.
TEST(WalkIndexTest, RefinementTouchesIndexOnlyOnSectorChange) {
  testing::World w = testing::RandomWorld(300, 13);
  Result<WalkIndex> index = WalkIndex::Build(w.graph);
  ASSERT_TRUE(index.ok());
  const NodeId a = w.ids[30];
  const NodeId b = w.graph.Neighbours(a).front();
  Edge e = *w.graph.FindEdge(a, b);
  const double bearing = CompassBearingDeg(e.d);
  // Small refinement: rotate the vector 0.1° away from the nearest border.
  const double border = std::round(bearing / 45.0) * 45.0;
  const double away = bearing > border ? -0.1 : 0.1;  // towards the sector centre
  e.d = testing::RotZDeg(-away, e.d) * 1.01;           // RotZ is counter-clockwise; bearing is clockwise
  ASSERT_EQ(BearingSector(e.d), BearingSector(w.graph.FindEdge(a, b)->d));
  ASSERT_TRUE(w.graph.SetEdge(e).ok());
  ASSERT_TRUE(index->Update(w.graph, {a, b}).ok());
  EXPECT_EQ(index->last_update_recomputed(), 0u);
  // Large refinement: move the bearing by 90° (another sector).
  e.d = testing::RotZDeg(90, e.d);
  ASSERT_TRUE(w.graph.SetEdge(e).ok());
  ASSERT_TRUE(index->Update(w.graph, {a, b}).ok());
  EXPECT_GT(index->last_update_recomputed(), 0u);
}

// Over-long posting lists are skipped like stop words and read nothing.
TEST(WalkIndexTest, StopWordsReadNothing) {
  // One class everywhere on a regular grid: every node posts the same keys.
  testing::World w;
  for (int x = 0; x < 30; ++x)
    for (int y = 0; y < 30; ++y) w.objects.push_back({Eigen::Vector3d(3.0 * x, 3.0 * y, 0), ClassId{0}, ""});
  testing::MapWorld(w);
  WalkIndexOptions o;
  o.stop_posting_length = 50;
  Result<WalkIndex> index = WalkIndex::Build(w.graph, o);
  ASSERT_TRUE(index.ok());
  WalkGraph wg = WalkGraph::OverMap(w.graph);
  const auto walks = EnumerateWalks(wg, wg.VertexOf(w.ids[465]), o.walks);
  ASSERT_FALSE(walks.empty());
  const std::uint64_t key = WalkIndexKey(walks.front());
  EXPECT_GT(index->DocumentFrequency(key), 50u);
  std::vector<NodeId> hits;
  bool stop = false;
  EXPECT_EQ(index->Lookup(key, &hits, &stop), 0u);
  EXPECT_TRUE(stop);
  EXPECT_TRUE(hits.empty());
}

// Many small updates (runs merged, then folded into the base) still answer
// exactly like a rebuild; a copy taken midway keeps answering as the index
// did when it was copied, while the original goes on being updated.
TEST(WalkIndexTest, CopiesAreSnapshotsAcrossMergesAndCompaction) {
  testing::World w = testing::RandomWorld(200, 14);
  WalkIndexOptions o;
  o.compaction_min_postings = 16000;  // a few updates' worth of runs before folding
  Result<WalkIndex> index = WalkIndex::Build(w.graph, o);
  ASSERT_TRUE(index.ok());
  Graph& g = w.graph;
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<std::size_t> pick(0, w.ids.size() - 1);
  std::optional<WalkIndex> copy;
  std::optional<Graph> copied_graph;
  std::size_t max_runs = 0;
  bool compacted = false;
  for (int k = 0; k < 16; ++k) {
    const NodeId a = w.ids[pick(rng)];
    const NodeId b = w.ids[pick(rng)];
    if (k % 5 == 3) {  // a retirement now and then
      g.MutableNode(a)->state = NodeState::kRetired;
      ASSERT_TRUE(index->Update(g, {a}).ok());
    } else {
      Node n;
      n.class_id = ClassId{static_cast<std::int32_t>(k % 10)};
      const NodeId added = g.AddNode(n);
      ASSERT_TRUE(g.SetEdge(Edge{a, added, {1.0, 0.5 + 0.1 * k, 0}, Eigen::Matrix3d::Identity() * 0.01, 1, 0}).ok());
      if (a != b) {
        ASSERT_TRUE(g.SetEdge(Edge{b, added, {-0.5, 1.0, 0}, Eigen::Matrix3d::Identity() * 0.01, 1, 0}).ok());
      }
      ASSERT_TRUE(index->Update(g, {added, a, b}).ok());
    }
    max_runs = std::max(max_runs, index->overlay_runs());
    compacted = compacted || (k > 0 && index->overlay_runs() == 0);
    if (k == 6) {
      copy = *index;
      copied_graph = g;
    }
  }
  EXPECT_GE(max_runs, 2u);  // runs were kept apart, then merged
  EXPECT_TRUE(compacted);   // and folded into the base
  EXPECT_LE(max_runs, 12u);
  Result<WalkIndex> rebuilt = WalkIndex::Build(g, o);
  ASSERT_TRUE(rebuilt.ok());
  EXPECT_EQ(index->indexed_nodes(), rebuilt->indexed_nodes());
  for (NodeId id : g.NodeIds()) EXPECT_EQ(PostingsOf(*index, g, id), PostingsOf(*rebuilt, g, id)) << id.value;
  // The copy still answers for the graph it was taken with.
  Result<WalkIndex> rebuilt_then = WalkIndex::Build(*copied_graph, o);
  ASSERT_TRUE(rebuilt_then.ok());
  EXPECT_EQ(copy->indexed_nodes(), rebuilt_then->indexed_nodes());
  for (NodeId id : copied_graph->NodeIds())
    EXPECT_EQ(PostingsOf(*copy, *copied_graph, id), PostingsOf(*rebuilt_then, *copied_graph, id)) << id.value;
}

// Bad options are refused.
TEST(WalkIndexTest, RejectsBadWalkLength) {
  Graph g;
  WalkIndexOptions o;
  o.walks.length = 12;
  EXPECT_FALSE(WalkIndex::Build(g, o).ok());
}

}  // namespace
}  // namespace oltsm::core
