#pragma once
// A load run (docs/LOAD.md): one connection per simulated robot, phases of
// a fixed per-robot rate, each reported on its own; optionally one more
// connection sending localization requests at a fixed rate during every
// phase (localization latency while ingest runs).

#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "clients/load/connection.h"
#include "clients/load/workload.h"
#include "core/status.h"

namespace oltsm::load {

struct Phase {
  double rate_per_robot = 10;  // frames/s of each robot
  double duration_s = 5;
};

struct RunOptions {
  std::string host = "127.0.0.1";
  std::string port = "8080";
  std::string map = "load";
  Transport transport = Transport::kHttp;
  std::string token_prefix;   // robot k's bearer token = token_prefix + k; empty = none
  std::string ws_slow_down = "in_order";  // the robot stream's slow_down parameter (in_order | immediate)
  std::vector<Phase> phases;
  double drain_s = 10;        // after a phase's last send, how long its answers may take
  double gap_s = 1;           // pause between phases
  std::string server_pid;     // for CPU and RSS; empty = not reported
  double localize_rate = 0;   // localization requests/s during each phase; 0 = none
  std::string localize_token;
  // The host-stall witness (stall_witness.h): a wake-up this much late is a
  // stall window; 0 = no witness.
  double stall_threshold_ms = 10;
  double stall_period_ms = 2;
  // The kernel-work witness (kernel_witness.h): kernel threads whose names
  // begin with one of these are sampled every stall_period_ms, and a burst
  // of at least kernel_burst_ms of their CPU is a window; empty = none.
  std::vector<std::string> kernel_threads = {"kdamond", "kswapd", "kcompactd"};
  double kernel_burst_ms = 2;
  // Every robot frame's answer, one CSV line each (Recorder::WriteSpans),
  // appended phase by phase after a header; empty = none.
  std::string spans_path;
};

// Runs the phases; returns one report per phase (see docs/LOAD.md for the
// fields). `robots` are the robots' bodies (BuildRobotWork), `localize` the
// localization bodies (may be empty when localize_rate is 0). A connection
// that cannot be opened counts in the phase's connect_errors and its
// requests as unanswered. InvalidArgument without phases or robots.
[[nodiscard]] core::Result<nlohmann::json> Run(const RunOptions& options, std::vector<RobotWork> robots,
                                               std::vector<std::string> localize);

}  // namespace oltsm::load
