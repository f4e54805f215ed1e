#pragma once
// The server's own view of a phase: its request-latency histogram
// (`oltsm_http_request_duration_seconds` on GET /metrics, from a routed
// request's arrival at the handler to its answer) for the frames route,
// scraped before and after the phase. The client measures from the
// scheduled send and sees answers in request order per connection; the
// server's histogram says how fast each answer — a refusal above all — was
// decided once its request was read.

#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/status.h"

namespace oltsm::load {

// Cumulative bucket counts by status class (label `code`: "2xx", "4xx", "5xx"): (upper
// bound in seconds, count ≤ bound), ascending, +Inf last.
using LatencyBuckets = std::map<std::string, std::vector<std::pair<double, double>>>;

// GET /metrics from host:port (blocking, 5 s timeout); the body.
[[nodiscard]] core::Result<std::string> FetchMetrics(const std::string& host, const std::string& port);

// The histogram series of route `route` and map `map` in Prometheus text.
LatencyBuckets ParseLatencyBuckets(const std::string& text, const std::string& route, const std::string& map);

// The server's `oltsm_frame_stage_seconds` of map `map`, keyed by stage
// ("queue", "map", "write", "sync", "ack": where committed requests of
// frames spent their time, api/map_runtime.h FrameStages).
LatencyBuckets ParseStageBuckets(const std::string& text, const std::string& map);

// after − before, per key (status class, or stage): {"count", "le_ms": {"0.5":
// fraction of the phase's answers at or under 0.5 ms, "1": ..., ...},
// "p50_le_ms", "p99_le_ms": the least bucket bound holding that share (null
// past the last finite bound)}.
nlohmann::json LatencyDelta(const LatencyBuckets& before, const LatencyBuckets& after);

}  // namespace oltsm::load
