#pragma once
// A share of one core for a kind of background work, kept as a token bucket
// of CPU time (milliseconds). Work is charged its expected cost when it is
// accepted — the running mean of what such work cost when it ran — and
// settled with its measured cost once it has run. The bucket refills at
// `share` ms of CPU per ms of wall time, up to `burst_ms`:
//
//   b(t) = min(burst, b(t₀) + share · (t − t₀))      work may start while b > 0
//   accepted:  b ← b − c̄                            c̄: mean cost of settled work
//   settled:   b ← b + c̄ − c,   c̄ ← c̄ + (c − c̄) / 8
//
// What the map's places thread spends on loop-closure checks while the map
// sheds (api/place_worker.h). Not thread-safe: its owner locks.

#include <chrono>

namespace oltsm::api {

class CpuBudget {
 public:
  using Clock = std::chrono::steady_clock;
  // `share` of a core (clamped to [0, 1]); `burst_ms` of CPU at most in the
  // bucket; `initial_cost_ms`: c̄ before any work was settled.
  CpuBudget(double share, double burst_ms, double initial_cost_ms);

  // A full bucket as of `now` (when the budget starts to apply).
  void Reset(Clock::time_point now);
  // Whether work may start at `now`: the bucket, refilled to `now`, is not
  // empty or in debt.
  bool Available(Clock::time_point now);
  // Charges work accepted at `now` its expected cost c̄; returns the charge.
  double Charge(Clock::time_point now);
  // Work charged `charged_ms` was not run after all: the charge comes back.
  void Refund(double charged_ms);
  // Work charged `charged_ms` ran for `cost_ms` of CPU: the difference
  // settles the bucket, and c̄ follows the cost. Work charged nothing
  // (accepted while the budget did not apply) only moves c̄.
  void Settle(double charged_ms, double cost_ms);

  double share() const { return share_; }
  double tokens_ms() const { return tokens_ms_; }
  double mean_cost_ms() const { return mean_cost_ms_; }

 private:
  void Refill(Clock::time_point now);

  double share_;
  double burst_ms_;
  double tokens_ms_;
  double mean_cost_ms_;
  Clock::time_point last_{};
  bool started_ = false;
};

}  // namespace oltsm::api
