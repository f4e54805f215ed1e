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

// A controller with the commits it has yet to hear of.
struct Admission : SojournAdmission {
  using SojournAdmission::SojournAdmission;
  Commits commits;
};

// Offers `per_interval` frames per interval for `intervals` intervals; each
// admitted frame commits `sojourn` later, `disk` of it spent on the WAL
// sync. Returns the share refused in the last interval.
double Offer(Admission& a, Clock::time_point& t, int intervals, int per_interval, Clock::duration sojourn,
             Clock::duration disk = {}) {
  Commits& c = a.commits;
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
  Admission a;
  Clock::time_point t{};
  const auto below = microseconds(static_cast<int>(800 * SojournAdmissionOptions{}.target_ms));  // 0.8 × target
  EXPECT_EQ(Offer(a, t, 50, 96, below), 0.0);
  EXPECT_EQ(a.refuse_fraction(), 0.0);
}

// The disk's share of a sojourn is not the load's: 20 ms sojourns of which
// 19.5 ms were the WAL sync (a slow disk at nominal load) refuse nothing;
// the same sojourns with 5 ms of sync (15 ms of queues) are a standing delay.
TEST(SojournAdmissionTest, TheDisksShareIsDiscounted) {
  Admission slow_disk;
  Clock::time_point t{};
  EXPECT_EQ(Offer(slow_disk, t, 50, 100, milliseconds(20), microseconds(19500)), 0.0);
  EXPECT_EQ(slow_disk.refuse_fraction(), 0.0);
  Admission queued;
  Clock::time_point u{};
  EXPECT_GT(Offer(queued, u, 10, 100, milliseconds(20), milliseconds(5)), 0.3);
}

// A standing delay above the target raises the refused share interval by
// interval, spread evenly over the offered frames; once commits are fast
// again it falls back to 0.
TEST(SojournAdmissionTest, StandingDelayRefusesAShareAndRecovers) {
  Admission a;
  Clock::time_point t{};
  const int k = SojournAdmissionOptions{}.enter_after;
  const double first = Offer(a, t, k + 2, 100, milliseconds(20));
  const double later = Offer(a, t, 3, 100, milliseconds(20));
  EXPECT_GT(first, 0.05);
  EXPECT_GT(later, first);
  EXPECT_LE(a.refuse_fraction(), 0.95);
  // Evenly spread: with k = 1 and Δ = 0.5, one slow interval makes p = 0.5,
  // and of the next interval's 40 offers exactly 20 are refused.
  Admission b(SojournAdmissionOptions{1.0, 100.0, 0.5, 0.95, 20, 1});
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
  Admission a;
  Clock::time_point t{};
  for (int round = 0; round < 10; ++round) {
    EXPECT_EQ(Offer(a, t, k - 1, 100, milliseconds(20)), 0.0);
    EXPECT_EQ(Offer(a, t, 1, 100, microseconds(500)), 0.0);
  }
  EXPECT_EQ(a.refuse_fraction(), 0.0);
  // k in a row: the interval after the k-th refuses max(Δ, δ + (d_q / I)(1 − δ)):
  // the commits the 20 ms jump delayed past the run leave δ = 20 / 500 =
  // 0.04, and draining a 20 ms standing delay in one 100 ms interval takes
  // 0.2 of the rest: 0.232 (23 of 100).
  Offer(a, t, k, 100, milliseconds(20));
  EXPECT_NEAR(Offer(a, t, 1, 100, milliseconds(20)), 0.232, 0.011);
  // A 5 ms standing delay: Δ = 0.1.
  Admission b;
  Clock::time_point u{};
  Offer(b, u, k, 100, milliseconds(5));
  EXPECT_NEAR(Offer(b, u, 1, 100, milliseconds(5)), 0.1, 0.011);
}

// slow_run counts the slow intervals in a row up to the last one closed (the
// map sheds its background work from 2, MapRuntime): a fast interval resets it.
TEST(SojournAdmissionTest, SlowRunCountsSlowIntervalsInARow) {
  Admission a;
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
  Admission a;
  Clock::time_point t{};
  EXPECT_EQ(Offer(a, t, 50, 19, milliseconds(80)), 0.0);
  EXPECT_EQ(a.refuse_fraction(), 0.0);
  // 25 per interval is a rate: refused down to about n_min commits.
  Offer(a, t, 10, 25, milliseconds(80));
  EXPECT_GT(a.refuse_fraction(), 0.0);
}

// A map that serves `capacity_per_s` requests a second, first come first
// served, and whose queue rule refuses a request once `max_queue` of work is
// queued ahead (MapRuntime's --max-queue-delay-ms): offered `per_interval`
// requests per interval for `intervals` intervals. Returns the share the
// controller refused in the last interval; `worst_ms` is the longest sojourn
// of a request admitted in it.
struct ServedMap {
  double capacity_per_s;
  Clock::duration max_queue = milliseconds(40);
  Commits commits;
  Clock::time_point free_at{};  // when the map is done with what it has
  double Offer(SojournAdmission& a, Clock::time_point& t, int intervals, int per_interval, double* worst_ms) {
    const auto each = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / capacity_per_s));
    int offered = 0, refused = 0;
    for (int i = 0; i < intervals; ++i) {
      offered = refused = 0;
      *worst_ms = 0;
      for (int k = 0; k < per_interval; ++k) {
        t += microseconds(100000) / per_interval;
        commits.Until(a, t);
        ++offered;
        if (!a.Admit(t)) {
          ++refused;
          continue;
        }
        if (free_at > t + max_queue) {  // the queue rule's 503: offered, never committed
          a.Overflow(t);
          continue;
        }
        free_at = std::max(free_at, t) + each;
        // its own 1 / capacity of the sojourn is service, not waiting
        commits.due.emplace(free_at, Commits::Admitted{t, 1000.0 / capacity_per_s});
        *worst_ms = std::max(*worst_ms, std::chrono::duration<double, std::milli>(free_at - t).count());
      }
    }
    return static_cast<double>(refused) / offered;
  }
};

// Twice the map's capacity: the unserved share δ is about 0.5 after two slow
// intervals, so refusing starts there and at that share, and the admitted
// requests' sojourn falls back under the queue rule's bound at once. With
// the early entry left out (k = 5 alone, the rule until the twenty-second
// session, which then started at Δ = 0.1) the first five intervals refuse
// nothing and the admitted requests queue to the bound.
TEST(SojournAdmissionTest, TwiceCapacityRefusesTheUnservedShareAfterTwoIntervals) {
  double worst = 0;
  Admission a;
  Clock::time_point t{};
  ServedMap map{1000.0, milliseconds(40), {}, {}};
  EXPECT_EQ(map.Offer(a, t, 2, 200, &worst), 0.0);
  EXPECT_GT(worst, 35.0);  // the queue has filled to its bound
  // δ = 0.5 and a 40 ms standing delay: 0.5 + 0.4 × 0.5 = 0.7.
  const double third = map.Offer(a, t, 1, 200, &worst);
  EXPECT_GT(third, 0.6);
  EXPECT_LT(third, 0.8);
  // Then the CoDel steps: the queue drains while p passes 0.5 and refills
  // while it falls back. Over two seconds about 0.6 is refused (0.5 is the
  // map's capacity), and in no interval is an admitted request's sojourn
  // longer than the queue rule's bound.
  double refused = 0, longest = 0;
  for (int i = 0; i < 20; ++i) {
    refused += map.Offer(a, t, 1, 200, &worst) / 20;
    longest = std::max(longest, worst);
  }
  EXPECT_GT(refused, 0.45);
  EXPECT_LT(refused, 0.75);
  EXPECT_LT(longest, 41.0);
  SojournAdmissionOptions no_deficit;
  no_deficit.enter_deficit = 2.0;  // never
  no_deficit.enter_on_overflow = false;
  Admission b(no_deficit);
  Clock::time_point u{};
  ServedMap same{1000.0, milliseconds(40), {}, {}};
  same.Offer(b, u, 2, 200, &worst);
  EXPECT_EQ(same.Offer(b, u, 1, 200, &worst), 0.0);
  EXPECT_EQ(same.Offer(b, u, 2, 200, &worst), 0.0);  // the fifth interval still admits all
  EXPECT_GT(worst, 35.0);
  EXPECT_GT(same.Offer(b, u, 1, 200, &worst), 0.4);  // then k = 5 enters, at δ
}

// A little past capacity (1.2×) the map serves 83 % of what it is offered,
// so δ stays under 0.25, but its queue fills to the queue rule's bound
// (10 ms here) within the first interval and stays there: every admitted
// request waits for it. The rule's refusals (Overflow) in two slow intervals
// in a row start the refusing there, not after five, and the queue drains.
// Without the overflow entry it stands at its bound for the five intervals.
TEST(SojournAdmissionTest, AnOverflowingQueueEntersAfterTwoIntervals) {
  double worst = 0;
  Admission a;
  Clock::time_point t{};
  ServedMap map{1000.0, milliseconds(10), {}, {}};
  EXPECT_EQ(map.Offer(a, t, 2, 120, &worst), 0.0);
  EXPECT_GT(worst, 9.0);  // at the bound
  // δ ≈ 0.17 and a 10 ms standing delay: about 0.17 + 0.1 × 0.83 = 0.25.
  const double third = map.Offer(a, t, 1, 120, &worst);
  EXPECT_GT(third, 0.15);
  EXPECT_LT(third, 0.4);
  double refused = 0;
  for (int i = 0; i < 3; ++i) refused = map.Offer(a, t, 1, 120, &worst);
  EXPECT_GT(refused, 0.1);
  EXPECT_LT(worst, 5.0);  // drained
  SojournAdmissionOptions no_overflow;
  no_overflow.enter_on_overflow = false;
  Admission b(no_overflow);
  Clock::time_point u{};
  ServedMap same{1000.0, milliseconds(10), {}, {}};
  EXPECT_EQ(same.Offer(b, u, 5, 120, &worst), 0.0);
  EXPECT_GT(worst, 9.0);  // the fifth interval still queues to the bound
  EXPECT_GT(same.Offer(b, u, 1, 120, &worst), 0.15);  // then k = 5 enters
}

// With k_c = 3 (--admission-enter-after-clean 3), a run of slow intervals
// free of stalls (the I/O threads' loop sampled and never lagged 10 ms) is
// taken for load, not a stall: it enters after 3, not 5.
// A stall in every interval, or no samples of the loop at all, leaves k = 5.
TEST(SojournAdmissionTest, SlowIntervalsFreeOfStallsEnterAfterThree) {
  const auto with_lag = [](double lag_ms) {
    SojournAdmissionOptions o;
    o.enter_after_clean = 3;
    o.loop_lag_max_ms = [lag_ms](Clock::time_point, Clock::time_point) { return lag_ms; };
    return o;
  };
  ASSERT_EQ(SojournAdmissionOptions{}.enter_after_clean, 0);  // off by default
  Admission clean(with_lag(1.0));
  Clock::time_point t{};
  EXPECT_EQ(Offer(clean, t, 3, 100, milliseconds(5)), 0.0);
  EXPECT_GT(Offer(clean, t, 1, 100, milliseconds(5)), 0.05);  // after three
  for (const double lag_ms : {25.0, -1.0}) {  // a stall each time; no samples
    Admission stalled(with_lag(lag_ms));
    Clock::time_point u{};
    EXPECT_EQ(Offer(stalled, u, 5, 100, milliseconds(5)), 0.0) << lag_ms;
    EXPECT_GT(Offer(stalled, u, 1, 100, milliseconds(5)), 0.05) << lag_ms;  // k = 5
  }
  // One stall resets the run: the third of five slow intervals stalled (the
  // intervals start 1 ms after the clock's zero, where the first offer is), so
  // the five refuse nothing, and only k = 5 enters after them.
  SojournAdmissionOptions o = with_lag(1.0);
  o.loop_lag_max_ms = [](Clock::time_point from, Clock::time_point) {
    return from >= Clock::time_point{} + milliseconds(201) && from < Clock::time_point{} + milliseconds(301) ? 30.0 : 1.0;
  };
  Admission mixed(o);
  Clock::time_point v{};
  EXPECT_EQ(Offer(mixed, v, 5, 100, milliseconds(5)), 0.0);
  EXPECT_GT(Offer(mixed, v, 1, 100, milliseconds(5)), 0.05);  // then k = 5 in a row
}

// At nominal load a sojourn that jumps (a stall, a checkpoint: 40 ms for
// three intervals, the commits it delays closing a fourth) leaves δ = 0.2
// over two intervals, below 0.25: nothing is refused before k = 5 slow
// intervals, as without δ. A jump of 60 ms (δ = 0.3) is taken for a rate past
// capacity: that is the bound the threshold sets.
TEST(SojournAdmissionTest, ALatencyJumpAtNominalLoadIsNotADeficit) {
  Admission a;
  Clock::time_point t{};
  for (int round = 0; round < 10; ++round) {
    EXPECT_EQ(Offer(a, t, 3, 100, milliseconds(40)), 0.0);
    EXPECT_EQ(Offer(a, t, 2, 100, microseconds(500)), 0.0);
  }
  EXPECT_EQ(a.refuse_fraction(), 0.0);
  Offer(a, t, 2, 100, milliseconds(60));
  EXPECT_GT(Offer(a, t, 1, 100, milliseconds(60)), 0.25);
}

// An idle map (no offers, no commits) decays to admitting everything.
TEST(SojournAdmissionTest, IdleDecaysToAdmitting) {
  Admission a;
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
