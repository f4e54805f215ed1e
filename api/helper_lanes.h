#pragma once
// core::Lanes over persistent helper threads (core/lanes.h): the caller is
// lane 0 and `helpers` threads of their own are lanes 1..helpers. Tasks are
// handed out one at a time from a shared counter, so a lane that drew cheap
// tasks takes more of them. A Run returns once every task is done: it does
// not wait for a helper that has not woken yet (on a busy machine that can
// take milliseconds); such a helper finds the job closed and goes back to
// sleep. One Run at a time: a second caller waits for the first to finish
// (the localize queue has one thread; the lanes are its).

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <future>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/lanes.h"
#include "storage/thread_role.h"

namespace oltsm::api {

class HelperLanes final : public core::Lanes {
 public:
  // Starts `helpers` threads named `thread_name` (≤ 15 characters kept) with
  // `role`'s priority; returns once every helper has applied it.
  HelperLanes(std::string thread_name, int helpers, storage::ThreadRole role = storage::ThreadRole::kRequest);
  ~HelperLanes() override;  // joins the helpers
  HelperLanes(const HelperLanes&) = delete;
  HelperLanes& operator=(const HelperLanes&) = delete;

  int count() const override { return 1 + static_cast<int>(threads_.size()); }
  void Run(std::size_t tasks, const std::function<void(int lane, std::size_t task)>& fn) override;

  // Whether every helper runs at its role's priority (false: a priority
  // above the default was not permitted).
  bool priority_applied() const { return priority_applied_; }

 private:
  void Helper(int lane, std::promise<bool>* applied);
  void Drain(int lane);

  const std::string name_;
  const storage::ThreadRole role_;
  bool priority_applied_ = true;  // set before the constructor returns
  std::mutex run_mutex_;  // one Run at a time
  std::mutex mutex_;
  std::condition_variable start_cv_, done_cv_;
  // The job of the current Run: set under mutex_ before the helpers wake.
  const std::function<void(int, std::size_t)>* fn_ = nullptr;
  std::size_t tasks_ = 0;
  std::atomic<std::size_t> next_{0};
  std::atomic<std::size_t> done_{0};  // tasks finished in this Run
  std::uint64_t generation_ = 0;      // guarded by mutex_: one per Run
  bool open_ = false;                 // guarded by mutex_: helpers may still join this Run
  int active_ = 0;                    // guarded by mutex_: helpers inside Drain
  bool stop_ = false;                 // guarded by mutex_
  std::vector<std::thread> threads_;
};

}  // namespace oltsm::api
