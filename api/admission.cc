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
    // Enough commits for d_q to say something (a trickle is never slow).
    const bool measured = static_cast<int>(delays_ms_.size()) >= std::max(1, options_.min_commits);
    if (!delays_ms_.empty()) {
      // d_q = the q-quantile of d over the interval's commits
      const double q = std::clamp(options_.quantile, 0.0, 1.0);
      const auto rank =
          std::min(delays_ms_.size() - 1, static_cast<std::size_t>(q * static_cast<double>(delays_ms_.size())));
      auto at = delays_ms_.begin() + static_cast<std::ptrdiff_t>(rank);
      std::nth_element(delays_ms_.begin(), at, delays_ms_.end());
      last_delay_ms_ = *at;
      slow = measured && *at > options_.target_ms;
    }
    // δ = 1 − c / o, over the interval and over the run of slow intervals
    const auto unserved = [](double offered, double served) {
      return offered > 0 ? std::clamp(1.0 - served / offered, 0.0, 1.0) : 0.0;
    };
    const double deficit = unserved(offered_, served_);
    slow_run_ = slow ? slow_run_ + 1 : 0;
    overflow_run_ = slow && overflowed_ ? overflow_run_ + 1 : 0;
    // Free of stalls: the I/O threads' loop sampled and never lagged
    // stall_ms (up to now: a stall that ended the interval is sampled late).
    bool clean = false;
    if (slow && options_.enter_after_clean > 0 && options_.loop_lag_max_ms) {
      const double lag_ms = options_.loop_lag_max_ms(interval_start_, now);
      clean = lag_ms >= 0.0 && lag_ms < options_.stall_ms;
    }
    clean_run_ = clean ? clean_run_ + 1 : 0;
    if (slow) {
      run_offered_ += offered_;
      run_served_ += served_;
    } else {
      run_offered_ = run_served_ = 0;
    }
    const double run_deficit = unserved(static_cast<double>(run_offered_), static_cast<double>(run_served_));
    // The share that matches the map's rate and drains its standing delay
    // d_q within one interval I: δ + (d_q / I)(1 − δ).
    const auto draining = [&](double unserved_share) {
      const double standing = std::clamp(last_delay_ms_ / options_.interval_ms, 0.0, 1.0);
      return unserved_share + standing * (1.0 - unserved_share);
    };
    const int k_deficit = std::max(1, options_.enter_after_deficit);
    // Refusing starts after k slow intervals in a row (k_δ when δ ≥ 0.25, or
    // when each overflowed the map's queue; k_c when each was free of
    // stalls), at p = max(Δ, draining(δ));
    // then per slow interval
    // p ← min(p_max, max(p + Δ, draining(δ_I))), else max(0, p − Δ/2).
    if (slow && p_ > 0.0) {
      p_ = std::min(options_.max_refuse, std::max(p_ + options_.step, draining(deficit)));
    } else if (slow && (slow_run_ >= std::max(1, options_.enter_after) ||
                        (slow_run_ >= k_deficit && run_deficit >= options_.enter_deficit) ||
                        (options_.enter_on_overflow && overflow_run_ >= k_deficit) ||
                        (options_.enter_after_clean > 0 && clean_run_ >= options_.enter_after_clean))) {
      p_ = std::min(options_.max_refuse, std::max(options_.step, draining(run_deficit)));
    } else if (!slow) {
      // Recovering: p − Δ/2, or at once down to the share the map could not
      // serve at its last slow interval's rate (served there: its capacity
      // then), 1 − c_slow / o_I, if that is lower (an interval with d_q
      // measured under target, not a trickle).
      double next = p_ - 0.5 * options_.step;
      if (p_ > 0.0 && measured && last_slow_served_ > 0 && offered_ > 0) {
        next = std::min(next, 1.0 - static_cast<double>(last_slow_served_) / offered_);
      }
      p_ = std::max(0.0, next);
    }
    // A slow interval that left a share unserved was the map at its
    // capacity; one that served what it was offered (CPU contention, a
    // stall) says nothing of it, and recovery then takes the Δ/2 steps.
    if (slow) last_slow_served_ = deficit >= options_.enter_deficit ? served_ : 0;
    if (p_ == 0.0) last_slow_served_ = 0;
    offered_ = served_ = 0;
    overflowed_ = false;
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
  ++served_;
  return slow_run_;
}

void SojournAdmission::Overflow(Clock::time_point now) {
  std::lock_guard lock(mutex_);
  Roll(now);
  overflowed_ = true;
}

bool SojournAdmission::Admit(Clock::time_point now) {
  std::lock_guard lock(mutex_);
  Roll(now);
  ++offered_;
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
