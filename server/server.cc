#include "server/server.h"

#include <atomic>
#include <mutex>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <future>
#include <memory>
#include <thread>
#include <vector>

#include "api/service.h"
#include "server/listener.h"
#include "server/loop_probe.h"
#include "server/log.h"
#include "server/stream.h"
#include "storage/thread_role.h"

namespace oltsm::server {

namespace net = boost::asio;
using Clock = std::chrono::steady_clock;

namespace {

// From the signal, connections get this long to finish before the I/O
// threads are stopped regardless (the process must be gone within 5 s).
constexpr std::chrono::milliseconds kDrainBudget{4000};

// How often the I/O threads' event-loop lag is sampled (api/loop_lag.h):
// 200 wake-ups a second, 20 samples in the 100 ms the gauge looks at, over
// all the I/O threads (each probes its own context every threads × 5 ms).
constexpr std::chrono::microseconds kLoopProbePeriod{5000};

// What GET routes a person starting the server may try first; the full list
// is the route table (api/routes.cc) and /openapi.json.
constexpr const char* kRouteSummary =
    "GET /healthz, GET /readyz, POST|GET /v1/maps, GET|DELETE /v1/maps/{map}, "
    "/v1/maps/{map}/... (frames, localize, robots, nodes, edges), WS /v1/maps/{map}/stream|events";

std::string EndpointText(const net::ip::tcp::endpoint& endpoint) {
  // Appends rather than operator+ chains: GCC 12 warns falsely (-Wrestrict)
  // on "[" + s + "]".
  const auto address = endpoint.address();
  std::string text;
  if (address.is_v6()) text.push_back('[');
  text.append(address.to_string());
  if (address.is_v6()) text.push_back(']');
  text.push_back(':');
  text.append(std::to_string(endpoint.port()));
  return text;
}

// What ends a run: a signal, or the maps failing to open. Set once; the
// first wins.
class StopOnce {
 public:
  void Set(int value) {
    std::call_once(once_, [&] { promise_.set_value(value); });
  }
  int Wait() { return promise_.get_future().get(); }

 private:
  std::once_flag once_;
  std::promise<int> promise_;
};

// "ready" (every map open) is logged after "listening", whichever happens
// first.
class StartLog {
 public:
  void Listening() {
    std::lock_guard lock(mutex_);
    listening_ = true;
    if (open_ms_ >= 0) LogReady();
  }
  void Opened(std::int64_t open_ms) {
    std::lock_guard lock(mutex_);
    open_ms_ = open_ms;
    if (listening_) LogReady();
  }

 private:
  void LogReady() { LogLine("ready").Int("open_ms", open_ms_).Info(); }
  std::mutex mutex_;
  bool listening_ = false;
  std::int64_t open_ms_ = -1;
};

}  // namespace

int RunServer(const ServerOptions& options) {
  const auto endpoint = ParseListenAddress(options.listen);
  if (!endpoint.ok()) {
    LogLine("bad option").Str("error", endpoint.error().message()).Error();
    return 2;
  }

  api::ServiceOptions service_options;
  service_options.data_dir = options.data_dir;
  service_options.tokens_file = options.tokens_file;
  service_options.loop_closure = options.loop_closure;
  service_options.async_relocalization = options.async_relocalization;
  service_options.index_refresh_ms = options.index_refresh_ms;
  service_options.index_shed_refresh_ms = options.index_shed_refresh_ms;
  service_options.shed_hold_ms = options.shed_hold_ms;
  service_options.layout_refresh_ms = options.layout_refresh_ms;
  service_options.layout_shed_refresh_ms = options.layout_shed_refresh_ms;
  service_options.max_queue_delay_ms = options.max_queue_delay_ms;
  service_options.max_queue_wait_ms = options.max_queue_wait_ms;
  service_options.admission_target_ms = AdmissionTargetMs(options);
  service_options.admission_quantile = options.admission_quantile;
  service_options.admission_enter_after_clean = options.admission_enter_after_clean;
  service_options.localize_lanes = options.localize_lanes;
  service_options.redo_log = options.redo_log;
  service_options.fold_interval_ms = options.fold_interval_ms;
  service_options.busy_sync_interval_us = static_cast<int>(std::lround(options.busy_sync_interval_ms * 1000.0));
  service_options.busy_fold_slice_us = static_cast<int>(std::lround(options.busy_fold_slice_ms * 1000.0));
  service_options.listen_address = options.listen;
  // The server listens at once and opens its maps meanwhile: a request for a
  // map still opening is 503 with Retry-After, /readyz is 503 until all are
  // open ("ready" in the log). A map that cannot open stops the server (exit 1).
  const auto started = Clock::now();
  auto stop = std::make_shared<StopOnce>();
  auto open_failed = std::make_shared<std::atomic<bool>>(false);
  auto start = std::make_shared<StartLog>();
  service_options.open_maps_in_background = true;
  service_options.maps_opened = [start, stop, open_failed, started](const core::Status& st) {
    const auto millis = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - started).count();
    if (!st.ok()) {
      LogLine("cannot open the service").Str("error", st.ToString()).Error();
      open_failed->store(true);
      stop->Set(0);
      return;
    }
    start->Opened(millis);
  };
  auto opened = api::Service::Open(service_options);
  if (!opened.ok()) {
    LogLine("cannot open the service").Str("data_dir", options.data_dir).Str("error", opened.error().ToString()).Error();
    return 1;
  }
  // Outlives the I/O context: handlers destroyed with it may still refer to it.
  const std::unique_ptr<api::Service> service = std::move(opened).value();

  int exit_code = 0;
  {
    // One io_context per I/O thread, each connection on one of them
    // (server/listener.h). Two threads sharing one context took its
    // scheduler's lock in turn and woke each other for every handler: at
    // 32 robots × 30 frames/s the I/O threads made 8.9 futex calls and 2.4
    // epoll_ctl calls per request (1.8 and 0 with a context each), at about
    // 1 µs each on this guest (docs/PERFORMANCE.md "Twenty-seventh session").
    std::vector<std::unique_ptr<net::io_context>> contexts;
    std::vector<net::io_context*> context_of_thread;
    for (int i = 0; i < options.threads; ++i) {
      contexts.push_back(std::make_unique<net::io_context>(1));
      context_of_thread.push_back(contexts.back().get());
    }
    net::io_context& ioc = *contexts.front();  // the acceptor's and the signals'
    // Contexts with no connection yet keep running until shutdown.
    std::vector<net::executor_work_guard<net::io_context::executor_type>> keep_running;
    for (auto& context : contexts) keep_running.push_back(net::make_work_guard(*context));
    auto state = std::make_shared<SharedState>(*service, ServiceStreamOpener(*service), options.limits);
    auto bound = Listener::Bind(context_of_thread, *endpoint, state);
    if (!bound.ok()) {
      LogLine("cannot listen").Str("error", bound.error().message()).Error();
      service->Shutdown();
      return 1;
    }
    std::shared_ptr<Listener> listener = std::move(bound).value();

    net::signal_set signals(ioc, SIGINT, SIGTERM);
    signals.async_wait([stop](const boost::system::error_code& ec, int signal_number) {
      stop->Set(ec ? 0 : signal_number);
    });

    listener->Run();
    std::vector<std::shared_ptr<LoopProbe>> probes;
    for (auto& context : contexts) {
      probes.push_back(std::make_shared<LoopProbe>(*context, service->loop_lag(), kLoopProbePeriod * options.threads));
      probes.back()->Start();
    }
    std::vector<std::thread> pool;
    pool.reserve(static_cast<std::size_t>(options.threads));
    for (auto& context : contexts) pool.emplace_back([&context = *context] {
      storage::SetThreadRole("oltsm-io", storage::ThreadRole::kRequest);
      context.run();
    });

    const std::string address = EndpointText(listener->local_endpoint());
    LogLine("listening").Str("address", address).Info();
    LogLine("serving")
        .Str("url", "http://" + address)
        .Str("data_dir", options.data_dir)
        .Int("threads", options.threads)
        .Int("max_connections", static_cast<std::int64_t>(options.limits.max_connections))
        .Str("access", options.tokens_file.empty() ? "off (no --tokens)" : "bearer tokens")
        .Str("routes", kRouteSummary)
        .Int("localize_nice", service->LocalizeNice())
        .Info();
    start->Listening();
    if (service->LocalizeNice() == 0) {
      LogLine("localizations run at the default priority: raising it needs CAP_SYS_NICE or RLIMIT_NICE >= 30 "
              "(systemd LimitNICE=-10); under a fleet's ingest they take longer")
          .Warn();
    }

    const int signal_number = stop->Wait();
    if (open_failed->load()) exit_code = 1;
    const auto stop_start = Clock::now();
    LogLine("shutting down").Int("signal", signal_number).Int("connections", static_cast<std::int64_t>(state->connection_count())).Info();

    listener->Stop();
    for (auto& probe : probes) probe->Stop();
    state->ShutdownAll();
    // Commits everything accepted; the answers it releases are written by
    // the connections, which then close.
    service->Shutdown();
    while (state->connection_count() > 0 && Clock::now() - stop_start < kDrainBudget) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    const std::size_t left = state->connection_count();
    keep_running.clear();
    for (auto& context : contexts) context->stop();
    for (std::thread& thread : pool) thread.join();
    const auto millis = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - stop_start).count();
    LogLine("stopped").Int("shutdown_ms", millis).Int("connections_cut", static_cast<std::int64_t>(left)).Info();
  }
  return exit_code;
}

int Main(int argc, char** argv) {
  InitLogging();
  const CommandLine command_line = ParseCommandLine(argc, argv);
  if (!command_line.options) return command_line.exit_code;
  return RunServer(*command_line.options);
}

}  // namespace oltsm::server
