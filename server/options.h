#pragma once
// The server's command line (CLI11): where the data lives, where to listen,
// how many threads, the tokens file and the limits worth tuning.

#include <boost/asio/ip/tcp.hpp>

#include <optional>
#include <string>

#include "core/status.h"
#include "server/shared_state.h"

namespace oltsm::server {

struct ServerOptions {
  std::string data_dir = "./var";
  std::string listen = "127.0.0.1:8080";  // HOST:PORT; port 0 = any free port
  int threads = 2;                        // I/O threads running the handlers
  std::string tokens_file;                // "" = access checks off (tests, `make run`)
  bool loop_closure = true;               // --loop-closure / --no-loop-closure
  bool async_relocalization = true;       // --async-relocalization / --no-async-relocalization
  int index_refresh_ms = 500;             // --index-refresh-ms
  int index_shed_refresh_ms = 4000;       // --index-shed-refresh-ms
  int shed_hold_ms = 5000;                // --shed-hold-ms
  int layout_refresh_ms = 1000;           // --layout-refresh-ms
  int layout_shed_refresh_ms = 4000;      // --layout-shed-refresh-ms
  int max_queue_delay_ms = 20;            // --max-queue-delay-ms
  int max_queue_wait_ms = 5;              // --max-queue-wait-ms
  // --admission-target-ms (0: off); unset: 0.35 with the redo log, 0.8
  // without (AdmissionTargetMs).
  std::optional<double> admission_target_ms;
  double admission_quantile = 0.75;       // --admission-quantile
  int admission_enter_after_clean = 0;    // --admission-enter-after-clean
  int localize_lanes = 2;                 // --localize-lanes
  bool redo_log = true;                   // --redo-log / --no-redo-log
  int fold_interval_ms = 1000;            // --fold-interval-ms
  double busy_sync_interval_ms = 3.0;     // --busy-sync-interval-ms
  double busy_fold_slice_ms = 1.0;        // --busy-fold-slice-ms
  ServerLimits limits;
};

// The admission target in effect: the flag's, or the default for the store's
// mode (docs/SERVER.md: calibrated on this machine for each).
inline double AdmissionTargetMs(const ServerOptions& o) {
  return o.admission_target_ms ? *o.admission_target_ms : (o.redo_log ? 0.35 : 0.8);
}

// Either options to run with, or the exit code to leave with at once (0
// after --help, non-zero after a bad argument, the reason already printed).
struct CommandLine {
  std::optional<ServerOptions> options;
  int exit_code = 0;
};

// Parses argv. Prints help or the error itself.
CommandLine ParseCommandLine(int argc, char** argv);

// "127.0.0.1:8080", "localhost:0", "[::1]:8080" → an endpoint;
// InvalidArgument (field "listen") for anything else. No name lookup beyond
// "localhost".
core::Result<boost::asio::ip::tcp::endpoint> ParseListenAddress(const std::string& text);

}  // namespace oltsm::server
