#pragma once
// The handlers behind the route table (api/routes.cc): one method per route,
// each a function of the routed request that produces a response value.

#include <atomic>
#include <cstddef>
#include <map>
#include <set>
#include <memory>
#include <mutex>
#include <string>

#include "api/auth.h"
#include "api/compute_queue.h"
#include "api/helper_lanes.h"
#include "api/metrics.h"
#include "api/router.h"
#include "api/service.h"
#include "api/stream.h"
#include "core/status.h"
#include "storage/catalog.h"

namespace oltsm::api {

class MapRuntime;
struct MapRuntimeOptions;

// Localizations waiting for the localize thread beyond which POST /localize
// is answered 503 with Retry-After (one query costs 20–80 ms of CPU on a
// 10k-node map: 8 waiting are under a second of work).
inline constexpr std::size_t kMaxQueuedLocalizations = 8;

// Exports waiting for the export thread beyond which GET /export is answered
// 503 with Retry-After. The JSON export of a 20k-node map is 40 MB and 0.4 s
// of CPU (docs/PERFORMANCE.md "Sixteenth session"): one running and two
// waiting bound both the wait and the memory they hold.
inline constexpr std::size_t kMaxQueuedExports = 2;
// GET /stats and POST /snapshot waiting for the store-read thread.
inline constexpr std::size_t kMaxQueuedStoreReads = 8;

// State shared by the handlers: the catalog, the open maps, access rules.
class App {
 public:
  App(ServiceOptions options, std::unique_ptr<storage::Catalog> catalog, std::unique_ptr<Authenticator> auth);
  ~App();

  // Opens every map of the catalog (startup); the first failure is returned
  // and the map is skipped.
  core::Status OpenAllMaps();
  // The same in two steps, for a start that answers while its maps open:
  // ListMapsToOpen lists the catalog's maps and marks each as opening (a
  // request for one is answered 503 with Retry-After until it is open);
  // OpenListed opens them one after another (it stops early once shutting
  // down), each answering as soon as it is open.
  core::Result<std::vector<storage::MapRecord>> ListMapsToOpen();
  core::Status OpenListed(const std::vector<storage::MapRecord>& maps);
  // The open map `name`; NotFound if the catalog has none, Unavailable while
  // it is opening.
  core::Result<std::shared_ptr<MapRuntime>> GetMap(const std::string& name);
  void CloseAll();

  // GET /healthz, /readyz
  void Healthz(RequestContext ctx, Respond respond);
  void Readyz(RequestContext ctx, Respond respond);
  // POST/GET /v1/maps, GET/DELETE /v1/maps/{map}
  void CreateMap(RequestContext ctx, Respond respond);
  void ListMaps(RequestContext ctx, Respond respond);
  void GetMapInfo(RequestContext ctx, Respond respond);
  void DeleteMap(RequestContext ctx, Respond respond);
  // POST /v1/maps/{map}/frames: one frame or {"frames": [...]}
  void PostFrames(RequestContext ctx, Respond respond);
  // POST /v1/maps/{map}/localize
  void Localize(RequestContext ctx, Respond respond);
  // GET /v1/maps/{map}/robots, /robots/{robot}
  void ListRobots(RequestContext ctx, Respond respond);
  void GetRobot(RequestContext ctx, Respond respond);
  // GET /v1/maps/{map}/nodes, /nodes/{id}, /nodes/{id}/neighbors, /edges
  void ListNodes(RequestContext ctx, Respond respond);
  void GetNode(RequestContext ctx, Respond respond);
  void GetNeighbours(RequestContext ctx, Respond respond);
  void ListEdges(RequestContext ctx, Respond respond);

  // Data exchange and operations (api/exchange_handlers.cc):
  // GET /v1/maps/{map}/export?format=json|graphml|geojson
  void Export(RequestContext ctx, Respond respond);
  // POST /v1/maps/{map}/import; BeginImport: the body's decoder, fed by the
  // server as the body streams in (Service::BeginBody).
  core::Result<std::shared_ptr<BodyDecoder>> BeginImport(RequestContext& ctx);
  void Import(RequestContext ctx, Respond respond);
  // POST /v1/maps/{map}/snapshot
  void Snapshot(RequestContext ctx, Respond respond);
  // GET /v1/maps/{map}/stats
  void Stats(RequestContext ctx, Respond respond);
  // GET /metrics (Prometheus text), GET /openapi.json
  void Metrics(RequestContext ctx, Respond respond);
  void OpenApi(RequestContext ctx, Respond respond);

  // WebSocket upgrades (api/streams.cc).
  core::Result<std::unique_ptr<StreamHandler>> OpenStream(const HttpRequest& upgrade,
                                                          std::shared_ptr<StreamSink> sink);

  Authenticator& auth() { return *auth_; }
  ServiceMetrics& metrics() { return metrics_; }
  bool ready() const { return ready_.load(); }
  void set_ready(bool ready) { ready_.store(ready); }
  bool shutting_down() const { return shutting_down_.load(); }
  // The nice value the localize thread and its helpers run at: −10
  // (ThreadRole::kInteractive) when the process may raise priorities, else 0.
  int localize_nice() const;
  LoopLag& loop_lag() { return loop_lag_; }
  void set_shutting_down() { shutting_down_.store(true); }

 private:
  // Runs `task` on the store-read thread, or answers 503 when too many wait.
  void PostStoreRead(ComputeQueue::Task task, const Respond& respond);
  // The checks of POST /v1/maps/{map}/import that the header decides.
  core::Result<std::shared_ptr<MapRuntime>> ImportTarget(const RequestContext& ctx);
  MapRuntimeOptions RuntimeOptions();
  // POST /localize's body, validated: the query and how to answer it.
  struct LocalizeRequest {
    core::QueryGraph query;
    core::LocalizeOptions options;
    bool resume = false;
    std::string robot_id;
  };
  // Reads and checks the body (and charges the caller's token), on the
  // localize thread.
  core::Result<LocalizeRequest> ParseLocalization(const RequestContext& ctx, const MapRuntime& runtime);
  // The validated query, answered (on the localize thread); `queued_at`:
  // MonotonicSeconds() when it was queued, `parse_started` when its body
  // began to be read.
  void RunLocalization(MapRuntime& runtime, const std::string& map, const LocalizeRequest& request,
                       double queued_at, double parse_started, const Respond& respond);

  const ServiceOptions options_;
  std::unique_ptr<storage::Catalog> catalog_;
  std::unique_ptr<Authenticator> auth_;
  ServiceMetrics metrics_;  // the /metrics registry (api/metrics.h)
  // The I/O threads' event-loop lag (the server's probe records it,
  // /metrics shows it).
  LoopLag loop_lag_;
  std::mutex maps_mutex_;  // guards maps_ (open, close, lookup)
  std::map<std::string, std::shared_ptr<MapRuntime>> maps_;
  std::set<std::string> opening_;  // listed at start, not open yet (guarded by maps_mutex_)
  std::atomic<bool> ready_{false};
  std::atomic<bool> shutting_down_{false};
  // The localize thread's helpers: a localization's pair scores are spread
  // over it and them (core/lanes.h). Declared before the queue, so destroyed
  // after it.
  HelperLanes localize_lanes_;
  // POST /localize runs here, off the I/O threads (api/compute_queue.h);
  // stopped first by CloseAll. Both at kInteractive: a client waits on them
  // while the fleet's ingest keeps the cores busy.
  ComputeQueue localize_queue_{"oltsm-localize", kMaxQueuedLocalizations, storage::ThreadRole::kInteractive};
  // GET /export is solved and serialized here, off the I/O threads, at
  // kIdle (storage/thread_role.h): on an I/O thread a large map's export held
  // that thread (and with two of them at once, every robot's answer) for up
  // to a second; at a normal priority it takes the cores from the fleet's
  // ingest. An operator waits for it, the robots do not.
  ComputeQueue export_queue_{"oltsm-export", kMaxQueuedExports, storage::ThreadRole::kIdle};
  // GET /stats and POST /snapshot read the map file, after the fold of every
  // frame acknowledged before them (storage/redo_log.h): tens of ms under the
  // fleet's load, and a VACUUM INTO of the whole file for a snapshot. Here,
  // not on an I/O thread, whose robots' answers would wait as long.
  ComputeQueue store_read_queue_{"oltsm-storeread", kMaxQueuedStoreReads, storage::ThreadRole::kBackground};
};

// Adds every route of the service to `router` (the route table).
void AddRoutes(Router& router, App& app);

}  // namespace oltsm::api
