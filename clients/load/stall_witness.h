#pragma once
// Whether the machine itself stopped during a load run (docs/LOAD.md "Host
// stalls"). A virtual machine's vCPUs can be descheduled by its host: on the
// 2-vCPU VM the numbers of docs/PERFORMANCE.md were measured on, a thread of
// the highest scheduling class, doing nothing but sleeping 2 ms at a time,
// woke 10–100 ms late a few times a minute — on an idle machine as under load
// (docs/PERFORMANCE.md "Nineteenth session"). No process in the guest runs
// then; every request in flight waits it out, and in a 10 s phase one 100 ms
// stall is a percent of the requests: the phase's p99.
//
// The witness is one thread at SCHED_FIFO (the lowest real-time priority,
// above every ordinary thread of the client and the server): it sleeps
// `period` at a time and records each wake-up more than `threshold` late as a
// stall window [when it should have woken, when it did]. Ordinary threads
// cannot delay it, however busy the cores are, so a window is the host's (or
// the kernel's), not the load's. Without the privilege for SCHED_FIFO
// (CAP_SYS_NICE or RLIMIT_RTPRIO) it runs as an ordinary thread, says so
// (real_time() false), and its windows then cannot tell the host from the
// load: reports exclude nothing then.
//
// Cost: one wake-up per period (2 ms: 500/s, microseconds each).

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

namespace oltsm::load {

struct StallWindow {
  std::chrono::steady_clock::time_point from;  // when the witness should have woken
  std::chrono::steady_clock::time_point to;    // when it did
};

class StallWitness {
 public:
  // Starts the thread. A zero threshold starts nothing (no windows, not real time).
  StallWitness(std::chrono::microseconds period, std::chrono::microseconds threshold);
  ~StallWitness();  // stops and joins
  StallWitness(const StallWitness&) = delete;
  StallWitness& operator=(const StallWitness&) = delete;

  // The windows that overlap [from, to], in time order. Thread-safe.
  std::vector<StallWindow> Between(std::chrono::steady_clock::time_point from,
                                   std::chrono::steady_clock::time_point to) const;
  // Whether the thread runs at SCHED_FIFO (known once it started: the
  // constructor waits for that).
  bool real_time() const { return real_time_; }
  bool running() const { return thread_.joinable(); }
  std::chrono::microseconds threshold() const { return threshold_; }

 private:
  void Run(std::chrono::microseconds period);

  const std::chrono::microseconds threshold_;
  std::atomic<bool> stop_{false};
  bool real_time_ = false;
  mutable std::mutex mutex_;
  std::vector<StallWindow> windows_;  // guarded by mutex_
  std::thread thread_;
};

// Whether [from, to] overlaps one of `windows` (sorted by `from`, disjoint).
bool OverlapsStall(const std::vector<StallWindow>& windows, std::chrono::steady_clock::time_point from,
                   std::chrono::steady_clock::time_point to);

}  // namespace oltsm::load
