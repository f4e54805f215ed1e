#include "api/helper_lanes.h"

#include <algorithm>
#include <utility>

namespace oltsm::api {

HelperLanes::HelperLanes(std::string thread_name, int helpers, storage::ThreadRole role)
    : name_(std::move(thread_name)), role_(role) {
  std::vector<std::promise<bool>> applied(static_cast<std::size_t>(std::max(helpers, 0)));
  for (std::size_t k = 0; k < applied.size(); ++k) {
    threads_.emplace_back([this, k, a = &applied[k]] { Helper(static_cast<int>(k) + 1, a); });
  }
  for (std::promise<bool>& a : applied) priority_applied_ = a.get_future().get() && priority_applied_;
}

HelperLanes::~HelperLanes() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  start_cv_.notify_all();
  for (std::thread& t : threads_) t.join();
}

void HelperLanes::Drain(int lane) {
  for (;;) {
    const std::size_t t = next_.fetch_add(1, std::memory_order_relaxed);
    if (t >= tasks_) return;
    (*fn_)(lane, t);
    done_.fetch_add(1, std::memory_order_acq_rel);
  }
}

void HelperLanes::Run(std::size_t tasks, const std::function<void(int lane, std::size_t task)>& fn) {
  if (tasks == 0) return;
  std::lock_guard run(run_mutex_);
  if (threads_.empty() || tasks == 1) {
    for (std::size_t t = 0; t < tasks; ++t) fn(0, t);
    return;
  }
  {
    std::lock_guard lock(mutex_);
    fn_ = &fn;
    tasks_ = tasks;
    next_.store(0, std::memory_order_relaxed);
    done_.store(0, std::memory_order_relaxed);
    open_ = true;
    ++generation_;
  }
  start_cv_.notify_all();
  Drain(0);
  std::unique_lock lock(mutex_);
  // Every task done and no helper inside Drain (one that took a task is
  // waited for; one still asleep will find the job closed).
  done_cv_.wait(lock, [&] { return done_.load(std::memory_order_acquire) == tasks_ && active_ == 0; });
  open_ = false;
  fn_ = nullptr;
}

void HelperLanes::Helper(int lane, std::promise<bool>* applied) {
  applied->set_value(storage::SetThreadRole(name_.c_str(), role_));  // the constructor's: not touched after
  std::uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      start_cv_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      if (!open_) continue;
      ++active_;
    }
    Drain(lane);
    {
      std::lock_guard lock(mutex_);
      --active_;
    }
    done_cv_.notify_all();
  }
}

}  // namespace oltsm::api
