#include "clients/load/recorder.h"

#include <gtest/gtest.h>

#include <chrono>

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

}  // namespace
}  // namespace oltsm::load
