#include "clients/load/recorder.h"

#include <gtest/gtest.h>

#include <chrono>
#include <sstream>

namespace oltsm::load {
namespace {

// A refusal's latency splits at the hand-over to the socket: the part before
// is the client's own lag, the part after the server's (and the network's,
// and an earlier answer's on the same connection when it was sent behind one).
TEST(RecorderTest, LatencySplitsAtTheHandOver) {
  Recorder r;
  const auto t0 = std::chrono::steady_clock::now();
  r.Start(t0);
  // 100 refusals 9 ms after their schedule, of which the client sent each 8 ms late.
  for (int i = 0; i < 100; ++i) r.Record(503, 9000, true, t0, Sent{1000, false});
  // One answered 30 ms after its hand-over: it left behind an admitted frame.
  r.Record(503, 31000, true, t0, Sent{30000, true});
  r.Record(200, 4000, false, t0, Sent{3500, false});
  r.Record(0, 50000, false, t0);  // no answer: nothing to split

  const nlohmann::json s = r.Summary();
  const nlohmann::json& refused = s["by_status"]["503"];
  EXPECT_EQ(refused["count"], 101);
  EXPECT_DOUBLE_EQ(refused["p50_ms"].get<double>(), 9.0);
  EXPECT_DOUBLE_EQ(refused["from_send"]["p50_ms"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(refused["from_send"]["max_ms"].get<double>(), 30.0);
  EXPECT_EQ(refused["from_send_alone"]["count"], 100);
  EXPECT_DOUBLE_EQ(refused["from_send_alone"]["max_ms"].get<double>(), 1.0);
  EXPECT_EQ(refused["sent_behind"], 1);
  EXPECT_DOUBLE_EQ(s["by_status"]["200"]["from_send"]["p99_ms"].get<double>(), 3.5);
  EXPECT_FALSE(s["by_status"]["no_answer"].contains("from_send"));
}

// The per-second series gives the refusals' latencies of each second of
// scheduled send, apart from the 200s, so the onset of shedding shows when
// it was; the span file holds every answer as it came.
TEST(RecorderTest, RefusalsAreSeriedBySecondAndEveryAnswerIsASpan) {
  Recorder r;
  const auto t0 = std::chrono::steady_clock::now();
  r.Start(t0);
  r.Record(200, 4000, false, t0 + std::chrono::milliseconds(100), Sent{3000, false});
  r.Record(503, 12000, true, t0 + std::chrono::milliseconds(1200), Sent{11000, true});
  r.Record(429, 2000, true, t0 + std::chrono::milliseconds(1500), Sent{1500, false});
  r.Record(0, 50000, false, t0 + std::chrono::milliseconds(1700));  // no answer: not a refusal

  const nlohmann::json s = r.Summary();
  const nlohmann::json& seconds = s["per_second"];
  ASSERT_EQ(seconds.size(), 2u);
  EXPECT_FALSE(seconds[0].contains("refused"));
  EXPECT_EQ(seconds[1]["refused"]["count"], 2);
  EXPECT_DOUBLE_EQ(seconds[1]["refused"]["max_ms"].get<double>(), 12.0);
  EXPECT_DOUBLE_EQ(seconds[1]["refused"]["p50_ms"].get<double>(), 2.0);
  EXPECT_EQ(seconds[1]["other"], 3);

  std::ostringstream out;
  r.WriteSpans(out, 7);
  EXPECT_EQ(out.str(),
            "7,100.000,200,4.000,3.000,0\n"
            "7,1200.000,503,12.000,11.000,1\n"
            "7,1500.000,429,2.000,1.500,0\n"
            "7,1700.000,0,50.000,,0\n");
}

// The machine's CPU from /proc/stat: readable, and a third of a second
// spent spinning on this thread shows in its task time (at least, as other
// tasks may run beside) and in this process's own.
TEST(RecorderTest, TheMachinesTaskTimeCountsThisProcess) {
  const MachineCpu before = ReadMachineCpu();
  const double self_before = ProcessCpuSeconds("self");
  ASSERT_GE(before.task_s, 0.0);
  ASSERT_GE(before.irq_s, 0.0);
  ASSERT_GE(before.steal_s, 0.0);
  volatile std::uint64_t sink = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(300);
  while (std::chrono::steady_clock::now() < end) {
    for (int k = 0; k < 1000; ++k) sink = sink + static_cast<std::uint64_t>(k);
  }
  const MachineCpu after = ReadMachineCpu();
  const double self = ProcessCpuSeconds("self") - self_before;
  EXPECT_GE(self, 0.1);
  EXPECT_GE(after.task_s - before.task_s, self - 0.05);  // a tick each end
  EXPECT_GE(after.irq_s, before.irq_s);
  EXPECT_GE(after.steal_s, before.steal_s);
}

}  // namespace
}  // namespace oltsm::load
