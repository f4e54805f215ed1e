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
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (sched_getaffinity(0, sizeof allowed, &allowed) != 0) return;
  // Each thread pins itself and sets its policy, and says whether both took
  // (the promise is the thread's own: nothing of this frame outlives the wait).
  std::vector<std::future<bool>> started;
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
    if (!CPU_ISSET(cpu, &allowed)) continue;
    std::promise<bool> ok;
    started.push_back(ok.get_future());
    threads_.emplace_back([this, cpu, period, ok = std::move(ok)]() mutable {
      cpu_set_t one;
      CPU_ZERO(&one);
      CPU_SET(cpu, &one);
      const bool pinned = pthread_setaffinity_np(pthread_self(), sizeof one, &one) == 0;
      sched_param param{};
      param.sched_priority = sched_get_priority_min(SCHED_FIFO);
      const bool fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
      ok.set_value(pinned && fifo);
      Run(cpu, period);
    });
  }
  real_time_ = !started.empty();
  for (std::future<bool>& f : started) real_time_ = f.get() && real_time_;
}

StallWitness::~StallWitness() {
  stop_.store(true);
  for (std::thread& t : threads_) t.join();
}

void StallWitness::Run(int cpu, std::chrono::microseconds period) {
  Clock::time_point last = Clock::now();
  while (!stop_.load(std::memory_order_relaxed)) {
    std::this_thread::sleep_for(period);
    const Clock::time_point now = Clock::now();
    const Clock::time_point due = last + period;
    if (now - due > threshold_) {
      std::lock_guard lock(mutex_);
      windows_.push_back({due, now, cpu});
    }
    last = now;
  }
}

std::vector<StallWindow> StallWitness::Between(Clock::time_point from, Clock::time_point to) const {
  std::vector<StallWindow> out;
  {
    std::lock_guard lock(mutex_);
    for (const StallWindow& w : windows_) {
      if (w.to >= from && w.from <= to) out.push_back(w);
    }
  }
  std::sort(out.begin(), out.end(), [](const StallWindow& a, const StallWindow& b) { return a.from < b.from; });
  return out;
}

std::vector<StallWindow> MergeStalls(std::vector<StallWindow> windows) {
  std::sort(windows.begin(), windows.end(), [](const StallWindow& a, const StallWindow& b) { return a.from < b.from; });
  std::vector<StallWindow> out;
  for (const StallWindow& w : windows) {
    if (!out.empty() && w.from <= out.back().to) {
      out.back().to = std::max(out.back().to, w.to);
      if (out.back().cpu != w.cpu) out.back().cpu = -1;  // several CPUs
    } else {
      out.push_back(w);
    }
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
