#pragma once
// CPU work taken off the threads that answer (DESIGN §4, §6), e.g. a
// request's: a
// global localization costs tens of milliseconds on a 10k-node map, and on
// an I/O thread every other connection that thread serves (robots' frames
// among them) would wait that long. A ComputeQueue is one thread of its own
// running the posted
// tasks in order; the task answers its request itself (Respond may be
// called from any thread). A queue whose client waits on it runs at
// ThreadRole::kInteractive (storage/thread_role.h).
//
// Bounded: past `max_queued` waiting tasks Post refuses, and the caller
// answers 503 with Retry-After at once, so a burst of expensive requests
// cannot pile up work faster than one core answers it.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "storage/thread_role.h"

namespace oltsm::api {

class ComputeQueue {
 public:
  // A task runs with run = true on the queue's thread, or with run = false
  // on the thread that stops the queue if it stops first: either way it must
  // answer its request.
  using Task = std::function<void(bool run)>;

  // Starts the thread, named `thread_name` (≤ 15 characters are kept), with
  // `role`'s priority (storage/thread_role.h); returns once the thread has
  // applied it.
  ComputeQueue(std::string thread_name, std::size_t max_queued,
               storage::ThreadRole role = storage::ThreadRole::kRequest);
  ~ComputeQueue();  // Stop()s
  ComputeQueue(const ComputeQueue&) = delete;
  ComputeQueue& operator=(const ComputeQueue&) = delete;

  // Queues `task`. False (and `task` is dropped without being called) when
  // max_queued tasks are waiting or the queue has stopped.
  bool Post(Task task);
  // Lets a running task finish, calls every waiting task with false, and
  // joins the thread. Idempotent.
  void Stop();

  // Whether the thread runs at its role's priority (false: a priority above
  // the default was not permitted; it runs at the default).
  bool priority_applied() const { return priority_applied_; }

 private:
  void Run();

  const std::string name_;
  const std::size_t max_queued_;
  const storage::ThreadRole role_;
  bool priority_applied_ = false;  // written by the thread before the constructor returns
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Task> queue_;  // guarded by mutex_
  bool stop_ = false;       // guarded by mutex_
  std::thread thread_;
};

}  // namespace oltsm::api
