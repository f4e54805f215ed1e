#include "api/admission.h"

#include <gtest/gtest.h>

#include <map>

namespace oltsm::api {
namespace {

using Clock = SojournAdmission::Clock;
using std::chrono::microseconds;
using std::chrono::milliseconds;

// A map's commits in time order: frames admitted at `admitted` commit at
// the key time, having waited `disk_ms` of it on the WAL sync, and the
// controller hears of each commit once the clock has passed it.
struct Commits {
  struct Admitted {
    Clock::time_point at;
    double disk_ms = 0.0;
  };
  std::multimap<Clock::time_point, Admitted> due;  // commit → admitted
  void Until(SojournAdmission& a, Clock::time_point now) {
    while (!due.empty() && due.begin()->first <= now) {
      a.Observe(due.begin()->second.at, due.begin()->first, due.begin()->second.disk_ms);
      due.erase(due.begin());
    }
  }
};

// Offers `per_interval` frames per interval for `intervals` intervals; each
// admitted frame commits `sojourn` later, `disk` of it spent on the WAL
// sync. Returns the share refused in the last interval.
double Offer(SojournAdmission& a, Clock::time_point& t, int intervals, int per_interval, Clock::duration sojourn,
             Clock::duration disk = {}) {
  static std::map<const SojournAdmission*, Commits> commits;
  Commits& c = commits[&a];
  int offered = 0, refused = 0;
  for (int i = 0; i < intervals; ++i) {
    offered = refused = 0;
    for (int k = 0; k < per_interval; ++k) {
      t += std::chrono::microseconds(100000) / per_interval;
      c.Until(a, t);
      ++offered;
      if (a.Admit(t)) c.due.emplace(t + sojourn, Commits::Admitted{t, std::chrono::duration<double, std::milli>(disk).count()});
      else ++refused;
    }
  }
  return static_cast<double>(refused) / offered;
}

// Below the target nothing is ever refused.
TEST(SojournAdmissionTest, ShortSojournsAdmitEverything) {
  SojournAdmission a;
  Clock::time_point t{};
  const auto below = microseconds(static_cast<int>(800 * SojournAdmissionOptions{}.target_ms));  // 0.8 × target
  EXPECT_EQ(Offer(a, t, 50, 96, below), 0.0);
  EXPECT_EQ(a.refuse_fraction(), 0.0);
}

// The disk's share of a sojourn is not the load's: 20 ms sojourns of which
// 19.5 ms were the WAL sync (a slow disk at nominal load) refuse nothing;
// the same sojourns with 5 ms of sync (15 ms of queues) are a standing delay.
TEST(SojournAdmissionTest, TheDisksShareIsDiscounted) {
  SojournAdmission slow_disk;
  Clock::time_point t{};
  EXPECT_EQ(Offer(slow_disk, t, 50, 100, milliseconds(20), microseconds(19500)), 0.0);
  EXPECT_EQ(slow_disk.refuse_fraction(), 0.0);
  SojournAdmission queued;
  Clock::time_point u{};
  EXPECT_GT(Offer(queued, u, 10, 100, milliseconds(20), milliseconds(5)), 0.3);
}

// A standing delay above the target raises the refused share interval by
// interval, spread evenly over the offered frames; once commits are fast
// again it falls back to 0.
TEST(SojournAdmissionTest, StandingDelayRefusesAShareAndRecovers) {
  SojournAdmission a;
  Clock::time_point t{};
  const int k = SojournAdmissionOptions{}.enter_after;
  const double first = Offer(a, t, k + 2, 100, milliseconds(20));
  const double later = Offer(a, t, 3, 100, milliseconds(20));
  EXPECT_GT(first, 0.05);
  EXPECT_GT(later, first);
  EXPECT_LE(a.refuse_fraction(), 0.95);
  // Evenly spread: with k = 1 and Δ = 0.5, one slow interval makes p = 0.5,
  // and of the next interval's 40 offers exactly 20 are refused.
  SojournAdmission b(SojournAdmissionOptions{1.0, 100.0, 0.5, 0.95, 20, 1});
  Clock::time_point u{};
  EXPECT_EQ(Offer(b, u, 1, 40, milliseconds(20)), 0.0);
  EXPECT_DOUBLE_EQ(Offer(b, u, 1, 40, milliseconds(20)), 0.5);
  EXPECT_EQ(Offer(a, t, 40, 100, microseconds(500)), 0.0);
  EXPECT_EQ(a.refuse_fraction(), 0.0);
}

// Refusing starts only after k = 5 slow intervals in a row: up to four slow
// intervals between fast ones (a checkpoint, a stall of the machine) refuse
// nothing.
TEST(SojournAdmissionTest, RefusesOnlyAfterSlowIntervalsInARow) {
  const int k = SojournAdmissionOptions{}.enter_after;
  ASSERT_EQ(k, 5);
  SojournAdmission a;
  Clock::time_point t{};
  for (int round = 0; round < 10; ++round) {
    EXPECT_EQ(Offer(a, t, k - 1, 100, milliseconds(20)), 0.0);
    EXPECT_EQ(Offer(a, t, 1, 100, microseconds(500)), 0.0);
  }
  EXPECT_EQ(a.refuse_fraction(), 0.0);
  // k in a row: the interval after the k-th refuses Δ = 0.1 (9 or 10 of
  // 100: the accumulator adds 0.1 in floating point).
  Offer(a, t, k, 100, milliseconds(20));
  EXPECT_NEAR(Offer(a, t, 1, 100, milliseconds(20)), 0.1, 0.011);
}

// slow_run counts the slow intervals in a row up to the last one closed (the
// map sheds its background work from 2, MapRuntime): a fast interval resets it.
TEST(SojournAdmissionTest, SlowRunCountsSlowIntervalsInARow) {
  SojournAdmission a;
  Clock::time_point t{};
  EXPECT_EQ(a.slow_run(), 0);
  Offer(a, t, 3, 100, milliseconds(20));
  // The third interval's commits are still open (they close with the next
  // offer): two closed, both slow.
  EXPECT_EQ(a.slow_run(), 2);
  Offer(a, t, 1, 100, milliseconds(20));
  EXPECT_EQ(a.slow_run(), 3);
  Offer(a, t, 3, 100, microseconds(300));
  EXPECT_EQ(a.slow_run(), 0);
}

// The interval's 75th percentile decides, not its minimum nor its median: a
// third of the commits slow is a standing delay (its median is fast); a
// fifth slow is not. With quantile 0.5 (the rule until the eighteenth
// session) the third slow is not either.
TEST(SojournAdmissionTest, TheQuantileDecides) {
  auto refused = [](double quantile, int slow_of_10) {
    SojournAdmissionOptions o;
    o.quantile = quantile;
    SojournAdmission a(o);
    Commits c;
    Clock::time_point t{};
    for (int i = 0; i < 1000; ++i) {
      t += milliseconds(1);
      c.Until(a, t);
      const Clock::duration sojourn = i % 10 < slow_of_10 ? Clock::duration(milliseconds(20)) : microseconds(500);
      if (a.Admit(t)) c.due.emplace(t + sojourn, Commits::Admitted{t});
    }
    return a.refuse_fraction();
  };
  ASSERT_EQ(SojournAdmissionOptions{}.quantile, 0.75);
  EXPECT_GT(refused(0.75, 6), 0.3);
  EXPECT_GT(refused(0.75, 3), 0.0);
  EXPECT_EQ(refused(0.75, 2), 0.0);
  EXPECT_EQ(refused(0.5, 3), 0.0);
  EXPECT_GT(refused(0.5, 6), 0.3);
}

// Fewer than n_min commits per interval are never refused, however slow:
// overload is a rate, and a trickle of frames is not one.
TEST(SojournAdmissionTest, ATrickleIsNeverRefused) {
  SojournAdmission a;
  Clock::time_point t{};
  EXPECT_EQ(Offer(a, t, 50, 19, milliseconds(80)), 0.0);
  EXPECT_EQ(a.refuse_fraction(), 0.0);
  // 25 per interval is a rate: refused down to about n_min commits.
  Offer(a, t, 10, 25, milliseconds(80));
  EXPECT_GT(a.refuse_fraction(), 0.0);
}

// An idle map (no offers, no commits) decays to admitting everything.
TEST(SojournAdmissionTest, IdleDecaysToAdmitting) {
  SojournAdmission a;
  Clock::time_point t{};
  Offer(a, t, 15, 50, milliseconds(50));
  ASSERT_GT(a.refuse_fraction(), 0.5);
  t += std::chrono::seconds(10);
  EXPECT_EQ(a.RefuseFractionAt(t), 0.0);  // a scrape sees the decay too
  EXPECT_TRUE(a.Admit(t));
  EXPECT_EQ(a.refuse_fraction(), 0.0);
}

}  // namespace
}  // namespace oltsm::api
