// The event-loop lag recorder (api/loop_lag.h): what a window of samples
// reports. The probe that feeds it in the server is checked on the real
// binary (tests/integration/exchange_check.py: /metrics).
#include "api/loop_lag.h"

#include <gtest/gtest.h>

namespace oltsm::api {
namespace {

using Clock = LoopLag::Clock;
using std::chrono::microseconds;
using std::chrono::milliseconds;

TEST(LoopLagTest, AWindowReportsItsSamplesQuantileAndMaximum) {
  LoopLag lag;
  const Clock::time_point t0{};
  // 100 samples 1 ms apart, late by 0.01 × k ms, and one 40 ms stall.
  for (int k = 0; k < 100; ++k) {
    const Clock::time_point due = t0 + milliseconds(k);
    lag.Record(due, due + microseconds(10 * k));
  }
  lag.Record(t0 + milliseconds(100), t0 + milliseconds(140));
  const LoopLag::Window all = lag.Between(t0, t0 + milliseconds(200), 0.75);
  EXPECT_EQ(all.samples, 101);
  EXPECT_NEAR(all.quantile_ms, 0.75, 1e-3);  // a stall moves the maximum, not the quantile
  EXPECT_NEAR(all.max_ms, 40.0, 1e-3);
  // [from, to) by when the handler ran: samples 10..19 ran at 10.1..19.19 ms.
  const LoopLag::Window some = lag.Between(t0 + milliseconds(10), t0 + milliseconds(20), 1.0);
  EXPECT_EQ(some.samples, 10);
  EXPECT_NEAR(some.max_ms, 0.19, 1e-3);
  const LoopLag::Window none = lag.Between(t0 + milliseconds(300), t0 + milliseconds(400), 0.75);
  EXPECT_EQ(none.samples, 0);
  EXPECT_EQ(none.quantile_ms, 0.0);
  EXPECT_EQ(none.max_ms, 0.0);
}

TEST(LoopLagTest, AHandlerEarlyByTheClockCountsZeroAndOnlyTheNewestAreKept) {
  LoopLag lag;
  const Clock::time_point t0{};
  lag.Record(t0 + milliseconds(5), t0 + milliseconds(4));
  EXPECT_EQ(lag.Between(t0, t0 + milliseconds(10), 1.0).max_ms, 0.0);
  for (std::size_t k = 0; k < LoopLag::kKeep + 10; ++k) {
    const Clock::time_point due = t0 + milliseconds(10 + static_cast<int>(k));
    lag.Record(due, due + microseconds(100));
  }
  EXPECT_EQ(lag.Between(t0, t0 + std::chrono::hours(1), 0.5).samples, static_cast<int>(LoopLag::kKeep));
}

// Each I/O thread's probe records its own samples: one that ran earlier may
// be recorded after one that ran later, and windows still see it by when it ran.
TEST(LoopLagTest, SamplesRecordedOutOfOrderAreKeptInTheOrderTheyRan) {
  LoopLag lag;
  const Clock::time_point t0{};
  for (int k = 0; k < 10; ++k) lag.Record(t0 + milliseconds(10 * k), t0 + milliseconds(10 * k));
  lag.Record(t0 + milliseconds(25), t0 + milliseconds(45));  // ran at 45 ms, 20 ms late
  lag.Record(t0 + milliseconds(12), t0 + milliseconds(15));  // ran at 15 ms, recorded after it
  const LoopLag::Window early = lag.Between(t0 + milliseconds(11), t0 + milliseconds(19), 1.0);
  EXPECT_EQ(early.samples, 1);
  EXPECT_NEAR(early.max_ms, 3.0, 1e-3);
  const LoopLag::Window middle = lag.Between(t0 + milliseconds(40), t0 + milliseconds(50), 1.0);
  EXPECT_EQ(middle.samples, 2);  // 40 ms and the late one at 45
  EXPECT_NEAR(middle.max_ms, 20.0, 1e-3);
  EXPECT_EQ(lag.Between(t0, t0 + milliseconds(100), 0.5).samples, 12);
}

}  // namespace
}  // namespace oltsm::api
