#include "api/helper_lanes.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <random>
#include <vector>

#include "core/localizer.h"
#include "tests/core/test_worlds.h"

namespace oltsm::api {
namespace {

// Every task runs exactly once, on a lane in [0, count()), and the caller
// takes part (lane 0).
TEST(HelperLanesTest, RunsEveryTaskOnceOnItsLanes) {
  HelperLanes lanes("test-lane", 2);
  ASSERT_EQ(lanes.count(), 3);
  for (int round = 0; round < 20; ++round) {
    const std::size_t n = 500 + static_cast<std::size_t>(round);
    std::vector<std::atomic<int>> runs(n);
    std::vector<int> lane_of(n, -1);
    lanes.Run(n, [&](int lane, std::size_t t) {
      runs[t].fetch_add(1);
      lane_of[t] = lane;
    });
    for (std::size_t t = 0; t < n; ++t) {
      ASSERT_EQ(runs[t].load(), 1) << "task " << t;
      ASSERT_GE(lane_of[t], 0);
      ASSERT_LT(lane_of[t], 3);
    }
  }
}

// Many short Runs back to back: helpers often wake after the caller has
// done every task (the job is closed by then); no task runs twice or is
// lost, and no Run waits for a helper that never joins.
TEST(HelperLanesTest, ShortRunsBackToBack) {
  HelperLanes lanes("test-lane", 2);
  std::vector<std::atomic<int>> runs(8);
  for (int round = 0; round < 5000; ++round) {
    const std::size_t n = 2 + static_cast<std::size_t>(round % 6);
    for (auto& r : runs) r.store(0);
    lanes.Run(n, [&](int, std::size_t t) { runs[t].fetch_add(1); });
    for (std::size_t t = 0; t < runs.size(); ++t) ASSERT_EQ(runs[t].load(), t < n ? 1 : 0) << "round " << round;
  }
}

// Two tasks that each wait for the other to start finish only when two lanes
// run at once (with one lane the first would time out).
TEST(HelperLanesTest, TwoLanesRunAtOnce) {
  HelperLanes lanes("test-lane", 1);
  std::mutex m;
  std::condition_variable cv;
  int started = 0;
  std::atomic<int> met{0};
  lanes.Run(2, [&](int, std::size_t) {
    std::unique_lock lock(m);
    ++started;
    cv.notify_all();
    if (cv.wait_for(lock, std::chrono::seconds(10), [&] { return started == 2; })) met.fetch_add(1);
  });
  EXPECT_EQ(met.load(), 2);
}

// Helpers run at their role's nice value (−10 for kInteractive when the
// process may raise priorities, else the default); the caller keeps its own.
TEST(HelperLanesTest, HelpersRunAtTheirRolesPriority) {
  HelperLanes lanes("test-lane", 1, storage::ThreadRole::kInteractive);
  std::mutex m;
  std::condition_variable cv;
  int started = 0;
  std::vector<std::pair<int, int>> nice_of_lane;
  lanes.Run(2, [&](int lane, std::size_t) {
    std::unique_lock lock(m);
    ++started;
    nice_of_lane.emplace_back(lane, getpriority(PRIO_PROCESS, static_cast<id_t>(gettid())));
    cv.notify_all();
    cv.wait_for(lock, std::chrono::seconds(10), [&] { return started == 2; });
  });
  ASSERT_EQ(nice_of_lane.size(), 2u);
  for (const auto& [lane, nice] : nice_of_lane) {
    EXPECT_EQ(nice, lane == 0 ? 0 : (lanes.priority_applied() ? -10 : 0)) << "lane " << lane;
  }
}

// Without helpers everything runs on the caller, in order.
TEST(HelperLanesTest, NoHelpersRunsOnTheCaller) {
  HelperLanes lanes("test-lane", 0);
  EXPECT_EQ(lanes.count(), 1);
  std::vector<std::size_t> order;
  lanes.Run(5, [&](int lane, std::size_t t) {
    EXPECT_EQ(lane, 0);
    order.push_back(t);
  });
  EXPECT_EQ(order, (std::vector<std::size_t>{0, 1, 2, 3, 4}));
}

// A localization on two lanes gives the answer it gives alone, field by
// field, on a 2000-node map with noisy queries (pairs, scores, alternatives).
TEST(HelperLanesTest, LocalizationOnLanesAnswersAsAlone) {
  core::testing::World world = core::testing::RandomWorld(2000, 101);
  core::Result<core::WalkIndex> index = core::WalkIndex::Build(world.graph);
  ASSERT_TRUE(index.ok());
  core::Localizer alone(world.graph, *index, &world.layout);
  core::Localizer spread(world.graph, *index, &world.layout);
  HelperLanes lanes("test-lane", 1);
  spread.SetLanes(&lanes);
  std::mt19937_64 rng(7);
  core::testing::QueryNoise noise;
  noise.position_sigma_m = 0.15;
  noise.missing = 0.2;
  noise.false_rate = 0.1;
  int localized = 0;
  for (int k = 0; k < 12; ++k) {
    const core::testing::QuerySample s = core::testing::MakeQuery(world, rng, noise);
    core::Result<core::LocalizationResult> a = alone.Localize(s.query, core::LocalizeOptions{});
    core::Result<core::LocalizationResult> b = spread.Localize(s.query, core::LocalizeOptions{});
    ASSERT_TRUE(a.ok());
    ASSERT_TRUE(b.ok());
    EXPECT_EQ(a->status, b->status);
    EXPECT_EQ(a->anchor, b->anchor);
    EXPECT_EQ(a->score, b->score);
    EXPECT_EQ(a->position, b->position);
    EXPECT_EQ(a->postings_read, b->postings_read);
    ASSERT_EQ(a->pairs.size(), b->pairs.size());
    for (std::size_t p = 0; p < a->pairs.size(); ++p) {
      EXPECT_EQ(a->pairs[p].node, b->pairs[p].node);
      EXPECT_EQ(a->pairs[p].similarity, b->pairs[p].similarity);
      EXPECT_EQ(a->pairs[p].s_theta, b->pairs[p].s_theta);
    }
    ASSERT_EQ(a->alternatives.size(), b->alternatives.size());
    for (std::size_t p = 0; p < a->alternatives.size(); ++p) {
      EXPECT_EQ(a->alternatives[p].anchor, b->alternatives[p].anchor);
      EXPECT_EQ(a->alternatives[p].score, b->alternatives[p].score);
    }
    localized += a->status == core::LocalizationStatus::kLocalized;
  }
  EXPECT_GE(localized, 6);  // the comparison covers real answers, not only empty ones
}

}  // namespace
}  // namespace oltsm::api
