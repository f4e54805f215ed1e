#include "api/compute_queue.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <future>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace oltsm::api {
namespace {

using namespace std::chrono_literals;

// What the tasks did, and a gate the first one waits at.
struct Log {
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<int> ran, dropped;
  std::vector<std::thread::id> threads;
  bool open = false;
  bool first_started = false;

  ComputeQueue::Task Task(int id, bool gated = false) {
    return [this, id, gated](bool run) {
      std::unique_lock lock(mutex);
      if (!run) {
        dropped.push_back(id);
        return;
      }
      if (gated) {
        first_started = true;
        cv.notify_all();
        cv.wait(lock, [&] { return open; });
      }
      ran.push_back(id);
      threads.push_back(std::this_thread::get_id());
      cv.notify_all();
    };
  }
  bool WaitFor(std::size_t n_ran) {
    std::unique_lock lock(mutex);
    return cv.wait_for(lock, 10s, [&] { return ran.size() >= n_ran; });
  }
  bool WaitStarted() {
    std::unique_lock lock(mutex);
    return cv.wait_for(lock, 10s, [&] { return first_started; });
  }
  void Open() {
    std::lock_guard lock(mutex);
    open = true;
    cv.notify_all();
  }
};

// Tasks run in order, on the queue's own thread; past the bound of waiting
// tasks Post refuses (and the refused task is never called).
TEST(ComputeQueueTest, RunsTasksInOrderOnItsThreadAndRefusesPastTheBound) {
  Log log;
  ComputeQueue queue("test-compute", /*max_queued=*/2);
  ASSERT_TRUE(queue.Post(log.Task(1, /*gated=*/true)));
  ASSERT_TRUE(log.WaitStarted());  // task 1 is running, held at the gate
  EXPECT_TRUE(queue.Post(log.Task(2)));
  EXPECT_TRUE(queue.Post(log.Task(3)));
  EXPECT_FALSE(queue.Post(log.Task(4)));  // two waiting: full
  log.Open();
  ASSERT_TRUE(log.WaitFor(3));
  EXPECT_TRUE(queue.Post(log.Task(5)));  // room again
  ASSERT_TRUE(log.WaitFor(4));
  std::lock_guard lock(log.mutex);
  EXPECT_EQ(log.ran, (std::vector<int>{1, 2, 3, 5}));
  EXPECT_TRUE(log.dropped.empty());
  for (const std::thread::id& id : log.threads) {
    EXPECT_EQ(id, log.threads.front());
    EXPECT_NE(id, std::this_thread::get_id());
  }
}

// Stop lets the running task finish and calls each waiting one with false
// (so it can still answer its request); afterwards Post refuses.
TEST(ComputeQueueTest, StopAnswersWaitingTasksAndRefusesNewOnes) {
  Log log;
  ComputeQueue queue("test-compute", 8);
  ASSERT_TRUE(queue.Post(log.Task(1, /*gated=*/true)));
  ASSERT_TRUE(log.WaitStarted());
  ASSERT_TRUE(queue.Post(log.Task(2)));
  ASSERT_TRUE(queue.Post(log.Task(3)));
  std::thread opener([&] {
    std::this_thread::sleep_for(50ms);
    log.Open();  // Stop waits for the running task
  });
  queue.Stop();
  opener.join();
  queue.Stop();  // idempotent
  EXPECT_FALSE(queue.Post(log.Task(4)));
  std::lock_guard lock(log.mutex);
  EXPECT_EQ(log.ran, (std::vector<int>{1}));
  EXPECT_EQ(log.dropped, (std::vector<int>{2, 3}));
}

// The nice value the calling thread runs at.
int ThreadNice() { return getpriority(PRIO_PROCESS, static_cast<id_t>(gettid())); }

// A queue's tasks run at its role's nice value: +10 for background work
// (always permitted), −10 for interactive work when the process may raise
// priorities (priority_applied() says whether it could; if not, the thread
// keeps the default).
TEST(ComputeQueueTest, TasksRunAtTheQueuesPriority) {
  struct Case {
    storage::ThreadRole role;
    int nice;
  };
  for (const Case c : {Case{storage::ThreadRole::kBackground, 10}, Case{storage::ThreadRole::kInteractive, -10},
                       Case{storage::ThreadRole::kRequest, 0}}) {
    ComputeQueue queue("test-compute", 2, c.role);
    std::promise<int> seen;
    ASSERT_TRUE(queue.Post([&seen](bool run) { seen.set_value(run ? ThreadNice() : 99); }));
    const int nice = seen.get_future().get();
    if (c.role != storage::ThreadRole::kInteractive) {
      EXPECT_TRUE(queue.priority_applied());
    }
    EXPECT_EQ(nice, queue.priority_applied() ? c.nice : 0) << "nice " << c.nice;
  }
  EXPECT_EQ(ThreadNice(), 0);  // the caller's own priority is left alone
}

}  // namespace
}  // namespace oltsm::api
