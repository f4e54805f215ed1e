#pragma once
// Admission by sojourn time (DESIGN §8: past capacity, admitted frames keep
// their latency and the excess is refused at once with 503 and Retry-After).
//
// The queue-length rule of MapRuntime (queued frames × strand cost) sees only
// the strand's backlog. Past capacity on two cores the backlog is as much in
// the CPU as in the queue: I/O, strand, writer and WAL sync all want a core,
// and every admitted frame makes the others wait. So the controller watches
// what admitted frames actually experience — the sojourn from admission to
// durable commit — in the manner of CoDel (Nichols & Jacobson, "Controlling
// Queue Delay", 2012): the minimum sojourn over an interval is the standing
// delay a burst cannot explain. Per interval I:
//
//   d_min  = min sojourn of the batches committed in I
//   p     ← min(p_max, p + Δ)   if d_min > target      (standing delay: refuse more)
//   p     ← max(0, p − Δ / 2)   otherwise (or no commit) (recovering)
//
// and a fraction p of the frames offered is refused, spread evenly (an
// accumulator, not a coin: deterministic and fair across robots sending in
// turn). Below capacity d_min stays a few milliseconds and p stays 0.

#include <chrono>
#include <mutex>

namespace oltsm::api {

struct SojournAdmissionOptions {
  double target_ms = 5.0;     // standing delay tolerated
  double interval_ms = 100.0; // I
  double step = 0.1;          // Δ
  double max_refuse = 0.95;   // p_max
};

// Thread-safe.
class SojournAdmission {
 public:
  using Clock = std::chrono::steady_clock;
  explicit SojournAdmission(SojournAdmissionOptions options = {}) : options_(options) {}

  // A batch admitted at `admitted` was committed at `now`.
  void Observe(Clock::time_point admitted, Clock::time_point now);
  // Whether a batch offered at `now` is admitted.
  bool Admit(Clock::time_point now);
  // The current refusal fraction p.
  double refuse_fraction() const;

 private:
  void Roll(Clock::time_point now);  // closes intervals that ended before `now`

  SojournAdmissionOptions options_;
  mutable std::mutex mutex_;
  Clock::time_point interval_start_{};
  bool started_ = false;
  double min_sojourn_ms_ = -1.0;  // < 0: no commit in this interval yet
  double p_ = 0.0;
  double credit_ = 0.0;
};

}  // namespace oltsm::api
