#include "clients/load/server_metrics.h"

#include <gtest/gtest.h>

namespace oltsm::load {
namespace {

// Prometheus text as the server writes it: two phases' worth of the frames
// route's histogram, plus series the scrape must ignore.
std::string Text(double ok_fast, double ok_all, double refused_fast, double refused_all) {
  auto series = [](const char* code, const char* le, double n, const char* map = "load",
                   const char* route = "/v1/maps/{map}/frames") {
    return std::string("oltsm_http_request_duration_seconds_bucket{code=\"") + code + "\",map=\"" + map +
           "\",method=\"POST\",route=\"" + route + "\",le=\"" + le + "\"} " + std::to_string(n) + "\n";
  };
  return "# HELP oltsm_http_request_duration_seconds Time\n" + series("2xx", "0.005", ok_fast) +
         series("2xx", "0.02", ok_all) + series("2xx", "+Inf", ok_all) + series("5xx", "0.005", refused_fast) +
         series("5xx", "0.02", refused_all) + series("5xx", "+Inf", refused_all) +
         series("2xx", "+Inf", 999, "other-map") + series("2xx", "+Inf", 999, "load", "/v1/maps/{map}/localize") +
         "oltsm_http_request_duration_seconds_count{code=\"2xx\",map=\"load\"} 12\n";
}

// The delta of two scrapes gives, per status class, the phase's answers and
// the fraction at or under each bucket bound; other maps and routes ignored.
TEST(ServerMetricsTest, DeltaOfTwoScrapesIsThePhase) {
  const LatencyBuckets before = ParseLatencyBuckets(Text(10, 10, 0, 0), "/v1/maps/{map}/frames", "load");
  const LatencyBuckets after = ParseLatencyBuckets(Text(70, 110, 40, 50), "/v1/maps/{map}/frames", "load");
  ASSERT_EQ(after.count("2xx"), 1u);
  ASSERT_EQ(after.at("2xx").size(), 3u);
  EXPECT_DOUBLE_EQ(after.at("2xx").front().first, 0.005);
  const nlohmann::json d = LatencyDelta(before, after);
  EXPECT_DOUBLE_EQ(d["2xx"]["count"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(d["2xx"]["le_ms"]["5"].get<double>(), 0.6);
  EXPECT_DOUBLE_EQ(d["2xx"]["le_ms"]["20"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(d["5xx"]["count"].get<double>(), 50.0);  // none before: the whole count
  EXPECT_DOUBLE_EQ(d["5xx"]["le_ms"]["5"].get<double>(), 0.8);
  EXPECT_FALSE(d.contains("4xx"));
}

// The frame stages are keyed by stage, for the phase's map only; the
// quantile bounds are the least bucket bound holding that share.
TEST(ServerMetricsTest, StagesAreKeyedByStageWithTheirQuantileBounds) {
  auto stage = [](const char* name, const char* le, double n, const char* map = "load") {
    return std::string("oltsm_frame_stage_seconds_bucket{map=\"") + map + "\",stage=\"" + name + "\",le=\"" + le +
           "\"} " + std::to_string(n) + "\n";
  };
  const std::string before = stage("queue", "0.0005", 0) + stage("queue", "0.005", 0) + stage("queue", "+Inf", 0);
  const std::string after = stage("queue", "0.0005", 60) + stage("queue", "0.005", 99) + stage("queue", "+Inf", 100) +
                            stage("sync", "0.0005", 100) + stage("sync", "0.005", 100) + stage("sync", "+Inf", 100) +
                            stage("queue", "+Inf", 5000, "other-map");
  const nlohmann::json d = LatencyDelta(ParseStageBuckets(before, "load"), ParseStageBuckets(after, "load"));
  ASSERT_TRUE(d.contains("queue"));
  ASSERT_TRUE(d.contains("sync"));
  EXPECT_DOUBLE_EQ(d["queue"]["count"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(d["queue"]["p50_le_ms"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(d["queue"]["p99_le_ms"].get<double>(), 5.0);
  EXPECT_DOUBLE_EQ(d["sync"]["p99_le_ms"].get<double>(), 0.5);
  // Past the last finite bound: no bound to name.
  const std::string slow = stage("map", "0.0005", 10) + stage("map", "+Inf", 100);
  const nlohmann::json s = LatencyDelta({}, ParseStageBuckets(slow, "load"));
  EXPECT_TRUE(s["map"]["p50_le_ms"].is_null());
}

// Nothing of the route in the text: nothing to report.
TEST(ServerMetricsTest, NoSeriesGivesAnEmptyDelta) {
  const LatencyBuckets none = ParseLatencyBuckets("# nothing\n", "/v1/maps/{map}/frames", "load");
  EXPECT_TRUE(none.empty());
  EXPECT_TRUE(LatencyDelta(none, none).empty());
}

}  // namespace
}  // namespace oltsm::load
