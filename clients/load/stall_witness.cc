#include "clients/load/stall_witness.h"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <future>

namespace oltsm::load {

using Clock = std::chrono::steady_clock;

StallWitness::StallWitness(std::chrono::microseconds period, std::chrono::microseconds threshold)
    : threshold_(threshold) {
  if (threshold.count() <= 0 || period.count() <= 0) return;
  // The thread sets its own policy and says which it got (the promise is
  // the thread's own: nothing of this frame outlives the wait).
  std::promise<bool> policy;
  std::future<bool> fifo = policy.get_future();
  thread_ = std::thread([this, period, policy = std::move(policy)]() mutable {
    sched_param param{};
    param.sched_priority = sched_get_priority_min(SCHED_FIFO);
    policy.set_value(pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0);
    Run(period);
  });
  real_time_ = fifo.get();
}

StallWitness::~StallWitness() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

void StallWitness::Run(std::chrono::microseconds period) {
  Clock::time_point last = Clock::now();
  while (!stop_.load(std::memory_order_relaxed)) {
    std::this_thread::sleep_for(period);
    const Clock::time_point now = Clock::now();
    const Clock::time_point due = last + period;
    if (now - due > threshold_) {
      std::lock_guard lock(mutex_);
      windows_.push_back({due, now});
    }
    last = now;
  }
}

std::vector<StallWindow> StallWitness::Between(Clock::time_point from, Clock::time_point to) const {
  std::lock_guard lock(mutex_);
  std::vector<StallWindow> out;
  for (const StallWindow& w : windows_) {
    if (w.to >= from && w.from <= to) out.push_back(w);
  }
  return out;
}

bool OverlapsStall(const std::vector<StallWindow>& windows, Clock::time_point from, Clock::time_point to) {
  // The first window that ends at or after `from`; it overlaps if it begins by `to`.
  auto it = std::lower_bound(windows.begin(), windows.end(), from,
                             [](const StallWindow& w, Clock::time_point t) { return w.to < t; });
  return it != windows.end() && it->from <= to;
}

}  // namespace oltsm::load
