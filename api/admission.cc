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
    // p ← min(p_max, p + Δ) if d_min > target, else max(0, p − Δ/2)
    if (min_sojourn_ms_ > options_.target_ms) {
      p_ = std::min(options_.max_refuse, p_ + options_.step);
    } else {
      p_ = std::max(0.0, p_ - 0.5 * options_.step);
    }
    min_sojourn_ms_ = -1.0;
    interval_start_ += std::chrono::duration_cast<Clock::duration>(interval);
    if (p_ == 0.0 && now - interval_start_ >= interval) {
      interval_start_ = now;  // idle: nothing more to decay
      break;
    }
  }
}

void SojournAdmission::Observe(Clock::time_point admitted, Clock::time_point now) {
  std::lock_guard lock(mutex_);
  Roll(now);
  const double ms = std::chrono::duration<double, std::milli>(now - admitted).count();
  if (min_sojourn_ms_ < 0.0 || ms < min_sojourn_ms_) min_sojourn_ms_ = ms;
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

double SojournAdmission::refuse_fraction() const {
  std::lock_guard lock(mutex_);
  return p_;
}

}  // namespace oltsm::api
