#include "clients/load/schedule.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "api/auth.h"

namespace oltsm::load {
namespace {

using Duration = std::chrono::steady_clock::duration;
using Offset = std::function<Duration(std::size_t k, std::size_t n, Duration period)>;

constexpr std::size_t kRobots = 32;
constexpr double kLimit = 30;  // frames/s per token, burst 30 (tests/bench/bench_load.sh)

double Seconds(Duration d) { return std::chrono::duration<double>(d).count(); }

// Sends every robot's frames at `rate` through the server's own token
// buckets (one token per robot) in time order, from the offsets `offset`
// gives; returns, per send period after the first `settle_s`, how many of
// the frames sent in it were admitted.
std::vector<int> AdmittedPerPeriod(double rate, const Offset& offset, double duration_s = 10, double settle_s = 3) {
  std::string tokens = "{\"tokens\": [";
  for (std::size_t k = 0; k < kRobots; ++k) {
    if (k > 0) tokens += ",";
    tokens += "{\"token\": \"schedule-test-token-" + std::to_string(k) + "\", \"role\": \"robot\", \"robot_id\": \"r" +
              std::to_string(k) + "\", \"rate_per_s\": 30, \"burst\": 30}";
  }
  tokens += "]}";
  auto auth = api::Authenticator::FromJson(tokens);
  EXPECT_TRUE(auth.ok());
  std::vector<api::Principal> principals;
  for (std::size_t k = 0; k < kRobots; ++k) {
    auto p = (*auth)->Authenticate("Bearer schedule-test-token-" + std::to_string(k));
    EXPECT_TRUE(p.ok());
    principals.push_back(*p);
  }
  const Duration period = std::chrono::duration_cast<Duration>(std::chrono::duration<double>(1.0 / rate));
  const auto frames = static_cast<std::size_t>(rate * duration_s);
  std::vector<std::tuple<double, std::size_t>> sends;  // (time s, robot)
  for (std::size_t k = 0; k < kRobots; ++k) {
    for (std::size_t i = 0; i < frames; ++i) sends.emplace_back(Seconds(offset(k, kRobots, period) + i * period), k);
  }
  std::sort(sends.begin(), sends.end());
  std::map<long, int> admitted;
  const double t_period = Seconds(period);
  for (const auto& [t, k] : sends) {
    const bool ok = (*auth)->Admit(principals[k], t).ok();
    if (t < settle_s || t > duration_s) continue;
    // Binned by period, from half a robot slot before it (clear of rounding).
    admitted[static_cast<long>(t / t_period + 0.5 / kRobots)] += ok ? 1 : 0;
  }
  std::vector<int> counts;
  for (const auto& [_, n] : admitted) counts.push_back(n);
  // The first and last periods are cut by the window.
  return std::vector<int>(counts.begin() + 1, counts.end() - 1);
}

// Sends spread over one period only: after the buckets drain, every robot is
// admitted in the same periods (the bursts FirstSendOffset exists to avoid).
Duration OnePeriodOnly(std::size_t k, std::size_t n, Duration period) {
  return period * static_cast<long>(k) / static_cast<long>(n);
}

TEST(ScheduleTest, SendsAreSpreadEvenlyOverOnePeriod) {
  const Duration period = std::chrono::microseconds(33'333);
  std::set<long> phases;
  for (std::size_t k = 0; k < kRobots; ++k) {
    const Duration off = FirstSendOffset(k, kRobots, period);
    EXPECT_LT(off, period * static_cast<long>(kStaggerPeriods));
    phases.insert(std::chrono::duration_cast<std::chrono::microseconds>(off % period).count());
  }
  ASSERT_EQ(phases.size(), kRobots);  // no two robots send at the same instant of a period
  const long gap = std::chrono::duration_cast<std::chrono::microseconds>(period).count() / static_cast<long>(kRobots);
  long previous = -gap;
  for (long p : phases) {
    EXPECT_NEAR(p - previous, gap, 1);
    previous = p;
  }
}

TEST(ScheduleTest, TokenLimitAtHalfTheRateAdmitsEveryPeriodAlike) {
  // 2x: half of each period's 32 sends admitted, not 32 and 0 in turn.
  for (int n : AdmittedPerPeriod(2 * kLimit, FirstSendOffset)) {
    EXPECT_GE(n, 14);
    EXPECT_LE(n, 18);
  }
  const std::vector<int> lockstep = AdmittedPerPeriod(2 * kLimit, OnePeriodOnly);
  EXPECT_GE(*std::max_element(lockstep.begin(), lockstep.end()), 30);
  EXPECT_LE(*std::min_element(lockstep.begin(), lockstep.end()), 2);
}

TEST(ScheduleTest, TokenLimitAtAQuarterOfTheRateAdmitsEveryPeriodAlike) {
  for (int n : AdmittedPerPeriod(4 * kLimit, FirstSendOffset)) {
    EXPECT_GE(n, 6);
    EXPECT_LE(n, 10);
  }
  const std::vector<int> lockstep = AdmittedPerPeriod(4 * kLimit, OnePeriodOnly);
  EXPECT_GE(*std::max_element(lockstep.begin(), lockstep.end()), 30);
}

TEST(ScheduleTest, AtTheLimitEveryFrameIsAdmitted) {
  for (int n : AdmittedPerPeriod(kLimit, FirstSendOffset)) EXPECT_EQ(n, static_cast<int>(kRobots));
}

}  // namespace
}  // namespace oltsm::load
