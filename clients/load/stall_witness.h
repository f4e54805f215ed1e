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
// The witness is one thread per CPU the process may run on, each pinned to
// its CPU, at SCHED_FIFO (the lowest real-time priority, above every
// ordinary thread of the client and the server): it sleeps `period` at a
// time and records each wake-up more than `threshold` late as a stall window
// [when it should have woken, when it did]. One per CPU because a host stops
// one vCPU as often as all: the threads the guest believes running there
// (the map's strand, say) are frozen with it while a witness on the other
// vCPU sees nothing. Ordinary threads cannot delay a witness, however busy
// the cores are; what can is the host, and kernel work that does not yield
// (this guest's kernel is PREEMPT_NONE: a long page-fault or madvise storm
// holds its CPU; docs/PERFORMANCE.md "Nineteenth session" found the server's
// exports doing that). So a window is a stall of the machine, not of the
// load's ordinary scheduling — but not always the host's. Without the
// privilege for SCHED_FIFO (CAP_SYS_NICE or RLIMIT_RTPRIO) the threads run
// as ordinary ones, say so (real_time() false), and their windows then
// cannot tell a stall from the load: reports exclude nothing then.
//
// Cost: one wake-up per period and CPU (2 ms: 500/s each, microseconds each).

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

namespace oltsm::load {

struct StallWindow {
  std::chrono::steady_clock::time_point from;  // when the witness should have woken
  std::chrono::steady_clock::time_point to;    // when it did
  int cpu = -1;                                // the CPU whose witness saw it
};

class StallWitness {
 public:
  // Starts the threads. A zero threshold starts nothing (no windows, not real time).
  StallWitness(std::chrono::microseconds period, std::chrono::microseconds threshold);
  ~StallWitness();  // stops and joins
  StallWitness(const StallWitness&) = delete;
  StallWitness& operator=(const StallWitness&) = delete;

  // The windows that overlap [from, to], sorted by `from` (those of
  // different CPUs may overlap each other). Thread-safe.
  std::vector<StallWindow> Between(std::chrono::steady_clock::time_point from,
                                   std::chrono::steady_clock::time_point to) const;
  // Whether every thread runs at SCHED_FIFO on its CPU (known once they
  // started: the constructor waits for that).
  bool real_time() const { return real_time_; }
  bool running() const { return !threads_.empty(); }
  std::size_t cpus() const { return threads_.size(); }
  std::chrono::microseconds threshold() const { return threshold_; }

 private:
  void Run(int cpu, std::chrono::microseconds period);

  const std::chrono::microseconds threshold_;
  std::atomic<bool> stop_{false};
  bool real_time_ = false;
  mutable std::mutex mutex_;
  std::vector<StallWindow> windows_;  // guarded by mutex_
  std::vector<std::thread> threads_;
};

// The union of `windows` (any order, may overlap): disjoint, sorted.
std::vector<StallWindow> MergeStalls(std::vector<StallWindow> windows);

// Whether [from, to] overlaps one of `windows` (disjoint and sorted: MergeStalls).
bool OverlapsStall(const std::vector<StallWindow>& windows, std::chrono::steady_clock::time_point from,
                   std::chrono::steady_clock::time_point to);

}  // namespace oltsm::load
