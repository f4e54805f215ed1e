// The walk index kept off the writer strand (api/index_maintainer.h): noted
// changes reach the published index in rounds, not before a round is due,
// and a rebuild replaces the index.

#include "api/index_maintainer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

#include "core/walks.h"
#include "tests/core/test_worlds.h"

namespace oltsm::api {
namespace {

using namespace std::chrono_literals;

// Collects what the maintainer publishes.
struct Published {
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<std::shared_ptr<const core::WalkIndex>> indexes;

  IndexMaintainer::PublishIndex Sink() {
    return [this](std::shared_ptr<const core::WalkIndex> index) {
      std::lock_guard lock(mutex);
      indexes.push_back(std::move(index));
      cv.notify_all();
    };
  }
  // Waits until `n` indexes were published (false after 20 s).
  bool WaitFor(std::size_t n) {
    std::unique_lock lock(mutex);
    return cv.wait_for(lock, 20s, [&] { return indexes.size() >= n; });
  }
  std::size_t count() {
    std::lock_guard lock(mutex);
    return indexes.size();
  }
};

core::NodeId AddObject(core::Graph& g, int cls) {
  core::Node n;
  n.class_id = core::ClassId{cls};
  n.mean_score = 0.9;
  n.observations = 5;
  return g.AddNode(n);
}

void Connect(core::Graph& g, core::NodeId a, core::NodeId b, const Eigen::Vector3d& d, core::GraphDelta* delta) {
  core::Edge e;
  e.i = a;
  e.j = b;
  e.d = d;
  e.cov = Eigen::Matrix3d::Identity() * 0.01;
  e.n_obs = 3;
  ASSERT_TRUE(g.SetEdge(e).ok());
  if (delta) delta->upserted_edges.push_back(*g.FindEdge(a, b));
}

// A chain of 6 objects of mixed classes, 2 m apart along x.
core::Graph Chain(std::vector<core::NodeId>* ids) {
  core::Graph g;
  for (int k = 0; k < 6; ++k) ids->push_back(AddObject(g, k % 3));
  for (int k = 0; k + 1 < 6; ++k) Connect(g, (*ids)[k], (*ids)[k + 1], Eigen::Vector3d(2, 0, 0), nullptr);
  return g;
}

// A new object of class `cls` joined to `to` by `d`, noted in `delta`.
core::NodeId AddJoined(core::Graph& g, int cls, core::NodeId to, const Eigen::Vector3d& d, core::GraphDelta* delta) {
  const core::NodeId n = AddObject(g, cls);
  delta->upserted_nodes.push_back(*g.FindNode(n));
  Connect(g, to, n, d, delta);
  return n;
}

// Whether `index` posts `node` under the key of one of its own walks.
bool Posts(const core::WalkIndex& index, const core::Graph& g, core::NodeId node) {
  core::WalkGraph wg = core::WalkGraph::OverMap(g);
  const int v = wg.VertexOf(node);
  if (v < 0) return false;
  for (const core::WalkOptions& wo : core::DescriptorWalkOptions(index.options())) {
    for (const core::Walk& w : core::EnumerateWalks(wg, v, wo)) {
      std::vector<core::NodeId> hits;
      index.Lookup(core::WalkIndexKey(w), &hits);
      if (std::find(hits.begin(), hits.end(), node) != hits.end()) return true;
    }
  }
  return false;
}

// Intent: a new object noted on the strand is in the index published by the
// next round, and absent from the index the maintainer started with.
TEST(IndexMaintainerTest, RoundFoldsNotedChangesAndPublishes) {
  std::vector<core::NodeId> ids;
  core::Graph g = Chain(&ids);
  Published published;
  auto m = IndexMaintainer::Start(g, 0ms, published.Sink());
  ASSERT_TRUE(m.ok()) << m.status().ToString();

  core::GraphDelta delta;
  const core::NodeId fresh = AddObject(g, 4);
  delta.upserted_nodes.push_back(*g.FindNode(fresh));
  Connect(g, ids[5], fresh, Eigen::Vector3d(0, 2, 0), &delta);
  Connect(g, ids[4], fresh, Eigen::Vector3d(2, 2, 0), &delta);
  EXPECT_FALSE(Posts(*(*m)->initial(), g, fresh));
  EXPECT_TRUE((*m)->current());  // nothing noted yet

  (*m)->Note(delta);
  EXPECT_FALSE((*m)->current());  // noted, not folded
  EXPECT_FALSE((*m)->Offer(g).has_value());  // due at once: handed over
  ASSERT_TRUE(published.WaitFor(1));
  // Current once the round that published has ended.
  for (int k = 0; k < 500 && !(*m)->current(); ++k) std::this_thread::sleep_for(10ms);
  EXPECT_TRUE((*m)->current());
  std::shared_ptr<const core::WalkIndex> index;
  {
    std::lock_guard lock(published.mutex);
    index = published.indexes.back();
  }
  EXPECT_TRUE(Posts(*index, g, fresh));
  EXPECT_TRUE(Posts(*index, g, ids[0]));  // the rest of the map is still there
  EXPECT_EQ((*m)->rounds(), 1u);
  EXPECT_GT((*m)->recomputed_nodes(), 0u);
}

// Intent: within the refresh interval after a round, an offer only says when
// the next round is due; nothing is published before then.
TEST(IndexMaintainerTest, OfferBeforeTheRoundIsDueWaits) {
  std::vector<core::NodeId> ids;
  core::Graph g = Chain(&ids);
  Published published;
  auto m = IndexMaintainer::Start(g, 60s, published.Sink());
  ASSERT_TRUE(m.ok());
  core::GraphDelta first;
  AddJoined(g, 1, ids[2], Eigen::Vector3d(0, 3, 0), &first);
  (*m)->Note(first);
  EXPECT_FALSE((*m)->Offer(g).has_value());
  ASSERT_TRUE(published.WaitFor(1));

  core::GraphDelta second;
  AddJoined(g, 2, ids[3], Eigen::Vector3d(0, -3, 0), &second);
  (*m)->Note(second);
  // The round's end may race the offer: retry until the due time is the interval's.
  std::optional<std::chrono::steady_clock::time_point> due;
  for (int k = 0; k < 200; ++k) {
    due = (*m)->Offer(g);
    if (due && *due - std::chrono::steady_clock::now() > 30s) break;
    std::this_thread::sleep_for(10ms);
  }
  ASSERT_TRUE(due.has_value());
  EXPECT_GT(*due - std::chrono::steady_clock::now(), 30s);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(published.count(), 1u);
  EXPECT_EQ((*m)->rounds(), 1u);
  EXPECT_FALSE((*m)->current());  // the second change waits for its round
}

// Intent: while the map sheds, a round is due shed_refresh after the last
// one, not refresh; once it stops shedding the noted change is handed over
// at once.
TEST(IndexMaintainerTest, SheddingSpacesTheRounds) {
  std::vector<core::NodeId> ids;
  core::Graph g = Chain(&ids);
  Published published;
  auto m = IndexMaintainer::Start(g, 0ms, published.Sink(), 60s);
  ASSERT_TRUE(m.ok());
  core::GraphDelta first;
  AddJoined(g, 1, ids[2], Eigen::Vector3d(0, 3, 0), &first);
  (*m)->Note(first);
  // The first round: none has ended yet, so it is due however the map sheds.
  EXPECT_FALSE((*m)->Offer(g, true).has_value());
  ASSERT_TRUE(published.WaitFor(1));
  for (int k = 0; k < 500 && !(*m)->current(); ++k) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE((*m)->current());

  core::GraphDelta second;
  AddJoined(g, 2, ids[3], Eigen::Vector3d(0, -3, 0), &second);
  (*m)->Note(second);
  const auto due = (*m)->Offer(g, true);
  ASSERT_TRUE(due.has_value());
  EXPECT_GT(*due - std::chrono::steady_clock::now(), 30s);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(published.count(), 1u);
  EXPECT_FALSE((*m)->current());
  // Not shedding: refresh 0, due at once.
  EXPECT_FALSE((*m)->Offer(g, false).has_value());
  ASSERT_TRUE(published.WaitFor(2));
  EXPECT_EQ((*m)->rounds(), 2u);
}

// Intent: past capacity a round gives the cores away as it goes (it sleeps
// at WalkIndex's pace points) and still publishes the index a build over
// the graph would be; not shedding, it never sleeps.
TEST(IndexMaintainerTest, WhileSheddingARoundSleepsAsItGoesAndPublishesTheSameIndex) {
  core::testing::World w = core::testing::RandomWorld(1500, 5);
  core::Graph& g = w.graph;
  Published published;
  auto m = IndexMaintainer::Start(g, 0ms, published.Sink(), 0ms);
  ASSERT_TRUE(m.ok());
  auto retire = [&](std::size_t from) {
    core::GraphDelta delta;
    for (std::size_t k = from; k < w.ids.size(); k += 10) {
      g.MutableNode(w.ids[k])->state = core::NodeState::kRetired;
      delta.upserted_nodes.push_back(*g.FindNode(w.ids[k]));
    }
    (*m)->Note(delta);
  };
  retire(0);
  EXPECT_FALSE((*m)->Offer(g, /*shedding=*/false).has_value());
  ASSERT_TRUE(published.WaitFor(1));
  EXPECT_EQ((*m)->paced_sleeps(), 0u);
  for (int k = 0; k < 500 && !(*m)->current(); ++k) std::this_thread::sleep_for(10ms);
  retire(5);
  EXPECT_FALSE((*m)->Offer(g, /*shedding=*/true).has_value());
  ASSERT_TRUE(published.WaitFor(2));
  EXPECT_GE((*m)->paced_sleeps(), 2u);
  std::shared_ptr<const core::WalkIndex> index;
  {
    std::lock_guard lock(published.mutex);
    index = published.indexes.back();
  }
  core::Result<core::WalkIndex> built = core::WalkIndex::Build(g, index->options());
  ASSERT_TRUE(built.ok());
  EXPECT_EQ(index->indexed_nodes(), built->indexed_nodes());
  // Every key a live node's walks post reads the same nodes in both.
  core::WalkGraph wg = core::WalkGraph::OverMap(g);
  std::size_t keys = 0;
  for (std::size_t k = 0; k < w.ids.size(); k += 7) {
    const int v = wg.VertexOf(w.ids[k]);
    if (v < 0) continue;
    for (const core::Walk& walk : core::EnumerateWalks(wg, v, index->options().walks)) {
      std::vector<core::NodeId> a, b;
      (void)index->Lookup(core::WalkIndexKey(walk), &a);
      (void)built->Lookup(core::WalkIndexKey(walk), &b);
      std::sort(a.begin(), a.end());
      std::sort(b.begin(), b.end());
      ASSERT_EQ(a, b);
      ++keys;
    }
  }
  EXPECT_GT(keys, 100u);
}

// Intent: an offer with nothing noted hands nothing over.
TEST(IndexMaintainerTest, NothingNotedNothingHandedOver) {
  std::vector<core::NodeId> ids;
  core::Graph g = Chain(&ids);
  Published published;
  auto m = IndexMaintainer::Start(g, 0ms, published.Sink());
  ASSERT_TRUE(m.ok());
  EXPECT_FALSE((*m)->Offer(g).has_value());
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(published.count(), 0u);
  EXPECT_EQ((*m)->rounds(), 0u);
}

// Intent: Rebuild replaces the index by one over the new graph and publishes it.
TEST(IndexMaintainerTest, RebuildPublishesAnIndexOverTheNewGraph) {
  std::vector<core::NodeId> ids;
  core::Graph g = Chain(&ids);
  Published published;
  auto m = IndexMaintainer::Start(g, 0ms, published.Sink());
  ASSERT_TRUE(m.ok());
  core::Graph other = g;
  const core::NodeId extra = AddObject(other, 5);
  Connect(other, ids[1], extra, Eigen::Vector3d(0, 2, 0), nullptr);
  Connect(other, ids[2], extra, Eigen::Vector3d(-2, 2, 0), nullptr);
  ASSERT_TRUE((*m)->Rebuild(other).ok());
  ASSERT_TRUE(published.WaitFor(1));
  std::lock_guard lock(published.mutex);
  EXPECT_TRUE(Posts(*published.indexes.back(), other, extra));
  EXPECT_TRUE(Posts(*(*m)->initial(), other, extra));
}

}  // namespace
}  // namespace oltsm::api
