#include "server/options.h"

#include <CLI/CLI.hpp>

#include <charconv>
#include <chrono>

namespace oltsm::server {

namespace net = boost::asio;

namespace {

std::chrono::milliseconds Millis(double seconds) {
  return std::chrono::milliseconds(static_cast<std::int64_t>(seconds * 1000.0 + 0.5));
}

}  // namespace

CommandLine ParseCommandLine(int argc, char** argv) {
  ServerOptions options;
  double request_timeout_s = 10.0;
  double idle_timeout_s = 30.0;
  std::size_t max_connections = options.limits.max_connections;
  std::size_t ws_queue_messages = options.limits.ws_queue_messages;

  CLI::App app{"oltsm-server: object-level topological semantic maps for robot fleets, over HTTP "
               "and WebSocket (see docs/SERVER.md)",
               "oltsm-server"};
  app.add_option("--data-dir", options.data_dir, "directory of the catalog and the map files")
      ->capture_default_str();
  app.add_option("--listen", options.listen, "HOST:PORT to listen on; port 0 picks a free port")
      ->capture_default_str();
  app.add_option("--threads", options.threads, "I/O threads")->capture_default_str()->check(CLI::Range(1, 256));
  app.add_option("--tokens", options.tokens_file, "bearer tokens file (none: access checks off)");
  app.add_flag("--loop-closure,!--no-loop-closure", options.loop_closure,
               "merge and relocalize through the localizer while mapping (on by default; "
               "--no-loop-closure: a robot's map grows only where it tracks, docs/MAPPING.md)");
  app.add_flag("--async-relocalization,!--no-async-relocalization", options.async_relocalization,
               "with loop closure, answer the relocalization of NEW/LOST sessions off the map's writer "
               "(on by default; --no-async-relocalization asks on the writer, and sessions starting at "
               "once on a large map stall every frame, docs/MAPPING.md)");
  app.add_option("--index-refresh-ms", options.index_refresh_ms,
                 "most milliseconds the localization index trails the map (0: every snapshot)")
      ->capture_default_str()
      ->check(CLI::Range(0, 60000));
  app.add_option("--shed-hold-ms", options.shed_hold_ms,
                 "after a map refuses a frame past capacity, its background work gives way to the frames for this "
                 "long: index rounds at most every --index-shed-refresh-ms, each robot's loop-closure checks at "
                 "most every 2 s of its stamps (0: never shed; docs/SERVER.md)")
      ->capture_default_str()
      ->check(CLI::Range(0, 600000));
  app.add_option("--index-shed-refresh-ms", options.index_shed_refresh_ms,
                 "most milliseconds the localization index trails the map while the map sheds")
      ->capture_default_str()
      ->check(CLI::Range(0, 600000));
  app.add_option("--layout-refresh-ms", options.layout_refresh_ms,
                 "most often (ms) the component frames that localization answers and exports are placed in "
                 "are re-solved, in the background and only when asked for (0: none published, every query "
                 "solves its regions and its anchor's component)")
      ->capture_default_str()
      ->check(CLI::Range(0, 600000));
  app.add_option("--layout-shed-refresh-ms", options.layout_shed_refresh_ms,
                 "most often (ms) the component frames are re-solved while the map sheds (not below "
                 "--layout-refresh-ms)")
      ->capture_default_str()
      ->check(CLI::Range(0, 600000));
  app.add_option("--max-queue-delay-ms", options.max_queue_delay_ms,
                 "refuse a frame (503, Retry-After) when the frames queued ahead on its map would take "
                 "longer than this to map (0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0, 60000));
  app.add_option("--max-queue-wait-ms", options.max_queue_wait_ms,
                 "refuse a frame (503, Retry-After) when the oldest request queued for its map has waited "
                 "longer than this, with at least 16 frames queued (0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0, 60000));
  app.add_option("--admission-target-ms", options.admission_target_ms,
                 "refuse a growing share of frames (503, Retry-After) while admitted frames wait longer than "
                 "this from admission to durable commit, beyond their wait on the log's or WAL's sync and "
                 "their own mapping, at the --admission-quantile of 100 ms intervals (0: off; default 0.35 "
                 "with the redo log, 0.8 with --no-redo-log; docs/SERVER.md)")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--admission-quantile", options.admission_quantile,
                 "the quantile of each interval's delays that --admission-target-ms is compared with")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 0.99));
  app.add_option("--admission-enter-after-clean", options.admission_enter_after_clean,
                 "start refusing after this many slow 100 ms intervals in a row in which the I/O threads' "
                 "event loop never lagged 10 ms (load, not a stall of the machine; 0, the default: only "
                 "after 5 slow intervals, or 2 past capacity; docs/SERVER.md)")
      ->capture_default_str()
      ->check(CLI::Range(0, 100));
  app.add_flag("--redo-log,!--no-redo-log", options.redo_log,
               "acknowledge a frame once its rows are appended to the map's redo log and synced, and fold "
               "acknowledged frames into the map file about once a second (on by default; --no-redo-log commits "
               "every group of frames to the map file's WAL before it is acknowledged; docs/STORAGE.md)");
  app.add_option("--fold-interval-ms", options.fold_interval_ms,
                 "with the redo log, most milliseconds an acknowledged frame waits to be folded into the map file "
                 "(longer: fewer page writes, larger folds; docs/STORAGE.md)")
      ->capture_default_str()
      ->check(CLI::Range(1, 60000));
  app.add_option("--busy-sync-interval-ms", options.busy_sync_interval_ms,
                 "while a map is past its capacity (it sheds), start its log's syncs at most this often, so that "
                 "one fsync covers several requests' frames: more frames admitted, each waiting at most this much "
                 "longer (0: sync at once; docs/SERVER.md)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  app.add_option("--busy-fold-slice-ms", options.busy_fold_slice_ms,
                 "while a map is past its capacity (it sheds), its log's folder rests after every this much work "
                 "as long as the work took, so that a fold takes at most half a core (0: each fold in one go; "
                 "docs/SERVER.md)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--localize-lanes", options.localize_lanes,
                 "threads one POST /localize spreads its pair scores over (1: its own thread alone; the "
                 "answer is the same, docs/SERVER.md)")
      ->capture_default_str()
      ->check(CLI::Range(1, 16));
  app.add_option("--max-connections", max_connections,
                 "open connections; beyond them: 503 with Retry-After, then close")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1'000'000}));
  app.add_option("--request-timeout", request_timeout_s,
                 "seconds from a request's first byte to its whole body")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 3600.0));
  app.add_option("--idle-timeout", idle_timeout_s,
                 "seconds a keep-alive connection (or WebSocket without traffic) may stay idle")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 3600.0));
  app.add_option("--ws-queue-messages", ws_queue_messages,
                 "outgoing messages queued per WebSocket; an events subscriber beyond it gets resync "
                 "and is closed (docs/API.md \"Events\")")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{2}, std::size_t{1'000'000}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return CommandLine{std::nullopt, app.exit(e)};
  }
  options.limits.max_connections = max_connections;
  options.limits.ws_queue_messages = ws_queue_messages;
  options.limits.request_timeout = Millis(request_timeout_s);
  options.limits.idle_timeout = Millis(idle_timeout_s);
  options.limits.ws_idle_timeout = Millis(idle_timeout_s);
  return CommandLine{std::move(options), 0};
}

core::Result<net::ip::tcp::endpoint> ParseListenAddress(const std::string& text) {
  const std::size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon + 1 == text.size()) {
    return core::InvalidArgument("--listen wants HOST:PORT, got \"" + text + "\"", "listen");
  }
  std::string host = text.substr(0, colon);
  const std::string port_text = text.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  if (host == "localhost") host = "127.0.0.1";
  unsigned port = 0;
  const auto [end, err] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (err != std::errc() || end != port_text.data() + port_text.size() || port > 65535) {
    return core::InvalidArgument("--listen: bad port \"" + port_text + "\"", "listen");
  }
  boost::system::error_code ec;
  const net::ip::address address = net::ip::make_address(host, ec);
  if (ec) return core::InvalidArgument("--listen: bad address \"" + host + "\"", "listen");
  return net::ip::tcp::endpoint(address, static_cast<unsigned short>(port));
}

}  // namespace oltsm::server
