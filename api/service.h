#pragma once
// The application behind the socket: the route table (api/routes.cc) over the
// catalog, the open maps and the access rules. server/ hands it request values
// and writes back the response values it produces.

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

#include "api/http.h"
#include "api/loop_lag.h"
#include "api/stream.h"
#include "core/status.h"

namespace oltsm::api {

// Called exactly once per request, possibly on another thread (a frame's
// answer waits for the group commit that holds it).
using Respond = std::function<void(HttpResponse)>;

struct ServiceOptions {
  std::string data_dir = "./var";
  std::string tokens_file;     // "" = no file: auth disabled (tests, `make run`)
  std::string listen_address;  // shown by /v1 (informational)
  bool loop_closure = false;   // MapRuntimeOptions::loop_closure for every map
  bool async_relocalization = false;  // MapRuntimeOptions::async_relocalization for every map
  int index_refresh_ms = 500;  // MapRuntimeOptions::index_refresh_ms for every map
  int index_shed_refresh_ms = 4000;  // MapRuntimeOptions::index_shed_refresh_ms for every map
  int shed_hold_ms = 5000;           // MapRuntimeOptions::shed_hold_ms for every map
  int layout_refresh_ms = 1000;  // MapRuntimeOptions::layout_refresh_ms for every map
  int layout_shed_refresh_ms = 4000;  // MapRuntimeOptions::layout_shed_refresh_ms for every map
  int max_queue_delay_ms = 20; // MapRuntimeOptions::max_queue_delay_ms for every map
  int max_queue_wait_ms = 5;   // MapRuntimeOptions::max_queue_wait_ms for every map
  // MapRuntimeOptions::admission.target_ms and .quantile for every map (0:
  // off; the server's --admission-target-ms defaults to 0.8, its
  // --admission-quantile to 0.75).
  double admission_target_ms = 0.0;
  double admission_quantile = 0.75;
  int admission_enter_after_clean = 0;  // SojournAdmissionOptions::enter_after_clean
  int localize_lanes = 1;      // threads of one POST /localize (api/helper_lanes.h; 1: its own alone)
  bool redo_log = true;        // storage::MapStoreOptions::redo_log for every map
  int fold_interval_ms = 1000; // storage::MapStoreOptions::fold_interval_ms for every map
  int busy_sync_interval_us = 3000;  // storage::MapStoreOptions::busy_sync_interval_us for every map
  int busy_fold_slice_us = 1000;     // storage::MapStoreOptions::busy_fold_slice_us for every map
  // Open the catalog's maps on a thread of the service's after Open returns
  // (the server: it listens at once, and a map still opening is answered 503
  // with Retry-After; a 100k-node component takes ~13 s). Off: Open returns
  // once every map is open (tests, tools).
  bool open_maps_in_background = false;
  // With open_maps_in_background, called once on that thread when every map
  // is open (Ok) or one failed (its Status; the others still open); not
  // called when the service shuts down first.
  std::function<void(const core::Status&)> maps_opened;
};

class Service {
 public:
  // Opens (creating if needed) the data directory and its catalog.
  static core::Result<std::unique_ptr<Service>> Open(const ServiceOptions& options);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Handles one request. Thread-safe.
  void Handle(HttpRequest request, Respond respond);
  // Called when a request's header has arrived and a body follows: for a
  // route that decodes its body as it streams (the import), checks what the
  // header alone decides (route, access, the map, content type) and returns
  // the decoder to feed; the request then goes to Handle() with
  // `decoded_body` set and an empty `body`. nullptr: read the body whole as
  // usual. An error Status is the answer to send instead (nothing is read).
  core::Result<std::shared_ptr<BodyDecoder>> BeginBody(const HttpRequest& head);
  // Handles a request synchronously (tests, simple routes): blocks until the
  // response is ready.
  HttpResponse HandleSync(HttpRequest request);

  // Decides a WebSocket upgrade of /v1/maps/{map}/stream?robot=ID (robot
  // token) or /v1/maps/{map}/events (operator token): the handler that speaks
  // over it, or the Status to answer instead of the upgrade.
  core::Result<std::unique_ptr<StreamHandler>> OpenStream(const HttpRequest& upgrade,
                                                          std::shared_ptr<StreamSink> sink);

  // True once the catalog is open and every map is loaded.
  bool Ready() const;
  // The nice value the localize threads run at (−10, or 0 when the process
  // may not raise priorities: storage/thread_role.h).
  int LocalizeNice() const;
  // Where the server's event-loop probe records the I/O threads' lag
  // (api/loop_lag.h; server/loop_probe.h). Thread-safe; valid while the
  // service lives.
  LoopLag& loop_lag();
  // Stops taking writes, commits everything accepted, closes the maps. Every
  // pending Respond has been called when it returns; none is called after.
  // After it began, requests are answered 503 with Retry-After. Idempotent.
  void Shutdown();

 private:
  struct Impl;
  explicit Service(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Largest body the route of `method target` accepts (DESIGN §6 limits):
// frames and localize 64 KB, import 16 MB, others 16 KB. The server applies
// it while reading, before the handler runs.
std::size_t BodyLimitFor(const std::string& method, const std::string& target);

// Whether the route of `method target` may decode its body as it streams
// (the import): the server asks Service::BeginBody only for these, so other
// requests (frames) pay nothing for it.
bool MayStreamBody(const std::string& method, const std::string& target);

}  // namespace oltsm::api
