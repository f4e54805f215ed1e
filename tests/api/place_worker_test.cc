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

}  // namespace
}  // namespace oltsm::api
