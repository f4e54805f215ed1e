#include "clients/load/stall_witness.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "clients/load/recorder.h"

namespace oltsm::load {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// The whole process stopped for 80 ms, as a VM is when its host deschedules
// it: the witness wakes that late and records one window covering the stop.
TEST(StallWitnessTest, AStoppedProcessIsAStall) {
  const StallWitness witness(std::chrono::microseconds(2000), std::chrono::microseconds(10000));
  ASSERT_TRUE(witness.running());
  std::this_thread::sleep_for(milliseconds(20));
  const Clock::time_point before = Clock::now();
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // Only async-signal-safe calls here.
    kill(getppid(), SIGSTOP);
    usleep(80000);
    kill(getppid(), SIGCONT);
    _exit(0);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  std::this_thread::sleep_for(milliseconds(20));
  const Clock::time_point after = Clock::now();
  const std::vector<StallWindow> windows = witness.Between(before, after);
  ASSERT_FALSE(windows.empty());
  Clock::duration longest{};
  for (const StallWindow& w : windows) longest = std::max(longest, w.to - w.from);
  EXPECT_GE(longest, milliseconds(60));
  EXPECT_LE(longest, milliseconds(1000));
  // Nothing of it lies before the stop began.
  EXPECT_TRUE(witness.Between(before - milliseconds(1000), before - milliseconds(500)).empty());
}

// One witness per CPU the process may use, each on its own CPU.
TEST(StallWitnessTest, OneWitnessPerCpu) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  ASSERT_EQ(sched_getaffinity(0, sizeof allowed, &allowed), 0);
  const StallWitness witness(std::chrono::microseconds(2000), std::chrono::microseconds(10000));
  EXPECT_EQ(witness.cpus(), static_cast<std::size_t>(CPU_COUNT(&allowed)));
}

// Windows of two CPUs that overlap count once, as their union.
TEST(StallWitnessTest, MergeTakesTheUnion) {
  const Clock::time_point t0 = Clock::now();
  const std::vector<StallWindow> merged = MergeStalls({{t0 + milliseconds(50), t0 + milliseconds(60), 1},
                                                       {t0 + milliseconds(10), t0 + milliseconds(20), 0},
                                                       {t0 + milliseconds(15), t0 + milliseconds(30), 1}});
  ASSERT_EQ(merged.size(), 2u);
  EXPECT_EQ(merged[0].from, t0 + milliseconds(10));
  EXPECT_EQ(merged[0].to, t0 + milliseconds(30));
  EXPECT_EQ(merged[0].cpu, -1);
  EXPECT_EQ(merged[1].from, t0 + milliseconds(50));
  EXPECT_EQ(merged[1].cpu, 1);
  EXPECT_FALSE(OverlapsStall(merged, t0 + milliseconds(31), t0 + milliseconds(49)));
  EXPECT_TRUE(OverlapsStall(merged, t0 + milliseconds(25), t0 + milliseconds(26)));
}

TEST(StallWitnessTest, AZeroThresholdStartsNothing) {
  const StallWitness witness(std::chrono::microseconds(2000), std::chrono::microseconds(0));
  EXPECT_FALSE(witness.running());
  EXPECT_FALSE(witness.real_time());
}

TEST(StallWitnessTest, OverlapIsInclusiveAtBothEnds) {
  const Clock::time_point t0 = Clock::now();
  const std::vector<StallWindow> w = {{t0 + milliseconds(10), t0 + milliseconds(20)},
                                      {t0 + milliseconds(50), t0 + milliseconds(60)}};
  EXPECT_FALSE(OverlapsStall(w, t0, t0 + milliseconds(9)));
  EXPECT_TRUE(OverlapsStall(w, t0, t0 + milliseconds(10)));
  EXPECT_TRUE(OverlapsStall(w, t0 + milliseconds(12), t0 + milliseconds(13)));  // inside
  EXPECT_TRUE(OverlapsStall(w, t0, t0 + milliseconds(100)));                   // around
  EXPECT_TRUE(OverlapsStall(w, t0 + milliseconds(20), t0 + milliseconds(30)));
  EXPECT_FALSE(OverlapsStall(w, t0 + milliseconds(21), t0 + milliseconds(49)));  // between
  EXPECT_TRUE(OverlapsStall(w, t0 + milliseconds(55), t0 + milliseconds(70)));
  EXPECT_FALSE(OverlapsStall(w, t0 + milliseconds(61), t0 + milliseconds(70)));
  EXPECT_FALSE(OverlapsStall({}, t0, t0 + milliseconds(100)));
}

// A request in flight while the machine stood still is split off; one that
// was sent after the stall and answered late still counts (its lateness may
// be the backlog the stall left, which the service must work off).
TEST(StallWitnessTest, TheRecorderSplitsOffRequestsInFlightDuringAStall) {
  Recorder r;
  const Clock::time_point t0 = Clock::now();
  r.Start(t0);
  for (int i = 0; i < 98; ++i) r.Record(200, 2000, false, t0 + milliseconds(i));  // 2 ms each
  r.Record(200, 90000, false, t0 + milliseconds(200));  // in flight across the stall
  r.Record(200, 30000, false, t0 + milliseconds(301));  // after it: counted
  r.Record(429, 80000, true, t0 + milliseconds(210));
  // Two CPUs' windows, overlapping, out of order.
  const std::vector<StallWindow> stalls = {{t0 + milliseconds(240), t0 + milliseconds(285), 1},
                                           {t0 + milliseconds(205), t0 + milliseconds(250), 0}};

  const nlohmann::json plain = r.Summary();
  EXPECT_FALSE(plain["by_status"]["200"].contains("clear_of_stalls"));
  EXPECT_DOUBLE_EQ(plain["by_status"]["200"]["max_ms"].get<double>(), 90.0);

  const nlohmann::json s = r.Summary(&stalls);
  const nlohmann::json& ok = s["by_status"]["200"];
  EXPECT_EQ(ok["count"], 100);
  EXPECT_EQ(ok["touched_by_stalls"], 1);
  EXPECT_EQ(ok["clear_of_stalls"]["count"], 99);
  EXPECT_DOUBLE_EQ(ok["clear_of_stalls"]["max_ms"].get<double>(), 30.0);
  EXPECT_DOUBLE_EQ(ok["clear_of_stalls"]["p50_ms"].get<double>(), 2.0);
  EXPECT_EQ(s["by_status"]["429"]["touched_by_stalls"], 1);
  EXPECT_EQ(s["by_status"]["429"]["clear_of_stalls"]["count"], 0);
}

}  // namespace
}  // namespace oltsm::load
