// A share of a core as a token bucket of CPU time (api/cpu_budget.h): work
// charged its mean cost when accepted, settled with what it cost, the bucket
// refilled at the share over wall time.

#include "api/cpu_budget.h"

#include <gtest/gtest.h>

namespace oltsm::api {
namespace {

using namespace std::chrono_literals;
using Clock = CpuBudget::Clock;

TEST(CpuBudgetTest, ChargesTheMeanCostAndRefillsAtTheShare) {
  CpuBudget b(0.1, 20.0, 3.0);
  const Clock::time_point t0{};
  b.Reset(t0);
  int accepted = 0;
  while (b.Available(t0)) {
    EXPECT_DOUBLE_EQ(b.Charge(t0), 3.0);
    ++accepted;
  }
  EXPECT_EQ(accepted, 7);  // 20 ms of burst: the seventh check takes it to −1
  EXPECT_DOUBLE_EQ(b.tokens_ms(), -1.0);
  EXPECT_FALSE(b.Available(t0 + 10ms));  // 0.1 · 10 ms: back to 0, not over
  EXPECT_TRUE(b.Available(t0 + 11ms));
  // Refilled no further than the burst.
  EXPECT_TRUE(b.Available(t0 + 10s));
  EXPECT_DOUBLE_EQ(b.tokens_ms(), 20.0);
}

TEST(CpuBudgetTest, SettlingReturnsWhatWorkDidNotCostAndTakesWhatItCostMore) {
  CpuBudget b(0.5, 20.0, 4.0);
  const Clock::time_point t0{};
  b.Reset(t0);
  const double charged = b.Charge(t0);
  EXPECT_DOUBLE_EQ(b.tokens_ms(), 16.0);
  b.Settle(charged, 1.0);  // cost 1 of the 4 charged
  EXPECT_DOUBLE_EQ(b.tokens_ms(), 19.0);
  EXPECT_DOUBLE_EQ(b.mean_cost_ms(), 4.0 + (1.0 - 4.0) / 8.0);
  const double second = b.Charge(t0);
  b.Settle(second, 30.0);  // a long check puts the bucket in debt
  EXPECT_LT(b.tokens_ms(), 0.0);
  EXPECT_FALSE(b.Available(t0));
  // Work charged nothing (accepted before the budget applied) moves only the mean.
  const double tokens = b.tokens_ms(), mean = b.mean_cost_ms();
  b.Settle(0.0, 8.0);
  EXPECT_DOUBLE_EQ(b.tokens_ms(), tokens);
  EXPECT_DOUBLE_EQ(b.mean_cost_ms(), mean + (8.0 - mean) / 8.0);
  // A charge for work never run comes back whole.
  b.Reset(t0);
  const double dropped = b.Charge(t0);
  b.Refund(dropped);
  EXPECT_DOUBLE_EQ(b.tokens_ms(), 20.0);
}

TEST(CpuBudgetTest, ANoShareWithoutBurstTakesNothingAndTheShareIsClamped) {
  CpuBudget none(0.0, 0.0, 3.0);
  none.Reset(Clock::time_point{});
  EXPECT_FALSE(none.Available(Clock::time_point{} + 1h));
  CpuBudget over(7.0, 10.0, 3.0);
  EXPECT_DOUBLE_EQ(over.share(), 1.0);
  CpuBudget under(-1.0, 10.0, 3.0);
  EXPECT_DOUBLE_EQ(under.share(), 0.0);
}

}  // namespace
}  // namespace oltsm::api
