#include "api/admission.h"

#include <algorithm>

namespace oltsm::api {

void SojournAdmission::Roll(Clock::time_point now) {
  const auto interval = std::chrono::duration<double, std::milli>(options_.interval_ms);
  if (!started_) {
    started_ = true;
    interval_start_ = now;
    return;
  }
  while (now - interval_start_ >= interval) {
    bool slow = false;
    if (!delays_ms_.empty()) {
      // d_q = the q-quantile of d over the interval's commits
      const double q = std::clamp(options_.quantile, 0.0, 1.0);
      const auto rank =
          std::min(delays_ms_.size() - 1, static_cast<std::size_t>(q * static_cast<double>(delays_ms_.size())));
      auto at = delays_ms_.begin() + static_cast<std::ptrdiff_t>(rank);
      std::nth_element(delays_ms_.begin(), at, delays_ms_.end());
      last_delay_ms_ = *at;
      slow = static_cast<int>(delays_ms_.size()) >= std::max(1, options_.min_commits) && *at > options_.target_ms;
    }
    // Refusing starts after k slow intervals in a row; then per interval
    // p ← min(p_max, p + Δ) if d_q > target, else max(0, p − Δ/2).
    slow_run_ = slow ? slow_run_ + 1 : 0;
    if (slow && (p_ > 0.0 || slow_run_ >= std::max(1, options_.enter_after))) {
      p_ = std::min(options_.max_refuse, p_ + options_.step);
    } else if (!slow) {
      p_ = std::max(0.0, p_ - 0.5 * options_.step);
    }
    delays_ms_.clear();
    interval_start_ += std::chrono::duration_cast<Clock::duration>(interval);
    if (p_ == 0.0 && now - interval_start_ >= interval) {
      interval_start_ = now;  // idle: nothing more to decay
      break;
    }
  }
}

int SojournAdmission::Observe(Clock::time_point admitted, Clock::time_point now, double service_ms) {
  std::lock_guard lock(mutex_);
  Roll(now);
  // d = s − w − m
  const double sojourn_ms = std::chrono::duration<double, std::milli>(now - admitted).count();
  delays_ms_.push_back(static_cast<float>(std::max(0.0, sojourn_ms - service_ms)));
  return slow_run_;
}

bool SojournAdmission::Admit(Clock::time_point now) {
  std::lock_guard lock(mutex_);
  Roll(now);
  if (p_ <= 0.0) {
    credit_ = 0.0;
    return true;
  }
  credit_ += p_;
  if (credit_ >= 1.0) {
    credit_ -= 1.0;
    return false;
  }
  return true;
}

double SojournAdmission::RefuseFractionAt(Clock::time_point now) {
  std::lock_guard lock(mutex_);
  Roll(now);
  return p_;
}

double SojournAdmission::last_delay_ms() const {
  std::lock_guard lock(mutex_);
  return last_delay_ms_;
}

int SojournAdmission::slow_run() const {
  std::lock_guard lock(mutex_);
  return slow_run_;
}

double SojournAdmission::refuse_fraction() const {
  std::lock_guard lock(mutex_);
  return p_;
}

}  // namespace oltsm::api
