#include "clients/load/schedule.h"

#include <algorithm>

namespace oltsm::load {

std::chrono::steady_clock::duration FirstSendOffset(std::size_t k, std::size_t n,
                                                    std::chrono::steady_clock::duration period) {
  const auto robots = static_cast<long>(std::max<std::size_t>(n, 1));
  return period * static_cast<long>(k) / robots + period * static_cast<long>(k % kStaggerPeriods);
}

}  // namespace oltsm::load
