#include "api/handlers.h"

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>

#include "api/json_util.h"
#include "api/map_json.h"
#include "api/map_runtime.h"
#include "api/problem.h"

namespace oltsm::api {

using nlohmann::json;

namespace {

// A map the catalog has and a start is still opening (loading its graph,
// solving its layouts, building its index): try again shortly.
core::Status OpeningMap(const std::string& name) {
  return core::Unavailable("map '" + name.substr(0, 64) + "' is opening (the server started recently)", 1000);
}

std::int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// `runtime`: the map's, when it is open (null: the record alone).
json MapRecordToJson(const storage::MapRecord& record, const MapRuntime* runtime) {
  json out = MapSettingsToJson(record.settings);
  out["created_unix_ms"] = record.created_unix_ms;
  if (!runtime) return out;
  if (auto snap = runtime->snapshot()) {
    out["revision"] = snap->revision;
    out["nodes"] = snap->graph.node_count();
    out["edges"] = snap->graph.edge_count();
  }
  out["index_current"] = runtime->index_current();
  return out;
}

}  // namespace

App::App(ServiceOptions options, std::unique_ptr<storage::Catalog> catalog, std::unique_ptr<Authenticator> auth)
    : options_(std::move(options)),
      catalog_(std::move(catalog)),
      auth_(std::move(auth)),
      localize_lanes_("oltsm-loc-lane", std::max(options_.localize_lanes, 1) - 1, storage::ThreadRole::kInteractive) {
  metrics_.SetLocalizeNice(localize_nice());
}

int App::localize_nice() const {
  return localize_queue_.priority_applied() && localize_lanes_.priority_applied()
             ? storage::NiceOf(storage::ThreadRole::kInteractive)
             : 0;
}

App::~App() { CloseAll(); }

MapRuntimeOptions App::RuntimeOptions() {
  MapRuntimeOptions o;
  o.loop_closure = options_.loop_closure;
  o.async_relocalization = options_.async_relocalization;
  o.index_refresh_ms = options_.index_refresh_ms;
  o.index_shed_refresh_ms = options_.index_shed_refresh_ms;
  o.shed_hold_ms = options_.shed_hold_ms;
  o.layout_refresh_ms = options_.layout_refresh_ms;
  o.layout_shed_refresh_ms = options_.layout_shed_refresh_ms;
  o.max_queue_delay_ms = options_.max_queue_delay_ms;
  o.max_queue_wait_ms = options_.max_queue_wait_ms;
  o.admission.target_ms = options_.admission_target_ms;
  o.admission.quantile = options_.admission_quantile;
  o.admission.enter_after_clean = options_.admission_enter_after_clean;
  // A slow interval with no stall of the I/O threads' loop is load.
  o.admission.loop_lag_max_ms = [this](std::chrono::steady_clock::time_point from,
                                       std::chrono::steady_clock::time_point to) {
    const LoopLag::Window w = loop_lag_.Between(from, to, 1.0);
    return w.samples > 0 ? w.max_ms : -1.0;
  };
  o.store.redo_log = options_.redo_log;
  o.store.fold_interval_ms = options_.fold_interval_ms;
  o.store.busy_sync_interval_us = options_.busy_sync_interval_us;
  o.store.busy_fold_slice_us = options_.busy_fold_slice_us;
  o.on_stages = [this](const std::string& map, const FrameStages& stages) { metrics_.ObserveFrameStages(map, stages); };
  return o;
}

core::Status App::OpenAllMaps() {
  auto maps = ListMapsToOpen();
  if (!maps.ok()) return maps.status();
  return OpenListed(*maps);
}

core::Result<std::vector<storage::MapRecord>> App::ListMapsToOpen() {
  auto maps = catalog_->ListMaps();
  if (!maps.ok()) return maps.status();
  std::lock_guard lock(maps_mutex_);
  for (const storage::MapRecord& record : *maps) opening_.insert(record.settings.name);
  return maps;
}

core::Status App::OpenListed(const std::vector<storage::MapRecord>& maps) {
  core::Status first;
  for (const storage::MapRecord& record : maps) {
    if (shutting_down()) break;
    auto runtime = MapRuntime::Open(record, RuntimeOptions());
    std::lock_guard lock(maps_mutex_);
    opening_.erase(record.settings.name);
    if (!runtime.ok()) {
      if (first.ok()) first = runtime.status();
      continue;
    }
    maps_[record.settings.name] = std::shared_ptr<MapRuntime>(std::move(*runtime));
  }
  std::lock_guard lock(maps_mutex_);
  opening_.clear();  // those left by a shutdown: never opened
  return first;
}

core::Result<std::shared_ptr<MapRuntime>> App::GetMap(const std::string& name) {
  std::lock_guard lock(maps_mutex_);
  auto it = maps_.find(name);
  if (it == maps_.end()) {
    if (opening_.count(name)) return OpeningMap(name);
    return core::NotFound("map '" + name.substr(0, 64) + "' not found");
  }
  return it->second;
}

void App::CloseAll() {
  localize_queue_.Stop();  // waiting localizations are answered 503
  export_queue_.Stop();    // and waiting exports
  store_read_queue_.Stop();  // and waiting stats and snapshots
  std::map<std::string, std::shared_ptr<MapRuntime>> maps;
  {
    std::lock_guard lock(maps_mutex_);
    maps.swap(maps_);
  }
  for (auto& [_, runtime] : maps) runtime->Close();
}

void App::Healthz(RequestContext, Respond respond) { respond(JsonResponse(200, {{"status", "ok"}})); }

void App::Readyz(RequestContext, Respond respond) {
  if (!ready() || shutting_down()) {
    respond(ProblemResponse(core::Unavailable(shutting_down() ? "shutting down" : "starting", 1000)));
    return;
  }
  respond(JsonResponse(200, {{"status", "ready"}}));
}

void App::CreateMap(RequestContext ctx, Respond respond) {
  if (core::Status st = CheckJsonContentType(ctx.request.Header("content-type")); !st.ok()) {
    return respond(ProblemResponse(st));
  }
  auto body = ParseJsonBody(ctx.request.body);
  if (!body.ok()) return respond(ProblemResponse(body.status()));
  auto settings = MapSettingsFromJson(*body);
  if (!settings.ok()) return respond(ProblemResponse(settings.status()));
  std::lock_guard lock(maps_mutex_);  // creation and opening are one step for readers
  auto record = catalog_->CreateMap(*settings, NowUnixMs());
  if (!record.ok()) return respond(ProblemResponse(record.status()));
  auto runtime = MapRuntime::Open(*record, RuntimeOptions());
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  std::shared_ptr<MapRuntime> shared(std::move(*runtime));
  maps_[record->settings.name] = shared;
  HttpResponse r = JsonResponse(201, MapRecordToJson(*record, shared.get()));
  r.headers.emplace_back("Location", "/v1/maps/" + record->settings.name);
  respond(std::move(r));
}

void App::ListMaps(RequestContext ctx, Respond respond) {
  auto maps = catalog_->ListMaps();
  if (!maps.ok()) return respond(ProblemResponse(maps.status()));
  json items = json::array();
  for (const storage::MapRecord& record : *maps) {
    if (!ctx.principal.MayUseMap(record.settings.name)) continue;  // only granted maps are listed
    auto runtime = GetMap(record.settings.name);
    items.push_back(MapRecordToJson(record, runtime.ok() ? runtime->get() : nullptr));
  }
  respond(JsonResponse(200, {{"maps", items}}));
}

void App::GetMapInfo(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  respond(JsonResponse(200, MapRecordToJson((*runtime)->record(), runtime->get())));
}

void App::DeleteMap(RequestContext ctx, Respond respond) {
  const std::string name = ctx.params["map"];
  std::shared_ptr<MapRuntime> runtime;
  {
    std::lock_guard lock(maps_mutex_);
    auto it = maps_.find(name);
    if (it == maps_.end() && opening_.count(name)) return respond(ProblemResponse(OpeningMap(name)));
    if (it == maps_.end()) return respond(ProblemResponse(core::NotFound("map '" + name.substr(0, 64) + "' not found")));
    runtime = it->second;
    maps_.erase(it);
  }
  runtime->Close();
  if (core::Status st = catalog_->DeleteMap(name); !st.ok()) return respond(ProblemResponse(st));
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  respond(std::move(r));
}

}  // namespace oltsm::api
