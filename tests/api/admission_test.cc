#include "api/admission.h"

#include <gtest/gtest.h>

namespace oltsm::api {
namespace {

using Clock = SojournAdmission::Clock;
using std::chrono::milliseconds;

// Offers `per_interval` batches per interval for `intervals` intervals; each
// admitted batch commits `sojourn` later. Returns the share refused in the
// last interval.
double Offer(SojournAdmission& a, Clock::time_point& t, int intervals, int per_interval, milliseconds sojourn) {
  int offered = 0, refused = 0;
  for (int i = 0; i < intervals; ++i) {
    offered = refused = 0;
    for (int k = 0; k < per_interval; ++k) {
      t += milliseconds(100) / per_interval;
      ++offered;
      if (a.Admit(t)) a.Observe(t, t + sojourn);
      else ++refused;
    }
  }
  return static_cast<double>(refused) / offered;
}

// Below the target nothing is ever refused.
TEST(SojournAdmissionTest, ShortSojournsAdmitEverything) {
  SojournAdmission a;
  Clock::time_point t{};
  EXPECT_EQ(Offer(a, t, 50, 96, milliseconds(3)), 0.0);
  EXPECT_EQ(a.refuse_fraction(), 0.0);
}

// A standing delay above the target raises the refused share interval by
// interval, spread evenly over the offered batches; once commits are fast
// again it falls back to 0.
TEST(SojournAdmissionTest, StandingDelayRefusesAShareAndRecovers) {
  SojournAdmission a;
  Clock::time_point t{};
  const double after3 = Offer(a, t, 3, 100, milliseconds(20));
  const double after6 = Offer(a, t, 3, 100, milliseconds(20));
  EXPECT_GT(after3, 0.05);
  EXPECT_GT(after6, after3);
  EXPECT_LE(a.refuse_fraction(), 0.95);
  // Evenly spread: after one slow interval with Δ = 0.5, p = 0.5, and of
  // the next interval's 10 offers exactly 5 are refused.
  SojournAdmission b(SojournAdmissionOptions{5.0, 100.0, 0.5, 0.95});
  Clock::time_point u{};
  EXPECT_EQ(Offer(b, u, 1, 10, milliseconds(20)), 0.0);
  EXPECT_DOUBLE_EQ(Offer(b, u, 1, 10, milliseconds(20)), 0.5);
  EXPECT_EQ(Offer(a, t, 40, 100, milliseconds(1)), 0.0);
  EXPECT_EQ(a.refuse_fraction(), 0.0);
}

// An idle map (no offers, no commits) decays to admitting everything.
TEST(SojournAdmissionTest, IdleDecaysToAdmitting) {
  SojournAdmission a;
  Clock::time_point t{};
  Offer(a, t, 10, 50, milliseconds(50));
  ASSERT_GT(a.refuse_fraction(), 0.5);
  t += std::chrono::seconds(10);
  EXPECT_TRUE(a.Admit(t));
  EXPECT_EQ(a.refuse_fraction(), 0.0);
}

}  // namespace
}  // namespace oltsm::api
