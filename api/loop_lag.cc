#include "api/loop_lag.h"

#include <algorithm>
#include <iterator>
#include <vector>

namespace oltsm::api {

void LoopLag::Record(Clock::time_point due, Clock::time_point ran) {
  // ℓ = t − t_due
  const double lag_ms = std::max(0.0, std::chrono::duration<double, std::milli>(ran - due).count());
  std::lock_guard lock(mutex_);
  // Kept in the order they ran: each I/O thread's probe records its own
  // samples (server/server.cc), so two may arrive out of that order.
  auto at = samples_.end();
  while (at != samples_.begin() && std::prev(at)->ran > ran) --at;
  samples_.insert(at, {ran, static_cast<float>(lag_ms)});
  while (samples_.size() > kKeep) samples_.pop_front();
}

LoopLag::Window LoopLag::Between(Clock::time_point from, Clock::time_point to, double q) const {
  std::vector<float> lags;
  {
    std::lock_guard lock(mutex_);
    // Samples are kept in the order they ran (Record): `ran` grows along
    // the deque.
    auto first = std::lower_bound(samples_.begin(), samples_.end(), from,
                                  [](const Sample& s, Clock::time_point t) { return s.ran < t; });
    for (auto it = first; it != samples_.end() && it->ran < to; ++it) lags.push_back(it->lag_ms);
  }
  Window window;
  if (lags.empty()) return window;
  window.samples = static_cast<int>(lags.size());
  const auto rank = std::min(lags.size() - 1,
                             static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(lags.size())));
  auto at = lags.begin() + static_cast<std::ptrdiff_t>(rank);
  std::nth_element(lags.begin(), at, lags.end());
  window.quantile_ms = *at;
  window.max_ms = *std::max_element(lags.begin(), lags.end());
  return window;
}

}  // namespace oltsm::api
