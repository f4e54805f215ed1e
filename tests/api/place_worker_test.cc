// Loop-closure queries answered on a thread of their own
// (api/place_worker.h): every accepted query is answered once, under its
// ticket; past the queue bound Submit refuses; Stop drops what is queued.

#include "api/place_worker.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace oltsm::api {
namespace {

using namespace std::chrono_literals;

// An index source the test can hold shut: the worker blocks in it until
// Open(), so queries pile up behind the one being answered.
struct Gate {
  std::mutex mutex;
  std::condition_variable cv;
  bool open = false;
  int calls = 0;
  core::LocalizerPlaceMatcher::IndexSource Source() {
    return [this]() -> std::shared_ptr<const core::WalkIndex> {
      std::unique_lock lock(mutex);
      ++calls;
      cv.notify_all();
      cv.wait(lock, [&] { return open; });
      return nullptr;  // nothing published: the answer is "not localized"
    };
  }
  bool WaitForCalls(int n) {
    std::unique_lock lock(mutex);
    return cv.wait_for(lock, 20s, [&] { return calls >= n; });
  }
  void Open() {
    std::lock_guard lock(mutex);
    open = true;
    cv.notify_all();
  }
};

core::PlaceQuery Query() {
  core::PlaceQuery q;
  for (int k = 0; k < 3; ++k) {
    q.items.push_back(core::PlaceQueryItem{core::ClassId{k}, "", Eigen::Vector3d(k, 0, 0), core::NodeId{k + 1}});
  }
  return q;
}

std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> WaitForAnswers(PlaceWorker& w, std::size_t n) {
  std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> all;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (all.size() < n && std::chrono::steady_clock::now() < deadline) {
    for (auto& a : w.Finished()) all.push_back(std::move(a));
    std::this_thread::sleep_for(1ms);
  }
  return all;
}

TEST(PlaceWorkerTest, AnswersEachAcceptedQueryOnceAndRefusesPastTheBound) {
  Gate gate;
  PlaceWorker worker(gate.Source(), {}, core::LocalizerOptions{}, /*max_queued=*/2);
  const core::Graph graph;
  ASSERT_TRUE(worker.Submit(1, graph, Query()));
  ASSERT_TRUE(gate.WaitForCalls(1));  // ticket 1 is being answered, held at the gate
  EXPECT_TRUE(worker.Submit(2, graph, Query()));
  EXPECT_TRUE(worker.Submit(3, graph, Query()));
  EXPECT_FALSE(worker.Submit(4, graph, Query()));  // two queued: full
  EXPECT_TRUE(worker.Finished().empty());
  gate.Open();
  auto answers = WaitForAnswers(worker, 3);
  ASSERT_EQ(answers.size(), 3u);
  std::vector<std::uint64_t> tickets;
  for (const auto& [ticket, answer] : answers) {
    tickets.push_back(ticket);
    ASSERT_TRUE(answer.ok()) << answer.status().ToString();
    EXPECT_EQ(answer->outcome, core::PlaceOutcome::kNotLocalized);
  }
  std::sort(tickets.begin(), tickets.end());
  EXPECT_EQ(tickets, (std::vector<std::uint64_t>{1, 2, 3}));
  EXPECT_EQ(worker.answered(), 3u);
  EXPECT_TRUE(worker.Finished().empty());  // each answer is handed out once
  EXPECT_TRUE(worker.Submit(5, graph, Query()));  // room again
  EXPECT_EQ(WaitForAnswers(worker, 1).size(), 1u);
}

TEST(PlaceWorkerTest, StopDropsQueuedQueriesAndRefusesNewOnes) {
  Gate gate;
  PlaceWorker worker(gate.Source(), {}, core::LocalizerOptions{}, 8);
  const core::Graph graph;
  ASSERT_TRUE(worker.Submit(1, graph, Query()));
  ASSERT_TRUE(gate.WaitForCalls(1));
  ASSERT_TRUE(worker.Submit(2, graph, Query()));
  std::thread opener([&] {
    std::this_thread::sleep_for(50ms);
    gate.Open();  // lets the query being answered finish; Stop waits for it
  });
  worker.Stop();
  opener.join();
  worker.Stop();  // idempotent
  EXPECT_FALSE(worker.Submit(3, graph, Query()));
  const auto answers = worker.Finished();
  // The query being answered when Stop came finished; the queued one was dropped.
  ASSERT_EQ(answers.size(), 1u);
  EXPECT_EQ(answers[0].first, 1u);
  EXPECT_EQ(worker.answered(), 1u);
}

core::PlaceQuery LoopCheck() {
  core::PlaceQuery q = Query();
  q.loop_check = true;
  return q;
}

// Intent: while the map sheds, loop-closure checks get a share of a core
// (api/cpu_budget.h). Charged as they are accepted, they spend the burst and
// the worker stops taking them; relocalization is still taken; the checks'
// measured cost (here almost nothing) settles the charge once answered, and
// the worker takes checks again. Not shedding, checks are never held.
TEST(PlaceWorkerTest, WhileSheddingLoopChecksAreHeldToTheirShareOfACore) {
  Gate gate;
  PlaceWorker worker(gate.Source(), {}, core::LocalizerOptions{}, 32, /*shed_loop_cpu=*/0.1);
  const core::Graph graph;
  EXPECT_TRUE(worker.AcceptsLoopCheck());
  worker.SetShedding(true);
  std::uint64_t ticket = 0;
  int taken = 0;
  while (worker.AcceptsLoopCheck() && taken < 20) {
    ASSERT_TRUE(worker.Submit(++ticket, graph, LoopCheck()));
    ++taken;
  }
  // 20 ms of burst at an expected 3 ms a check (a little more if this
  // machine paused in between: 0.1 ms of budget per ms).
  EXPECT_GE(taken, 7);
  EXPECT_LE(taken, 12);
  EXPECT_FALSE(worker.AcceptsLoopCheck());
  EXPECT_TRUE(worker.Submit(++ticket, graph, Query()));  // a relocalization is taken
  EXPECT_FALSE(worker.AcceptsLoopCheck());
  // Answered at a fraction of their charge: the budget has room again.
  gate.Open();
  ASSERT_EQ(WaitForAnswers(worker, static_cast<std::size_t>(taken) + 1).size(), static_cast<std::size_t>(taken) + 1);
  EXPECT_TRUE(worker.AcceptsLoopCheck());
  // Not shedding: never held.
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(worker.Submit(++ticket, graph, LoopCheck()));
  worker.SetShedding(false);
  EXPECT_TRUE(worker.AcceptsLoopCheck());
}

TEST(PlaceWorkerTest, NoShareTakesNoLoopCheckWhileSheddingAndAFullShareEveryOne) {
  Gate gate;
  gate.Open();
  PlaceWorker none(gate.Source(), {}, core::LocalizerOptions{}, 32, 0.0);
  PlaceWorker full(gate.Source(), {}, core::LocalizerOptions{}, 32, 1.0);
  const core::Graph graph;
  none.SetShedding(true);
  full.SetShedding(true);
  EXPECT_FALSE(none.AcceptsLoopCheck());
  EXPECT_TRUE(none.Submit(1, graph, Query()));  // relocalization is never held
  for (std::uint64_t k = 1; k <= 20; ++k) {
    ASSERT_TRUE(full.AcceptsLoopCheck()) << k;
    ASSERT_TRUE(full.Submit(k, graph, LoopCheck()));
  }
  none.SetShedding(false);
  EXPECT_TRUE(none.AcceptsLoopCheck());
}

}  // namespace
}  // namespace oltsm::api
