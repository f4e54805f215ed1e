#pragma once
// When each simulated robot sends (docs/LOAD.md "Schedule"): robot k of n
// sends frame i of a phase at  t0 + FirstSendOffset(k, n, T) + i·T,  T = 1/rate.

#include <chrono>
#include <cstddef>

namespace oltsm::load {

// Robot k's first send is k mod this many periods late.
inline constexpr std::size_t kStaggerPeriods = 4;

// offset(k) = (k / n) · T + (k mod 4) · T
//
// The first term spreads the n robots' sends evenly over one period, so they
// never leave in bursts. The second breaks a lockstep that the first alone
// leaves under per-robot token limits: robots that start together with full
// buckets drain them after the same number of frames, so a limit at 1/2 (or
// 1/4) of the send rate would admit every robot's frame in the same period
// and refuse every robot's in the next — the admitted frames would arrive in
// bursts at twice (four times) the allowed rate with only refusals between.
// Whole periods move a robot's admitted frames to another period without
// changing where in a period its sends fall.
std::chrono::steady_clock::duration FirstSendOffset(std::size_t k, std::size_t n,
                                                    std::chrono::steady_clock::duration period);

}  // namespace oltsm::load
