// oltsm-load: the paced open-loop load client (docs/LOAD.md).
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include "clients/load/load_run.h"
#include "clients/load/workload.h"

namespace {

// "http://HOST:PORT" (or HOST:PORT) → host, port.
bool ParseUrl(std::string url, std::string* host, std::string* port) {
  if (url.rfind("http://", 0) == 0) url = url.substr(7);
  while (!url.empty() && url.back() == '/') url.pop_back();
  const std::size_t colon = url.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == url.size()) return false;
  *host = url.substr(0, colon);
  *port = url.substr(colon + 1);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace oltsm::load;
  CLI::App app{"oltsm-load: paced open-loop load against an oltsm-server (docs/LOAD.md)"};
  std::string url = "http://127.0.0.1:8080";
  std::string transport = "http";
  std::vector<double> rates{10};
  double duration = 5;
  std::string localize_frames;
  std::string out_path;
  RunOptions run;
  WorkloadOptions work;
  std::size_t localize_windows = 64;
  app.add_option("--url", url, "server, http://HOST:PORT");
  app.add_option("--map", run.map, "map name (must exist)")->required();
  app.add_option("--frames", work.frames_files, "frames files (oltsm-dataset); robots are dealt over them")
      ->required();
  app.add_option("--robots", work.robots, "simulated robots, one connection each")->check(CLI::Range(1, 4096));
  app.add_option("--rates", rates, "frames/s per robot, one phase per value (a rate step)")->delimiter(',');
  app.add_option("--duration", duration, "seconds per phase")->check(CLI::PositiveNumber);
  app.add_option("--transport", transport, "http (one frame per POST) or ws (one frame per message)")
      ->check(CLI::IsMember({"http", "ws"}));
  app.add_option("--ws-slow-down", run.ws_slow_down,
                 "robot stream: in_order (a slow_down in message order) or immediate (at once, matched by seq)")
      ->check(CLI::IsMember({"in_order", "immediate"}));
  app.add_option("--token-prefix", run.token_prefix, "robot k's bearer token is PREFIX + k");
  app.add_option("--robot-prefix", work.robot_prefix, "robot k's id is PREFIX + k");
  app.add_option("--boot-suffix", work.boot_suffix, "boot id = robot id + '-' + SUFFIX (default: the clock)");
  app.add_option("--server-pid", run.server_pid, "server process, for its CPU and RSS (/proc/PID)");
  app.add_option("--drain", run.drain_s, "seconds a phase waits for its answers after its last send");
  app.add_option("--gap", run.gap_s, "seconds between phases");
  app.add_option("--localize-frames", localize_frames, "frames file for localization windows");
  app.add_option("--localize-rate", run.localize_rate, "localization requests/s during each phase");
  app.add_option("--localize-windows", localize_windows, "distinct localization windows, cycled");
  app.add_option("--localize-token", run.localize_token, "bearer token of the localization connection");
  app.add_option("--stall-threshold-ms", run.stall_threshold_ms,
                 "a host-stall witness wake-up this late is a stall (docs/LOAD.md); 0 = no witness")
      ->check(CLI::Range(0.0, 10000.0));
  app.add_option("--kernel-threads", run.kernel_threads,
                 "kernel threads (name prefixes, comma-separated) whose bursts of CPU are witnessed "
                 "(docs/LOAD.md); \"\" = none")
      ->delimiter(',');
  app.add_option("--kernel-burst-ms", run.kernel_burst_ms, "the CPU a kernel-work burst holds at least")
      ->check(CLI::Range(0.01, 1000.0));
  app.add_option("--out", out_path, "also write the JSON report here");
  app.add_option("--spans", run.spans_path,
                 "write every robot frame's answer here, one CSV line each "
                 "(phase,scheduled_ms,status,latency_ms,from_send_ms,behind)");
  CLI11_PARSE(app, argc, argv);

  if (!ParseUrl(url, &run.host, &run.port)) {
    std::cerr << "oltsm-load: bad --url " << url << "\n";
    return 2;
  }
  run.transport = transport == "ws" ? Transport::kWebSocket : Transport::kHttp;
  if (work.boot_suffix == "b0") {
    work.boot_suffix = "t" + std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(
                                                std::chrono::system_clock::now().time_since_epoch())
                                                .count());
  }
  std::size_t per_robot = 0;
  for (double rate : rates) {
    if (rate <= 0) {
      std::cerr << "oltsm-load: rates must be > 0\n";
      return 2;
    }
    run.phases.push_back({rate, duration});
    per_robot += static_cast<std::size_t>(std::llround(rate * duration));
  }
  work.frames_per_robot = per_robot;
  auto robots = BuildRobotWork(work);
  if (!robots.ok()) {
    std::cerr << "oltsm-load: " << robots.status().ToString() << "\n";
    return 1;
  }
  std::vector<std::string> localize;
  if (run.localize_rate > 0) {
    if (localize_frames.empty()) {
      std::cerr << "oltsm-load: --localize-rate needs --localize-frames\n";
      return 2;
    }
    // Windows as in tests/integration/map_life.py: every 3rd of 45 frames, ≤ 60 KB, one every 40 frames.
    auto bodies = BuildLocalizeBodies(localize_frames, localize_windows, 45, 3, 40, 60000, "load-probe");
    if (!bodies.ok()) {
      std::cerr << "oltsm-load: " << bodies.status().ToString() << "\n";
      return 1;
    }
    localize = std::move(*bodies);
  }
  auto report = Run(run, std::move(*robots), std::move(localize));
  if (!report.ok()) {
    std::cerr << "oltsm-load: " << report.status().ToString() << "\n";
    return 1;
  }
  std::cout << report->dump(1) << "\n";
  if (!out_path.empty()) {
    std::ofstream out(out_path);
    out << report->dump(1) << "\n";
  }
  return 0;
}
