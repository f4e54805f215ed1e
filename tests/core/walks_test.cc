#include "core/walks.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

#include "core/similarity.h"
#include "tests/core/test_worlds.h"

namespace oltsm::core {
namespace {

// Every walk visits R distinct nodes joined by edges, R − 1 vectors.
TEST(WalksTest, WalksAreSimplePathsOfRNodes) {
  testing::World w = testing::RandomWorld(200, 3);
  WalkGraph g = WalkGraph::OverMap(w.graph);
  WalkOptions o;
  const std::vector<Walk> walks = EnumerateWalks(g, g.VertexOf(w.ids[50]), o);
  ASSERT_FALSE(walks.empty());
  for (const Walk& walk : walks) {
    ASSERT_EQ(walk.length, 5);
    std::set<int> distinct(walk.vertices.begin(), walk.vertices.begin() + 5);
    EXPECT_EQ(distinct.size(), 5u);
    for (int e = 0; e < 4; ++e) {
      const NodeId a = g.NodeOf(walk.vertices[static_cast<std::size_t>(e)]);
      const NodeId b = g.NodeOf(walk.vertices[static_cast<std::size_t>(e) + 1]);
      const auto d = w.graph.Vector(a, b);
      ASSERT_TRUE(d.has_value());
      EXPECT_TRUE(d->isApprox(walk.vectors[static_cast<std::size_t>(e)]));
    }
  }
}

// The cap keeps the smallest hashes, and the same place gives the same walks
// whatever the node ids (a query of the same objects in another order).
TEST(WalksTest, CappedSampleIsTheSameForTheSamePlace) {
  testing::World w = testing::RandomWorld(300, 5);
  WalkGraph g = WalkGraph::OverMap(w.graph);
  WalkOptions o;
  o.cap = 40;
  const int root = 120;
  const std::vector<Walk> map_walks = EnumerateWalks(g, g.VertexOf(w.ids[root]), o);
  ASSERT_EQ(map_walks.size(), 40u);
  // All walks of the node, uncapped, must all hash ≥ the kept ones.
  WalkOptions all = o;
  all.cap = 1 << 20;
  const std::vector<Walk> every = EnumerateWalks(g, g.VertexOf(w.ids[root]), all);
  ASSERT_GT(every.size(), 40u);
  for (std::size_t k = 40; k < every.size(); ++k) EXPECT_GE(every[k].code_hash, map_walks.back().code_hash);
  // Same objects, shuffled into a query graph with the same edge rule.
  std::vector<int> order(w.objects.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::mt19937_64 rng(9);
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<QueryNode> nodes;
  int q_root = -1;
  for (std::size_t k = 0; k < order.size(); ++k) {
    nodes.push_back(QueryNode{w.objects[static_cast<std::size_t>(order[k])].class_id, "", w.objects[static_cast<std::size_t>(order[k])].p, NodeId{}});
    if (order[k] == root) q_root = static_cast<int>(k);
  }
  Result<QueryGraph> q = QueryGraph::Build(nodes);
  ASSERT_TRUE(q.ok());
  WalkGraph qg = WalkGraph::FromQuery(*q);
  const std::vector<Walk> query_walks = EnumerateWalks(qg, q_root, o);
  ASSERT_EQ(query_walks.size(), map_walks.size());
  std::multiset<std::pair<std::uint64_t, std::uint64_t>> a, b;
  for (const Walk& x : map_walks) a.insert({x.code_hash, x.sector_hash});
  for (const Walk& x : query_walks) b.insert({x.code_hash, x.sector_hash});
  EXPECT_EQ(a, b);
  // Deterministic: a second run is identical.
  const std::vector<Walk> again = EnumerateWalks(g, g.VertexOf(w.ids[root]), o);
  for (std::size_t k = 0; k < again.size(); ++k) EXPECT_EQ(again[k].vertices, map_walks[k].vertices);
}

// Matching walks are exactly the node's walks whose class code is listed
// (uncapped), in the same order, with the codes given as a list or a trie.
TEST(WalksTest, MatchingWalksAreTheWalksWithListedCodes) {
  testing::World w = testing::RandomWorld(300, 6);
  WalkGraph g = WalkGraph::OverMap(w.graph);
  WalkOptions all;
  all.cap = 1 << 20;
  const int root = g.VertexOf(w.ids[77]);
  const std::vector<Walk> every = EnumerateWalks(g, root, all);
  ASSERT_GT(every.size(), 20u);
  // Every third distinct code, plus one no walk has.
  std::set<std::uint64_t> distinct;
  for (const Walk& x : every) distinct.insert(x.code.value);
  std::vector<std::uint64_t> codes;
  int k = 0;
  for (std::uint64_t c : distinct)
    if (k++ % 3 == 0) codes.push_back(c);
  codes.push_back(*distinct.rbegin() + 1);
  std::sort(codes.begin(), codes.end());
  std::vector<Walk> expected;
  for (const Walk& x : every)
    if (std::binary_search(codes.begin(), codes.end(), x.code.value)) expected.push_back(x);
  ASSERT_FALSE(expected.empty());
  ASSERT_LT(expected.size(), every.size());
  WalkOptions o = all;
  o.cap = static_cast<int>(expected.size());  // 4 × cap is ample
  const std::vector<Walk> listed = EnumerateMatchingWalks(g, root, o, codes);
  const std::vector<Walk> by_trie = EnumerateMatchingWalks(g, root, o, CodeTrie::Build(codes, o.length, o.radix));
  ASSERT_EQ(listed.size(), expected.size());
  ASSERT_EQ(by_trie.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(listed[i].vertices, expected[i].vertices);
    EXPECT_EQ(by_trie[i].vertices, expected[i].vertices);
    EXPECT_EQ(by_trie[i].code, expected[i].code);
  }
  // Under a tighter cap (evictions reuse the heap's slots), the filtered
  // sample is the head of the filtered list, every field equal, its sampling
  // hash (read from the trie's leaf) that of its code.
  const std::size_t half = std::max<std::size_t>(expected.size() / 2, 1);
  for (const std::size_t cap : {std::size_t{1}, std::size_t{3}, half}) {
    WalkOptions tight = o;
    tight.cap = static_cast<int>(cap);
    {
      const std::vector<Walk> head = EnumerateMatchingWalks(g, root, tight, CodeTrie::Build(codes, o.length, o.radix));
      ASSERT_EQ(head.size(), cap);
      for (std::size_t i = 0; i < cap; ++i) {
        EXPECT_EQ(head[i].vertices, expected[i].vertices);
        EXPECT_EQ(head[i].code, expected[i].code);
        EXPECT_EQ(head[i].code_hash, expected[i].code_hash);
        EXPECT_EQ(head[i].code_hash, MixHash(head[i].code.value ^ MixHash(static_cast<std::uint64_t>(o.length))));
        EXPECT_EQ(head[i].sector_hash, expected[i].sector_hash);
        EXPECT_EQ(head[i].sectors, expected[i].sectors);
        for (int e = 0; e < head[i].edges(); ++e)
          EXPECT_EQ(head[i].vectors[static_cast<std::size_t>(e)], expected[i].vectors[static_cast<std::size_t>(e)]);
      }
    }
  }
  // A trie of another length matches nothing.
  EXPECT_TRUE(EnumerateMatchingWalks(g, root, o, CodeTrie::Build(codes, 3, o.radix)).empty());
}

// WalkRefs are the same walks in the same order: key, sectors and the very
// vectors of the graph's steps, full list and under a tight cap; eq. 6 over
// them equals eq. 6 over the Walks.
TEST(WalksTest, WalkRefsAreTheMatchingWalks) {
  testing::World w = testing::RandomWorld(300, 6);
  WalkGraph g = WalkGraph::OverMap(w.graph);
  for (const int node : {5, 77, 150}) {
    const int root = g.VertexOf(w.ids[static_cast<std::size_t>(node)]);
    WalkOptions o;
    std::vector<std::uint64_t> codes;
    for (const Walk& x : EnumerateWalks(g, root, WalkOptions{5, 1 << 20})) codes.push_back(x.code.value);
    std::sort(codes.begin(), codes.end());
    codes.erase(std::unique(codes.begin(), codes.end()), codes.end());
    codes.resize((codes.size() + 1) / 2);  // half of the codes
    const CodeTrie trie = CodeTrie::Build(codes, o.length, o.radix);
    for (const int cap : {4, 256}) {
      o.cap = cap;
      const std::vector<Walk> walks = EnumerateMatchingWalks(g, root, o, trie);
      const std::vector<WalkRef> refs = EnumerateMatchingWalkRefs(g, root, o, trie);
      ASSERT_FALSE(walks.empty());
      ASSERT_EQ(refs.size(), walks.size());
      for (std::size_t i = 0; i < walks.size(); ++i) {
        EXPECT_EQ(refs[i].code, walks[i].code.value);
        EXPECT_EQ(refs[i].length, walks[i].length);
        EXPECT_EQ(refs[i].code_hash, walks[i].code_hash);
        EXPECT_EQ(refs[i].sectors, walks[i].sectors);
        for (int e = 0; e < walks[i].edges(); ++e)
          EXPECT_EQ(refs[i].steps[static_cast<std::size_t>(e)]->d, walks[i].vectors[static_cast<std::size_t>(e)]);
      }
      // The node scored against itself and against a neighbour's walks.
      for (const int other : {root, g.Steps(root).front().to}) {
        const std::vector<Walk> query = EnumerateWalks(g, other, WalkOptions{});
        const NodeSimilarity a = ScoreNode(query, walks, SimilarityOptions{});
        const NodeSimilarity b = ScoreNode(query, refs, SimilarityOptions{});
        EXPECT_EQ(a.score, b.score);
        EXPECT_EQ(a.s_theta, b.s_theta);
        EXPECT_EQ(a.matched_walks, b.matched_walks);
        if (other == root && cap == 256) {
          EXPECT_GT(a.matched_walks, 0);
        }
      }
    }
  }
}

// Under a descriptor bound T the matching walks are exactly the walks of
// the listed codes with hash ≤ T (in bottom-k order, up to the cap), and
// eq. 6 over them averages over the query walks with hash ≤ T only.
TEST(WalksTest, BoundedMatchingWalksAreTheSketchWithinTheBound) {
  testing::World w = testing::RandomWorld(300, 7);
  WalkGraph g = WalkGraph::OverMap(w.graph);
  WalkOptions every{5, 1 << 20};
  int bounded_roots = 0;
  for (const int node : {3, 40, 99, 180, 250}) {
    const int root = g.VertexOf(w.ids[static_cast<std::size_t>(node)]);
    const std::vector<Walk> all = EnumerateWalks(g, root, every);
    if (all.size() < 8) continue;
    std::vector<std::uint64_t> codes;
    for (const Walk& x : all) codes.push_back(x.code.value);
    std::sort(codes.begin(), codes.end());
    codes.erase(std::unique(codes.begin(), codes.end()), codes.end());
    std::vector<std::uint64_t> half;
    for (std::size_t k = 0; k < codes.size(); k += 2) half.push_back(codes[k]);
    const CodeTrie trie = CodeTrie::Build(half, 5, every.radix);
    // A bound in the middle of the node's hashes.
    const std::uint64_t bound = all[all.size() / 2].code_hash;
    ++bounded_roots;
    for (const int cap : {256, 1 << 20}) {
      WalkOptions o{5, cap};
      const std::vector<WalkRef> refs = EnumerateMatchingWalkRefs(g, root, o, trie, bound);
      std::vector<const Walk*> expected;
      for (const Walk& x : all)
        if (x.code_hash <= bound && std::binary_search(half.begin(), half.end(), x.code.value)) expected.push_back(&x);
      if (expected.size() > static_cast<std::size_t>(cap)) expected.resize(static_cast<std::size_t>(cap));
      ASSERT_EQ(refs.size(), expected.size()) << node;
      for (std::size_t i = 0; i < refs.size(); ++i) {
        EXPECT_EQ(refs[i].code_hash, expected[i]->code_hash);
        EXPECT_EQ(refs[i].sectors, expected[i]->sectors);
      }
      // No bound: the plain matching walks.
      EXPECT_EQ(EnumerateMatchingWalkRefs(g, root, o, trie).size(), EnumerateMatchingWalks(g, root, o, trie).size());
    }
    // eq. 6 under a bound = eq. 6 over the query walks within it, against
    // the full matching walks (the node's own walks as the query, the bound
    // at their median).
    const std::vector<Walk> query = EnumerateWalks(g, root, WalkOptions{});
    const std::uint64_t qbound = query[query.size() / 2].code_hash;
    std::vector<Walk> within;
    for (const Walk& x : query)
      if (x.code_hash <= qbound) within.push_back(x);
    ASSERT_LT(within.size(), query.size());
    const std::vector<WalkRef> refs = EnumerateMatchingWalkRefs(g, root, WalkOptions{}, trie, qbound);
    const std::vector<Walk> plain = EnumerateMatchingWalks(g, root, WalkOptions{5, 1 << 20}, trie);
    const NodeSimilarity a = ScoreNode(query, refs, SimilarityOptions{}, qbound);
    const NodeSimilarity b = ScoreNode(within, plain, SimilarityOptions{});
    ASSERT_GT(a.matched_walks, 0) << node;
    EXPECT_DOUBLE_EQ(a.score, b.score) << node;
    EXPECT_EQ(a.matched_walks, b.matched_walks) << node;
    // A bound below every query walk scores 0 with nothing compared.
    const NodeSimilarity none = ScoreNode(query, refs, SimilarityOptions{}, 0);
    if (query.front().code_hash > 0) {
      EXPECT_EQ(none.score, 0.0);
    }
  }
  EXPECT_GT(bounded_roots, 2);
}

// Bearing sectors: 8 of 45°, clockwise from north.
TEST(WalksTest, BearingSectorsFollowTheCompass) {
  EXPECT_EQ(BearingSector(Eigen::Vector3d(0, 1, 0)), 0);    // north
  EXPECT_EQ(BearingSector(Eigen::Vector3d(1, 0, 0)), 2);    // east
  EXPECT_EQ(BearingSector(Eigen::Vector3d(0, -1, 0)), 4);   // south
  EXPECT_EQ(BearingSector(Eigen::Vector3d(-1, 0.01, 0)), 6);  // just north of west
  EXPECT_EQ(BearingSector(Eigen::Vector3d(-1, 1.1, 0)), 7);   // north-west
  EXPECT_EQ(BearingSector(Eigen::Vector3d(0, 1, 0), 50.0), 1);
}

}  // namespace
}  // namespace oltsm::core
