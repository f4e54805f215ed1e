#include "clients/load/load_run.h"

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <cmath>
#include <fstream>
#include <iostream>
#include <optional>
#include <memory>

#include "clients/load/kernel_witness.h"
#include "clients/load/schedule.h"
#include "clients/load/server_metrics.h"
#include "clients/load/stall_witness.h"

namespace oltsm::load {

namespace asio = boost::asio;
namespace beast = boost::beast;
using nlohmann::json;

namespace {

Clock::duration Seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// {"witness", "threshold_ms", "cpus", "count", "total_ms", "max_ms", "windows": [{"at_s", "ms", "cpu"}, ...]}
// of a phase's stall windows (at most the first 50 listed), at_s from `start`.
json StallsJson(const StallWitness& witness, const std::vector<StallWindow>& windows, Clock::time_point start) {
  json out = {{"witness", !witness.running()    ? "off"
                          : witness.real_time() ? "SCHED_FIFO"
                                                : "SCHED_OTHER (not real time: nothing excluded)"},
              {"threshold_ms", Ms(witness.threshold())},
              {"cpus", witness.cpus()},
              {"count", windows.size()}};
  double total = 0, longest = 0;
  json list = json::array();
  for (const StallWindow& w : windows) {
    const double ms = Ms(w.to - w.from);
    total += ms;
    longest = std::max(longest, ms);
    if (list.size() < 50) list.push_back({{"at_s", Ms(w.from - start) / 1000.0}, {"ms", ms}, {"cpu", w.cpu}});
  }
  out["total_ms"] = total;
  out["max_ms"] = longest;
  out["windows"] = std::move(list);
  return out;
}

// {"watched", "witness", "min_cpu_ms", "count", "cpu_ms", "windows": [{"at_s", "ms", "cpu_ms"}, ...]}
// of a phase's kernel-work bursts (at most the first 50 listed), at_s from `start`.
json KernelJson(const KernelWorkWitness& witness, const std::vector<KernelBurst>& bursts, Clock::time_point start) {
  json out = {{"watched", witness.watched()},
              {"witness", !witness.running()    ? "off"
                          : witness.real_time() ? "SCHED_FIFO"
                                                : "SCHED_OTHER"},
              {"min_cpu_ms", Ms(witness.min_cpu())},
              {"count", bursts.size()}};
  double cpu = 0;
  json list = json::array();
  for (const KernelBurst& b : bursts) {
    cpu += b.cpu_ms;
    if (list.size() < 50) {
      list.push_back({{"at_s", Ms(b.from - start) / 1000.0}, {"ms", Ms(b.to - b.from)}, {"cpu_ms", b.cpu_ms}});
    }
  }
  out["cpu_ms"] = cpu;
  out["windows"] = std::move(list);
  return out;
}

// Drives the phases on one I/O thread: connect every connection, run a
// phase on all of them, report, pause, next.
class Runner {
 public:
  Runner(asio::io_context& io, const RunOptions& options, std::vector<std::shared_ptr<Connection>> robots,
         std::shared_ptr<Connection> localizer, const StallWitness& witness, const KernelWorkWitness& kernel,
         std::ostream* spans)
      : options_(options),
        io_(io),
        robots_(std::move(robots)),
        localizer_(std::move(localizer)),
        witness_(witness),
        kernel_(kernel),
        spans_(spans),
        gap_timer_(io) {}

  json Go() {
    NextPhase();
    io_.run();
    return reports_;
  }

 private:
  std::vector<std::shared_ptr<Connection>> All() const {
    std::vector<std::shared_ptr<Connection>> all = robots_;
    if (localizer_) all.push_back(localizer_);
    return all;
  }

  void NextPhase() {
    if (phase_ >= options_.phases.size()) return;
    // (Re)connect whatever is not connected, then start.
    auto all = All();
    pending_ = 0;
    connect_errors_ = 0;
    for (auto& c : all) {
      if (c->connected()) continue;
      ++pending_;
      c->Connect([this](beast::error_code ec) {
        if (ec) ++connect_errors_;
        if (--pending_ == 0) StartPhase();
      });
    }
    if (pending_ == 0) StartPhase();
  }

  void StartPhase() {
    const Phase& phase = options_.phases[phase_];
    frames_ = Recorder();
    localize_ = Recorder();
    const std::size_t n = robots_.size();
    const Clock::duration period = Seconds(1.0 / phase.rate_per_robot);
    const auto count = static_cast<std::size_t>(std::llround(phase.rate_per_robot * phase.duration_s));
    start_ = Clock::now() + std::chrono::milliseconds(200);
    frames_.Start(start_);
    localize_.Start(start_);
    const Clock::time_point deadline = start_ + Seconds(phase.duration_s + options_.drain_s);
    server_cpu0_ = options_.server_pid.empty() ? -1 : ProcessCpuSeconds(options_.server_pid);
    metrics0_ = Scrape();
    client_cpu0_ = ProcessCpuSeconds("self");
    machine0_ = ReadMachineCpu();
    running_ = n + (localizer_ ? 1 : 0);
    for (std::size_t k = 0; k < n; ++k) {
      // Evenly over one period, whole periods apart by k mod 4 (schedule.h).
      const Clock::time_point first = start_ + FirstSendOffset(k, n, period);
      robots_[k]->RunPhase(first, period, count, deadline, &frames_, [this] { OnConnectionDone(); });
    }
    if (localizer_) {
      const auto lcount = static_cast<std::size_t>(std::llround(options_.localize_rate * phase.duration_s));
      localizer_->RunPhase(start_ + Seconds(0.5 / options_.localize_rate), Seconds(1.0 / options_.localize_rate),
                           lcount, deadline, &localize_, [this] { OnConnectionDone(); });
    }
  }

  void OnConnectionDone() {
    if (--running_ > 0) return;
    const Phase& phase = options_.phases[phase_];
    const double wall = Since(start_);
    // Requests overlapping a stall of the machine are split off only when the
    // witness could not have been delayed by the load itself.
    const std::vector<StallWindow> stalls = witness_.Between(start_, Clock::now());
    const std::vector<StallWindow>* exclude = witness_.real_time() ? &stalls : nullptr;
    // Kernel-work bursts are split off beside them (with a real-time stall
    // witness, as "clear_of_machine"); listed either way.
    const std::vector<KernelBurst> bursts = kernel_.Between(start_, Clock::now());
    const std::vector<StallWindow> burst_windows = AsWindows(bursts);
    const std::vector<StallWindow>* kernel = kernel_.running() ? &burst_windows : nullptr;
    json report = {{"phase", phase_},
                   {"transport", options_.transport == Transport::kHttp ? "http" : "websocket"},
                   {"robots", robots_.size()},
                   {"rate_per_robot", phase.rate_per_robot},
                   {"offered_fps", phase.rate_per_robot * static_cast<double>(robots_.size())},
                   {"duration_s", phase.duration_s},
                   {"wall_s", wall},
                   // the phase's time 0 (every scheduled_ms, at_s) on CLOCK_MONOTONIC, to
                   // line the phase up with a trace taken beside it (perf, a sampler)
                   {"start_monotonic_s", std::chrono::duration<double>(start_.time_since_epoch()).count()},
                   {"connect_errors", connect_errors_},
                   {"frames", frames_.Summary(exclude, kernel)},
                   {"machine_stalls", StallsJson(witness_, stalls, start_)},
                   {"kernel_work", KernelJson(kernel_, bursts, start_)}};
    const json& ok = report["frames"]["ok"];
    report["ok_fps"] = ok.value("count", 0) / phase.duration_s;
    if (localizer_) report["localize"] = localize_.Summary(exclude, kernel);
    const double client_cpu = ProcessCpuSeconds("self") - client_cpu0_;
    report["client"] = {{"cpu_s", client_cpu}, {"cpu_pct", 100.0 * client_cpu / wall}};
    const MachineCpu machine = ReadMachineCpu();
    double server_cpu = 0;
    if (!options_.server_pid.empty()) {
      server_cpu = ProcessCpuSeconds(options_.server_pid) - server_cpu0_;
      const ProcessMemory mem = ReadProcessMemory(options_.server_pid);
      report["server"] = {{"cpu_s", server_cpu},
                          {"cpu_pct", 100.0 * server_cpu / wall},
                          {"rss_kib", mem.rss_kib},
                          {"peak_rss_kib", mem.peak_kib}};
    }
    if (!options_.server_pid.empty() && machine.task_s >= 0 && machine0_.task_s >= 0) {
      // What else ran: the machine's task time less the server's and ours.
      const double tasks = machine.task_s - machine0_.task_s;
      const double other = std::max(0.0, tasks - client_cpu - server_cpu);
      const double irq = machine.irq_s - machine0_.irq_s;
      const double steal = machine.steal_s - machine0_.steal_s;
      report["machine"] = {{"task_cpu_s", tasks},
                           {"other_task_cpu_s", other},
                           {"other_task_cpu_pct", 100.0 * other / wall},
                           {"irq_cpu_s", irq},
                           {"irq_cpu_pct", 100.0 * irq / wall},
                           {"steal_s", steal},
                           {"steal_pct", 100.0 * steal / wall}};
    }
    if (auto after = Scrape(); after && metrics0_) {
      if (options_.transport == Transport::kHttp) {
        report["server_latency"] = LatencyDelta(metrics0_->latency, after->latency);
      }
      report["server_stages"] = LatencyDelta(metrics0_->stages, after->stages);
    }
    std::cerr << report.dump() << "\n";
    if (spans_ != nullptr) frames_.WriteSpans(*spans_, phase_);
    reports_.push_back(std::move(report));
    ++phase_;
    if (phase_ >= options_.phases.size()) {
      for (auto& c : All()) c->Close();
      return;
    }
    gap_timer_.expires_after(Seconds(options_.gap_s));
    gap_timer_.async_wait([this](beast::error_code) { NextPhase(); });
  }

  // The server's histograms of the map: the frames route's latency (HTTP)
  // and where committed frames spent their time (either transport).
  struct Scraped {
    LatencyBuckets latency, stages;
  };
  // nullopt if /metrics cannot be read.
  std::optional<Scraped> Scrape() const {
    auto text = FetchMetrics(options_.host, options_.port);
    if (!text.ok()) return std::nullopt;
    return Scraped{ParseLatencyBuckets(*text, "/v1/maps/{map}/frames", options_.map),
                   ParseStageBuckets(*text, options_.map)};
  }

  const RunOptions& options_;
  asio::io_context& io_;
  std::vector<std::shared_ptr<Connection>> robots_;
  std::shared_ptr<Connection> localizer_;
  const StallWitness& witness_;
  const KernelWorkWitness& kernel_;
  std::ostream* spans_;  // null: no span file
  asio::steady_timer gap_timer_;
  json reports_ = json::array();
  std::size_t phase_ = 0;
  std::size_t pending_ = 0;
  std::size_t running_ = 0;
  int connect_errors_ = 0;
  Recorder frames_;
  Recorder localize_;
  Clock::time_point start_;
  double server_cpu0_ = -1;
  double client_cpu0_ = -1;
  MachineCpu machine0_;
  std::optional<Scraped> metrics0_;
};

}  // namespace

core::Result<json> Run(const RunOptions& options, std::vector<RobotWork> robots, std::vector<std::string> localize) {
  if (options.phases.empty()) return core::InvalidArgument("no phase to run", "rates");
  if (robots.empty()) return core::InvalidArgument("no robot", "robots");
  asio::io_context io;
  std::vector<std::shared_ptr<Connection>> conns;
  for (std::size_t k = 0; k < robots.size(); ++k) {
    Endpoint ep{options.host, options.port, "",
                options.token_prefix.empty() ? "" : options.token_prefix + std::to_string(k)};
    ep.target = options.transport == Transport::kHttp
                    ? "/v1/maps/" + options.map + "/frames"
                    : "/v1/maps/" + options.map + "/stream?robot=" + robots[k].robot_id +
                          "&slow_down=" + options.ws_slow_down;
    conns.push_back(std::make_shared<Connection>(io, options.transport, ep, std::move(robots[k].bodies)));
  }
  std::shared_ptr<Connection> localizer;
  if (options.localize_rate > 0 && !localize.empty()) {
    Endpoint ep{options.host, options.port, "/v1/maps/" + options.map + "/localize", options.localize_token};
    localizer = std::make_shared<Connection>(io, Transport::kHttp, ep, std::move(localize));
  }
  const StallWitness witness(std::chrono::microseconds(std::llround(options.stall_period_ms * 1000)),
                             std::chrono::microseconds(std::llround(options.stall_threshold_ms * 1000)));
  const KernelWorkWitness kernel(options.kernel_threads,
                                 std::chrono::microseconds(std::llround(options.stall_period_ms * 1000)),
                                 std::chrono::microseconds(std::llround(options.kernel_burst_ms * 1000)));
  std::ofstream spans;
  if (!options.spans_path.empty()) {
    spans.open(options.spans_path, std::ios::trunc);
    if (!spans) return core::InvalidArgument("cannot write the spans file " + options.spans_path, "spans");
    spans << "phase,scheduled_ms,status,latency_ms,from_send_ms,behind\n";
  }
  Runner runner(io, options, std::move(conns), std::move(localizer), witness, kernel,
                spans.is_open() ? &spans : nullptr);
  return runner.Go();
}

}  // namespace oltsm::load
