// Data exchange and operations (DESIGN §6): export, import, snapshot, stats,
// metrics and the OpenAPI document. Codecs live in api/export.h, the import
// body's streaming decoder in api/import_decoder.h, the metric families in
// api/metrics.h. Every read works on the published
// snapshot.
#include <Eigen/Core>
#include <algorithm>
#include <charconv>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <system_error>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "api/export.h"
#include "api/handlers.h"
#include "api/import_decoder.h"
#include "api/json_util.h"
#include "api/map_runtime.h"
#include "api/metrics.h"
#include "api/openapi_doc.h"
#include "api/problem.h"
#include "core/edge_rule.h"
#include "core/session.h"
#include "storage/allocator.h"

namespace oltsm::api {

using nlohmann::json;

namespace {

// The App's metrics once App owns a ServiceMetrics and exposes it as a
// public `ServiceMetrics& metrics()` (the lead's api/handlers.h); nullptr
// until then, and /metrics serves the snapshot gauges only.
template <typename A>
ServiceMetrics* MetricsOf(A& app) {
  if constexpr (requires { app.metrics(); }) {
    return &app.metrics();
  } else {
    return nullptr;
  }
}

core::Status OnlyQueryParams(const RequestContext& ctx, std::initializer_list<const char*> allowed) {
  for (const auto& [key, _] : ctx.query) {
    bool ok = false;
    for (const char* a : allowed) ok = ok || key == a;
    if (!ok) return core::InvalidArgument("unknown query parameter", key.substr(0, 64));
  }
  return core::Status::Ok();
}

HttpResponse TextResponse(int status, std::string content_type, std::string body) {
  HttpResponse r;
  r.status = status;
  r.content_type = std::move(content_type);
  r.body = std::move(body);
  return r;
}


// GET /stats's answer: the stored counts (after the fold of every frame
// acknowledged before the call) beside the published snapshot's.
HttpResponse StatsResponse(MapRuntime& rt, const std::string& map) {
  auto stats = rt.store().Stats();
  if (!stats.ok()) return ProblemResponse(stats.status());
  auto snap = rt.snapshot();
  json by_class = json::object();
  json by_state = {{"active", 0}, {"retired", 0}};
  for (const auto& [key, count] : stats->nodes_by_class_and_state) {
    const auto slash = key.rfind('/');
    const std::string cls = key.substr(0, slash);
    const std::string state = slash == std::string::npos ? "active" : key.substr(slash + 1);
    json& per_class = by_class[cls];
    if (!per_class.is_object()) per_class = {{"active", 0}, {"retired", 0}};
    per_class[state] = per_class.value(state, std::int64_t{0}) + count;
    by_state[state] = by_state.value(state, std::int64_t{0}) + count;
  }
  json robots_by_state = json::object();
  snap->robots.ForEach([&](const RobotView& robot) {
    const std::string state = core::SessionStateName(robot.state);
    robots_by_state[state] = robots_by_state.value(state, 0) + 1;
  });
  return JsonResponse(200, {{"map", map},
                            {"revision", stats->revision},
                            {"snapshot_revision", snap->revision},
                            {"nodes", snap->graph.node_count()},
                            {"edges", snap->graph.edge_count()},
                            {"aliases", snap->graph.alias_count()},
                            {"stored", {{"nodes", stats->nodes}, {"edges", stats->edges}, {"aliases", stats->aliases}}},
                            {"nodes_by_class", by_class},
                            {"nodes_by_state", by_state},
                            {"robots", snap->robots.size()},
                            {"robots_by_state", robots_by_state},
                            {"file_bytes", stats->file_bytes},
                            {"wal_bytes", stats->wal_bytes},
                            {"redo_bytes", stats->redo_bytes},
                            {"read_only", rt.store().read_only()}});
}

}  // namespace

void App::PostStoreRead(ComputeQueue::Task task, const Respond& respond) {
  if (!store_read_queue_.Post(std::move(task))) {
    respond(ProblemResponse(core::Unavailable(
        "too many reads of map files waiting (" + std::to_string(kMaxQueuedStoreReads) + "); retry later", 1000)));
  }
}

void App::Export(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  if (core::Status st = OnlyQueryParams(ctx, {"format"}); !st.ok()) return respond(ProblemResponse(st));
  std::string format = ctx.query.count("format") ? ctx.query.at("format") : "json";
  if (format != "json" && format != "graphml" && format != "geojson") {
    return respond(ProblemResponse(core::InvalidArgument("must be json, graphml or geojson", "format")));
  }
  // Solved and serialized on the export thread (kMaxQueuedExports).
  auto task = [rt = *runtime, format = std::move(format), respond](bool run) {
    if (!run) return respond(ProblemResponse(core::Unavailable("the service is shutting down")));
    // Tens of MB allocated and freed per export: their pages stay with this
    // thread's arena for the next (storage/allocator.h).
    storage::KeepFreedPagesOnThisThread();
    auto snap = rt->snapshot();
    // The published frames when they are of this revision; else solved here
    // and offered, so answers that follow are placed in the frames exported.
    LayoutPublisher& publisher = rt->layout();
    std::shared_ptr<const core::ComponentFrames> frames = publisher.Current();
    if (!frames || frames->revision != snap->revision) {
      auto solved = core::SolveComponentFrames(snap->graph, snap->revision);
      if (!solved.ok()) return respond(ProblemResponse(solved.status()));
      frames = std::make_shared<const core::ComponentFrames>(std::move(*solved));
      publisher.Offer(frames);
    }
    ExportInput in{&rt->settings(), &snap->graph, snap->revision};
    in.frames = frames.get();
    core::Result<std::string> body = core::Internal("unreachable export format");
    std::string content_type;
    if (format == "json") {
      body = ExportJson(in);
      content_type = "application/json";
    } else if (format == "graphml") {
      body = ExportGraphMl(in);
      content_type = "application/graphml+xml";
    } else if (format == "geojson") {
      body = ExportGeoJson(in);
      content_type = "application/geo+json";
    }
    if (!body.ok()) return respond(ProblemResponse(body.status()));
    HttpResponse r = TextResponse(200, content_type, std::move(*body));
    r.headers.emplace_back("X-OLTSM-Revision", std::to_string(snap->revision));
    respond(std::move(r));
  };
  if (!export_queue_.Post(std::move(task))) {
    respond(ProblemResponse(core::Unavailable(
        "too many exports waiting (" + std::to_string(kMaxQueuedExports) + "); retry later", 2000)));
  }
}

// The checks the header decides, shared by BeginImport and Import.
core::Result<std::shared_ptr<MapRuntime>> App::ImportTarget(const RequestContext& ctx) {
  if (shutting_down()) return core::Unavailable("shutting down", 1000);
  auto runtime = GetMap(ctx.params.count("map") ? ctx.params.at("map") : std::string());
  if (!runtime.ok()) return runtime.status();
  OLTSM_RETURN_IF_ERROR(OnlyQueryParams(ctx, {}));
  OLTSM_RETURN_IF_ERROR(CheckJsonContentType(ctx.request.Header("content-type")));
  return *runtime;
}

namespace {

// An import body decoded as it streams in, with the map it was meant for.
struct StreamedImport final : BodyDecoder {
  explicit StreamedImport(std::shared_ptr<MapRuntime> r) : runtime(std::move(r)), decoder(runtime->settings()) {}
  core::Status Feed(std::string_view bytes) override { return decoder.Feed(bytes); }
  std::shared_ptr<MapRuntime> runtime;
  ImportDecoder decoder;
};

}  // namespace

core::Result<std::shared_ptr<BodyDecoder>> App::BeginImport(RequestContext& ctx) {
  auto runtime = ImportTarget(ctx);
  if (!runtime.ok()) return runtime.status();
  return std::shared_ptr<BodyDecoder>(std::make_shared<StreamedImport>(*runtime));
}

void App::Import(RequestContext ctx, Respond respond) {
  auto runtime = ImportTarget(ctx);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  // Streamed in (the server fed the decoder as the body arrived), or held
  // whole (a caller of the handler as a plain function): the same decoder.
  core::Result<ImportPlan> plan = core::Internal("no import body decoder");
  if (ctx.request.decoded_body) {
    auto* streamed = dynamic_cast<StreamedImport*>(ctx.request.decoded_body.get());
    if (streamed == nullptr) return respond(ProblemResponse(core::Internal("the import body has another decoder")));
    if (streamed->runtime != *runtime) {  // deleted and created again meanwhile: other classes
      return respond(ProblemResponse(core::FailedPrecondition("the map was replaced while the body was uploading")));
    }
    plan = streamed->decoder.Finish();
  } else {
    plan = ImportPlanFromText(ctx.request.body, (*runtime)->settings());
  }
  if (!plan.ok()) return respond(ProblemResponse(plan.status()));
  if (plan->nodes.empty()) return respond(ProblemResponse(core::InvalidArgument("no nodes to import", "/nodes")));

  auto shared_plan = std::make_shared<const ImportPlan>(std::move(*plan));
  auto outcome = std::make_shared<ImportOutcome>();
  (*runtime)->EditGraph(
      [shared_plan, outcome](core::Graph& graph) -> core::Result<core::GraphDelta> {
        auto applied = ApplyImport(*shared_plan, graph);
        if (!applied.ok()) return applied.status();
        *outcome = std::move(*applied);
        return outcome->delta;
      },
      [respond, shared_plan, outcome](core::Result<std::int64_t> revision) {
        if (!revision.ok()) return respond(ProblemResponse(revision.status()));
        json id_map = json::object();
        for (const auto& [file_id, id] : outcome->id_map) id_map[std::to_string(file_id)] = id.value;
        respond(JsonResponse(200, {{"revision", *revision},
                                   {"imported_nodes", shared_plan->nodes.size()},
                                   {"imported_edges", outcome->edges},
                                   {"rule_edges", shared_plan->rule_edges},
                                   {"id_map", std::move(id_map)}}));
      });
}

void App::Snapshot(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  if (core::Status st = OnlyQueryParams(ctx, {}); !st.ok()) return respond(ProblemResponse(st));
  if (!ctx.request.body.empty()) {  // no options yet: an empty body or {}
    if (core::Status st = CheckJsonContentType(ctx.request.Header("content-type")); !st.ok()) {
      return respond(ProblemResponse(st));
    }
    auto body = ParseJsonBody(ctx.request.body);
    if (!body.ok()) return respond(ProblemResponse(body.status()));
    ObjectReader r(*body, "");
    if (core::Status st = r.Finish(); !st.ok()) return respond(ProblemResponse(st));
  }
  // The copy waits for the fold of what was acknowledged and then copies
  // the whole file: on the store-read thread.
  auto task = [rt = *runtime, data_dir = catalog_->data_dir(), map = ctx.params["map"], respond](bool run) {
    if (!run) return respond(ProblemResponse(core::Unavailable("the service is shutting down")));
    storage::MapStore& store = rt->store();
    const std::filesystem::path dir = std::filesystem::path(data_dir) / "snapshots";
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) return respond(ProblemResponse(core::Internal("cannot create the snapshots directory: " + ec.message())));
    // The file is named by the revision committed when the copy starts; a
    // commit landing during the copy may be in it too (revision_max says so).
    const std::int64_t revision = store.revision();
    const std::filesystem::path path = dir / (map + "-" + std::to_string(revision) + ".oltsm");
    if (core::Status st = store.Snapshot(path.string()); !st.ok()) return respond(ProblemResponse(st));
    const std::int64_t revision_after = store.revision();
    const auto bytes = std::filesystem::file_size(path, ec);
    if (ec) return respond(ProblemResponse(core::Internal("snapshot written but unreadable: " + ec.message())));
    json out = {{"map", map}, {"path", path.string()}, {"bytes", bytes}, {"revision", revision}};
    if (revision_after != revision) out["revision_max"] = revision_after;
    respond(JsonResponse(201, out));
  };
  PostStoreRead(std::move(task), respond);
}

void App::Stats(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  if (core::Status st = OnlyQueryParams(ctx, {}); !st.ok()) return respond(ProblemResponse(st));
  // The stored counts wait for the fold of what was acknowledged: on the
  // store-read thread.
  auto task = [rt = *runtime, map = ctx.params["map"], respond](bool run) {
    if (!run) return respond(ProblemResponse(core::Unavailable("the service is shutting down")));
    respond(StatsResponse(*rt, map));
  };
  PostStoreRead(std::move(task), respond);
}

void App::Metrics(RequestContext, Respond respond) {
  ServiceMetrics* metrics = MetricsOf(*this);
  std::unique_ptr<ServiceMetrics> local;
  if (!metrics) {
    local = std::make_unique<ServiceMetrics>();
    metrics = local.get();
  }
  std::map<std::string, std::shared_ptr<MapRuntime>> maps;
  {
    std::lock_guard lock(maps_mutex_);
    maps = maps_;
  }
  for (const auto& [name, runtime] : maps) {
    auto snap = runtime->snapshot();
    metrics->SetMapGauges(name, snap->revision, static_cast<std::int64_t>(snap->graph.node_count()),
                          static_cast<std::int64_t>(snap->graph.edge_count()),
                          static_cast<std::int64_t>(snap->robots.size()));
    LayoutPublisher& frames = runtime->layout();
    const auto current = frames.Current();
    metrics->SetLayoutGauges(name, current ? current->revision : 0, frames.solves(), frames.last_solve_seconds());
    metrics->SetAdmissionGauges(name, runtime->admission_refuse_fraction(), runtime->admission_refused(),
                                runtime->admission_delay_ms(), runtime->queued_frames(), runtime->shedding(),
                                runtime->shed_episodes());
  }
  metrics->SetLoopLag(loop_lag_, std::chrono::steady_clock::now());
  respond(TextResponse(200, MetricsContentType(), metrics->Text()));
}

void App::OpenApi(RequestContext, Respond respond) {
  respond(TextResponse(200, "application/json", std::string(OpenApiDocument())));
}

}  // namespace oltsm::api
