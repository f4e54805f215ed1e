#pragma once
// When the machine's own kernel threads took a core during a load run
// (docs/LOAD.md "Kernel work"). On the 2-vCPU guest of docs/PERFORMANCE.md
// the kernel's memory monitor (DAMON: `kdamond.0`, sampling physical memory
// every 500 ms) runs 2–10 ms of CPU in a burst about every 520 ms. The stall
// witness (stall_witness.h) does not see it: kdamond is an ordinary thread,
// so the real-time witness preempts it. But for those milliseconds the
// server and the client share one core, the map's queue builds, and the
// requests in flight then are the phase's tail: at 64 robots × 60 frames/s,
// 3 % of the refusals were in flight during a burst and held its p99 (9.2 ms
// against 2.9 for the rest, "Twenty-sixth session").
//
// The witness watches the kernel threads whose names begin with one of the
// given prefixes (default kdamond, kswapd, kcompactd: memory monitoring,
// reclaim and compaction), found once at start in /proc. A thread of its own
// (SCHED_FIFO when permitted, like the stall witness, so that its samples
// are on time) reads their CPU time (`/proc/PID/schedstat`, ns) every
// `period`; samples with CPU are joined into a burst while less than
// 3 periods apart, and a burst of at least `min_cpu` CPU is a window
// [the sample before its first CPU, its last sample with CPU].
//
// Cost: one read per period and watched thread (2 ms: 500/s each, a few
// microseconds each).

#include <atomic>
#include <chrono>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "clients/load/stall_witness.h"

namespace oltsm::load {

struct KernelBurst {
  std::chrono::steady_clock::time_point from;
  std::chrono::steady_clock::time_point to;
  double cpu_ms = 0;  // the watched threads' CPU within it
};

// Joins samples into bursts: each sample is the watched threads' CPU
// between two sampling times; samples with CPU less than `gap` apart are one
// burst, and a burst of at least `min_cpu` is kept.
class BurstGatherer {
 public:
  BurstGatherer(std::chrono::steady_clock::duration gap, std::chrono::microseconds min_cpu)
      : gap_(gap), min_cpu_(min_cpu) {}
  // `used_ns` of CPU between `previous` and `now`; returns a burst that
  // ended before this sample, if one is kept.
  std::optional<KernelBurst> Add(std::chrono::steady_clock::time_point previous,
                                 std::chrono::steady_clock::time_point now, long long used_ns);
  // The burst still open, if kept (at the end of sampling).
  std::optional<KernelBurst> Finish();

 private:
  const std::chrono::steady_clock::duration gap_;
  const std::chrono::microseconds min_cpu_;
  bool gathering_ = false;
  KernelBurst burst_;
};

class KernelWorkWitness {
 public:
  // Finds the threads and starts sampling. No prefixes, a zero period or no
  // thread found: starts nothing (running() false, no bursts).
  KernelWorkWitness(std::vector<std::string> prefixes, std::chrono::microseconds period,
                    std::chrono::microseconds min_cpu);
  ~KernelWorkWitness();  // stops and joins
  KernelWorkWitness(const KernelWorkWitness&) = delete;
  KernelWorkWitness& operator=(const KernelWorkWitness&) = delete;

  // The bursts that overlap [from, to], sorted (they do not overlap each
  // other). Thread-safe.
  std::vector<KernelBurst> Between(std::chrono::steady_clock::time_point from,
                                   std::chrono::steady_clock::time_point to) const;
  // The watched threads' names (comm), as found at start.
  const std::vector<std::string>& watched() const { return names_; }
  bool running() const { return thread_.joinable(); }
  bool real_time() const { return real_time_; }
  std::chrono::microseconds min_cpu() const { return min_cpu_; }

 private:
  void Run(std::chrono::microseconds period);

  const std::chrono::microseconds min_cpu_;
  std::vector<std::string> names_;
  std::vector<int> fds_;  // /proc/PID/schedstat of each, open
  std::atomic<bool> stop_{false};
  bool real_time_ = false;
  mutable std::mutex mutex_;
  std::vector<KernelBurst> bursts_;  // guarded by mutex_
  std::thread thread_;
};

// The bursts as windows (for OverlapsStall and MergeStalls; cpu -1).
std::vector<StallWindow> AsWindows(const std::vector<KernelBurst>& bursts);

// A thread's CPU time in ns from the text of its /proc/PID/schedstat (the
// first field); -1 if it holds none.
long long SchedstatCpuNs(const std::string& text);

}  // namespace oltsm::load
