#include "api/layout_publisher.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "tests/core/test_worlds.h"

namespace oltsm::api {
namespace {

using namespace std::chrono_literals;

// A map as the publisher sees it: a graph and the revision it is at.
struct FakeMap {
  std::shared_ptr<const core::Graph> graph;
  std::atomic<std::int64_t> revision{0};
  std::atomic<int> reads{0};
  LayoutPublisher::Source Source() {
    return [this] {
      ++reads;
      return std::make_pair(graph, revision.load());
    };
  }
};

std::shared_ptr<const core::ComponentFrames> WaitForRevision(LayoutPublisher& p, std::int64_t revision) {
  for (int i = 0; i < 500; ++i) {
    auto f = p.Current();
    if (f && f->revision >= revision) return f;
    std::this_thread::sleep_for(10ms);
  }
  return nullptr;
}

void Fill(FakeMap& m) {
  m.graph = std::make_shared<const core::Graph>(core::testing::RandomWorld(300, 3).graph);
  m.revision = 5;
}

// Nothing asked, nothing solved; asked, the frames of the map's revision
// are published in the background, the same as a solve on the spot.
TEST(LayoutPublisherTest, SolvesOnlyWhenAskedAndPublishesTheMapsRevision) {
  FakeMap m;
  Fill(m);
  LayoutPublisher p(m.Source(), 10ms);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(m.reads.load(), 0);
  EXPECT_EQ(p.solves(), 0u);
  EXPECT_EQ(p.Get(5), nullptr);  // asks; answers at once
  auto f = WaitForRevision(p, 5);
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->revision, 5);
  EXPECT_EQ(p.solves(), 1u);
  EXPECT_GT(p.last_solve_seconds(), 0.0);
  auto direct = core::SolveComponentFrames(*m.graph, 5);
  ASSERT_TRUE(direct.ok());
  ASSERT_EQ(f->positions.size(), direct->positions.size());
  for (const auto& [n, pos] : direct->positions) EXPECT_EQ(f->positions.at(n), pos);
  // Current frames: a reader of the same revision asks for nothing more.
  EXPECT_EQ(p.Get(5), f);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(p.solves(), 1u);
  // A newer revision is asked for and solved.
  m.revision = 9;
  EXPECT_EQ(p.Get(9), f);
  auto g = WaitForRevision(p, 9);
  ASSERT_NE(g, nullptr);
  EXPECT_EQ(g->revision, 9);
  EXPECT_EQ(p.solves(), 2u);
}

// Solves come at most every interval, however often readers ask.
TEST(LayoutPublisherTest, SolvesAtMostEveryInterval) {
  FakeMap m;
  Fill(m);
  LayoutPublisher p(m.Source(), 400ms);
  p.Get(m.revision);
  ASSERT_NE(WaitForRevision(p, 5), nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 6; r < 30; ++r) {
    m.revision = r;
    p.Get(r);
    std::this_thread::sleep_for(10ms);
  }
  // 240 ms of asking after a solve: none due yet.
  if (std::chrono::steady_clock::now() - t0 < 390ms) {
    EXPECT_EQ(p.solves(), 1u);
  }
  ASSERT_NE(WaitForRevision(p, 29), nullptr);
  EXPECT_EQ(p.solves(), 2u);  // the waiting asks became one solve
}

// While the map sheds, solves wait for the shed interval; when it stops,
// the asks that waited are solved an interval after the last solve.
TEST(LayoutPublisherTest, WhileSheddingSolvesAtMostEveryShedInterval) {
  FakeMap m;
  Fill(m);
  LayoutPublisher p(m.Source(), 20ms, 60s);
  p.Get(m.revision);
  ASSERT_NE(WaitForRevision(p, 5), nullptr);
  p.SetShedding(true);
  for (int r = 6; r < 30; ++r) {
    m.revision = r;
    p.Get(r);
    std::this_thread::sleep_for(10ms);
  }
  // 240 ms of asking, past the 20 ms interval ten times over.
  EXPECT_EQ(p.solves(), 1u);
  EXPECT_EQ(p.Current()->revision, 5);
  p.SetShedding(false);
  ASSERT_NE(WaitForRevision(p, 29), nullptr);
  EXPECT_EQ(p.solves(), 2u);
}

// An export's frames are kept when newer; an import drops the frames and
// keeps none older than it.
TEST(LayoutPublisherTest, OfferKeepsNewerAndInvalidateDropsOlder) {
  FakeMap m;
  Fill(m);
  LayoutPublisher p(m.Source(), 1h);  // the thread never solves twice here
  auto frames_at = [&](std::int64_t r) {
    auto f = core::SolveComponentFrames(*m.graph, r);
    EXPECT_TRUE(f.ok());
    return std::make_shared<const core::ComponentFrames>(std::move(*f));
  };
  p.Offer(frames_at(7));
  ASSERT_NE(p.Current(), nullptr);
  EXPECT_EQ(p.Current()->revision, 7);
  p.Offer(frames_at(6));
  EXPECT_EQ(p.Current()->revision, 7);
  EXPECT_EQ(p.Get(7)->revision, 7);  // current: nothing asked
  EXPECT_EQ(m.reads.load(), 0);
  p.Invalidate(8);
  EXPECT_EQ(p.Current(), nullptr);
  p.Offer(frames_at(7));
  EXPECT_EQ(p.Current(), nullptr);
  p.Offer(frames_at(8));
  ASSERT_NE(p.Current(), nullptr);
  EXPECT_EQ(p.Current()->revision, 8);
}

// Interval 0: nothing published, nothing solved.
TEST(LayoutPublisherTest, ZeroIntervalPublishesNothing) {
  FakeMap m;
  Fill(m);
  LayoutPublisher p(m.Source(), 0ms);
  EXPECT_EQ(p.Get(5), nullptr);
  auto f = core::SolveComponentFrames(*m.graph, 5);
  ASSERT_TRUE(f.ok());
  p.Offer(std::make_shared<const core::ComponentFrames>(std::move(*f)));
  EXPECT_EQ(p.Current(), nullptr);
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(m.reads.load(), 0);
}

}  // namespace
}  // namespace oltsm::api
