#pragma once
// The I/O threads' event-loop lag: how long a handler that is ready waits
// before an I/O thread runs it — for an I/O thread to be free, and for a
// core for it. A request whose bytes have arrived waits about that long
// before it is read, and no other measurement of the server sees it:
// admission (api/admission.h) and the request histograms start once the
// request is read.
//
// A probe (server/loop_probe.h) on each I/O thread's context arms a timer
// every period P and records, when its handler runs at t,
//
//   ℓ = t − t_due
//
// GET /metrics shows its 0.75 quantile over the last 100 ms and its maximum
// over the last second (oltsm_io_loop_lag_seconds, _max_seconds).
//
// What it showed (docs/PERFORMANCE.md "Twenty-first session"): at 32 robots
// × 30 frames/s and at 64 × 30, past capacity, ℓ's 0.75 quantile per second
// was 0.07–0.23 ms, its maximum a few ms — a ready request is read at once
// even past capacity; the frames' time goes to the strand, the writer and
// the log's sync after that.
//
// The next sample is due a period after the last one ran (not after the
// last due time), so a stall of the whole machine delays one sample by the
// stall rather than every sample after it.
//
// Admission reads it too: a slow interval in which the loop lagged 10 ms
// or more was a stall of the machine, not load (api/admission.h).

#include <chrono>
#include <cstddef>
#include <deque>
#include <mutex>

namespace oltsm::api {

// Thread-safe.
class LoopLag {
 public:
  using Clock = std::chrono::steady_clock;
  // Samples kept (the newest; at a 5 ms period, 5 s of them).
  static constexpr std::size_t kKeep = 1024;

  // The probe's handler, due at `due`, ran at `ran` (ℓ = ran − due; a
  // handler early by the clock counts 0).
  void Record(Clock::time_point due, Clock::time_point ran);

  struct Window {
    int samples = 0;
    double quantile_ms = 0.0;  // the q-quantile of ℓ over the window (0 without samples)
    double max_ms = 0.0;
  };
  // The samples whose handler ran in [from, to).
  Window Between(Clock::time_point from, Clock::time_point to, double q) const;

 private:
  struct Sample {
    Clock::time_point ran;
    float lag_ms;
  };
  mutable std::mutex mutex_;
  std::deque<Sample> samples_;  // in the order they ran
};

}  // namespace oltsm::api
