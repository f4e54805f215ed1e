#include "clients/load/kernel_witness.h"

#include <gtest/gtest.h>

#include <chrono>

namespace oltsm::load {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::microseconds;
using std::chrono::milliseconds;

// Samples every 2 ms: CPU in samples less than 6 ms apart is one burst,
// kept when it holds at least 2 ms; the window runs from the sample before
// its first CPU to its last sample with CPU.
TEST(KernelWitnessTest, SamplesWithCpuCloseTogetherAreOneBurst) {
  BurstGatherer g(milliseconds(6), microseconds(2000));
  const Clock::time_point t0{};
  const auto at = [&](int ms) { return t0 + milliseconds(ms); };
  std::vector<KernelBurst> kept;
  const auto add = [&](int from, int to, double cpu_ms) {
    if (auto b = g.Add(at(from), at(to), static_cast<long long>(cpu_ms * 1e6))) kept.push_back(*b);
  };
  add(0, 2, 0);
  add(2, 4, 1.5);  // a burst begins at 2
  add(4, 6, 0);
  add(6, 8, 1.0);  // 4 ms after its last CPU: the same burst
  add(8, 10, 0);
  add(10, 12, 0);
  add(12, 14, 0);
  add(14, 16, 0);  // 8 ms quiet: it ends, 2.5 ms of CPU in [2, 8]
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].from, at(2));
  EXPECT_EQ(kept[0].to, at(8));
  EXPECT_DOUBLE_EQ(kept[0].cpu_ms, 2.5);
  add(16, 18, 0.5);  // a short one: dropped when it ends
  add(18, 30, 0);
  EXPECT_EQ(kept.size(), 1u);
  add(30, 32, 3.0);  // open at the end: Finish keeps it
  auto last = g.Finish();
  ASSERT_TRUE(last.has_value());
  EXPECT_EQ(last->from, at(30));
  EXPECT_DOUBLE_EQ(last->cpu_ms, 3.0);
  EXPECT_FALSE(g.Finish().has_value());
}

TEST(KernelWitnessTest, ReadsTheCpuFieldOfSchedstat) {
  EXPECT_EQ(SchedstatCpuNs("123456789 42 7\n"), 123456789);
  EXPECT_EQ(SchedstatCpuNs(""), -1);
  EXPECT_EQ(SchedstatCpuNs("x 1 2"), -1);
}

// It watches kernel threads only (children of kthreadd): ksoftirqd runs on
// every Linux machine; this test's own process, named like no kernel
// thread, is never watched, and nothing then runs.
TEST(KernelWitnessTest, WatchesKernelThreadsOnly) {
  KernelWorkWitness kernel({"ksoftirqd"}, milliseconds(2), microseconds(2000));
  EXPECT_TRUE(kernel.running());
  ASSERT_FALSE(kernel.watched().empty());
  EXPECT_EQ(kernel.watched()[0].rfind("ksoftirqd", 0), 0u);
  KernelWorkWitness self({"oltsm_load"}, milliseconds(2), microseconds(2000));
  EXPECT_FALSE(self.running());
  EXPECT_TRUE(self.watched().empty());
  EXPECT_TRUE(self.Between(Clock::now() - std::chrono::hours(1), Clock::now()).empty());
  KernelWorkWitness none({}, milliseconds(2), microseconds(2000));
  EXPECT_FALSE(none.running());
}

}  // namespace
}  // namespace oltsm::load
