#include "api/cpu_budget.h"

#include <algorithm>

namespace oltsm::api {

CpuBudget::CpuBudget(double share, double burst_ms, double initial_cost_ms)
    : share_(std::clamp(share, 0.0, 1.0)),
      burst_ms_(std::max(burst_ms, 0.0)),
      tokens_ms_(burst_ms_),
      mean_cost_ms_(std::max(initial_cost_ms, 0.0)) {}

void CpuBudget::Reset(Clock::time_point now) {
  tokens_ms_ = burst_ms_;
  last_ = now;
  started_ = true;
}

void CpuBudget::Refill(Clock::time_point now) {
  if (!started_) return Reset(now);
  if (now <= last_) return;
  // b(t) = min(burst, b(t₀) + share · (t − t₀))
  const double elapsed_ms = std::chrono::duration<double, std::milli>(now - last_).count();
  tokens_ms_ = std::min(burst_ms_, tokens_ms_ + share_ * elapsed_ms);
  last_ = now;
}

bool CpuBudget::Available(Clock::time_point now) {
  Refill(now);
  return tokens_ms_ > 0.0;
}

double CpuBudget::Charge(Clock::time_point now) {
  Refill(now);
  // b ← b − c̄
  tokens_ms_ -= mean_cost_ms_;
  return mean_cost_ms_;
}

void CpuBudget::Refund(double charged_ms) { tokens_ms_ = std::min(burst_ms_, tokens_ms_ + charged_ms); }

void CpuBudget::Settle(double charged_ms, double cost_ms) {
  cost_ms = std::max(cost_ms, 0.0);
  // b ← b + c̄ − c, for work that was charged (c̄ as it was then)
  if (charged_ms > 0.0) tokens_ms_ = std::min(burst_ms_, tokens_ms_ + charged_ms - cost_ms);
  // c̄ ← c̄ + (c − c̄) / 8
  mean_cost_ms_ += (cost_ms - mean_cost_ms_) / 8.0;
}

}  // namespace oltsm::api
