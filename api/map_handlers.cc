// Handlers of one map's routes: frames, localize, robots, nodes, edges.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <future>
#include <unordered_set>
#include <chrono>
#include <nlohmann/json.hpp>

#include "api/frame_json.h"
#include "api/handlers.h"
#include "api/json_util.h"
#include "api/map_runtime.h"
#include "api/problem.h"
#include "api/result_json.h"
#include "core/layout.h"
#include "core/localizer.h"
#include "core/query_builder.h"

namespace oltsm::api {

using nlohmann::json;

namespace {

double MonotonicSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// A query parameter as an integer in [lo, hi]; `fallback` when absent.
core::Result<std::int64_t> IntParam(const RequestContext& ctx, const std::string& name, std::int64_t fallback,
                                    std::int64_t lo, std::int64_t hi) {
  auto it = ctx.query.find(name);
  if (it == ctx.query.end()) return fallback;
  std::int64_t v = 0;
  const char* end = it->second.data() + it->second.size();
  auto [ptr, ec] = std::from_chars(it->second.data(), end, v);
  if (ec != std::errc() || ptr != end) return core::InvalidArgument("must be an integer", name);
  if (v < lo || v > hi) {
    return core::InvalidArgument("must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", name);
  }
  return v;
}

core::Result<core::NodeId> NodeIdParam(const RequestContext& ctx) {
  const std::string& s = ctx.params.at("id");
  std::int64_t v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size() || v <= 0) {
    return core::InvalidArgument("node id must be a positive integer", "id");
  }
  return core::NodeId{v};
}

core::Result<nlohmann::json> JsonBody(const RequestContext& ctx) {
  if (core::Status st = CheckJsonContentType(ctx.request.Header("content-type")); !st.ok()) return st;
  return ParseJsonBody(ctx.request.body);
}

}  // namespace

void App::PostFrames(RequestContext ctx, Respond respond) {
  if (shutting_down()) return respond(ProblemResponse(core::Unavailable("shutting down", 1000)));
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  // A token out of frames is refused before its body is parsed: a request
  // holds at least one frame, so Admit below would refuse it too (it charges
  // the request's real count). Parsing is most of a refusal's cost.
  if (core::Status st = auth().WouldAdmit(ctx.principal, MonotonicSeconds()); !st.ok()) {
    return respond(ProblemResponse(st));
  }
  // Past capacity (admission by sojourn), likewise before parsing.
  if (core::Status st = (*runtime)->Offer(); !st.ok()) return respond(ProblemResponse(st));
  if (core::Status st = CheckJsonContentType(ctx.request.Header("content-type")); !st.ok()) {
    return respond(ProblemResponse(st));
  }
  bool batch = false;
  auto frames = FramesFromText(ctx.request.body, (*runtime)->settings(), &batch);
  if (!frames.ok()) return respond(ProblemResponse(frames.status()));
  if (ctx.principal.role == Role::kRobot) {
    for (std::size_t i = 0; i < frames->size(); ++i) {
      if ((*frames)[i].robot_id != ctx.principal.robot_id) {
        return respond(ProblemResponse(core::Status(core::StatusCode::kPermissionDenied,
                                                    "this token may only send frames as robot " +
                                                        ctx.principal.robot_id,
                                                    batch ? "/frames/" + std::to_string(i) + "/robot_id" : "/robot_id")));
      }
    }
  }
  if (core::Status st = auth().Admit(ctx.principal, MonotonicSeconds(), static_cast<double>(frames->size()));
      !st.ok()) {
    return respond(ProblemResponse(st));
  }
  const std::string map = ctx.params["map"];
  (*runtime)->SubmitFrames(std::move(*frames), [this, respond, batch, map](core::Result<std::vector<FrameOutcome>> r) {
    if (r.ok()) RecordFrames(metrics_, map, *r);
    if (!r.ok()) return respond(ProblemResponse(r.status()));
    if (!batch) return respond(JsonResponse(200, FrameOutcomeToJson(r->front(), map)));
    json list = json::array();
    for (const FrameOutcome& o : *r) list.push_back(FrameOutcomeToJson(o, map));
    respond(JsonResponse(200, {{"frames", list}}));
  });
}

core::Result<App::LocalizeRequest> App::ParseLocalization(const RequestContext& ctx, const MapRuntime& runtime) {
  auto body = JsonBody(ctx);
  if (!body.ok()) return body.status();
  const core::MapSettings& settings = runtime.settings();

  ObjectReader r(*body, "");
  core::LocalizeOptions options;
  options.heading_known = r.OptBool("heading_known").value_or(true);
  options.use_max_clique = r.OptBool("use_max_clique").value_or(false);
  options.max_alternatives = static_cast<int>(r.OptInt("max_alternatives", 0, 10).value_or(3));
  const bool resume = r.OptBool("resume_session").value_or(false);
  std::string robot_id = r.OptString("robot_id", 128).value_or("");
  std::optional<double> heading = r.OptNumber("compass_heading_deg");
  core::QueryGraph query;
  const json* frames = r.Array("frames", false, kMaxFramesPerBatch);
  const json* graph = r.Object("graph", false);
  if (r.ok() && !!frames == !!graph) {
    r.Fail(core::InvalidArgument("give exactly one of \"frames\" or \"graph\"", "/graph"));
  }
  if (frames && r.ok()) {
    std::vector<core::Frame> decoded;
    for (std::size_t i = 0; i < frames->size() && r.ok(); ++i) {
      auto f = FrameFromJson((*frames)[i], "/frames/" + std::to_string(i), settings);
      if (!f.ok()) r.Fail(f.status());
      else decoded.push_back(std::move(*f));
    }
    if (r.ok()) {
      auto built = core::BuildQueryFromFrames(decoded, settings);
      if (!built.ok()) r.Fail(built.status());
      else {
        query = std::move(built->query);
        if (!heading) heading = built->heading_deg;
        if (robot_id.empty()) robot_id = decoded.front().robot_id;
      }
    }
  }
  if (graph && r.ok()) {
    ObjectReader gr(*graph, "/graph");
    const json* nodes = gr.Array("nodes", true, 512);
    const json* edges = gr.Array("edges", false, 4096);
    std::vector<core::QueryNode> qnodes;
    for (std::size_t i = 0; nodes && i < nodes->size() && gr.ok(); ++i) {
      const std::string at = "/graph/nodes/" + std::to_string(i);
      ObjectReader nr((*nodes)[i], at);
      core::QueryNode q;
      const std::string cls = nr.String("class", 64);
      q.class_id = settings.Classify(cls);
      if (nr.ok() && !q.class_id.valid()) nr.Fail(core::InvalidArgument("not a landmark class of this map", at + "/class"));
      q.colour = nr.OptString("colour", 32).value_or("");
      if (const json* p = nr.Object("position", true)) {
        ObjectReader pr(*p, at + "/position");
        q.position = Eigen::Vector3d(pr.Number("x"), pr.Number("y"), pr.Number("z"));
        if (core::Status st = pr.Finish(); !st.ok()) nr.Fail(st);
        if (nr.ok() && q.position.norm() > 1000) nr.Fail(core::InvalidArgument("farther than 1000 m", at + "/position"));
      }
      if (core::Status st = nr.Finish(); !st.ok()) gr.Fail(st);
      qnodes.push_back(q);
    }
    std::vector<std::pair<int, int>> pairs;
    for (std::size_t i = 0; edges && i < edges->size() && gr.ok(); ++i) {
      const json& e = (*edges)[i];
      const std::string at = "/graph/edges/" + std::to_string(i);
      if (!e.is_array() || e.size() != 2 || !e[0].is_number_integer() || !e[1].is_number_integer()) {
        gr.Fail(core::InvalidArgument("an edge is a pair of node indices [a, b]", at));
        break;
      }
      pairs.emplace_back(e[0].get<int>(), e[1].get<int>());
    }
    if (core::Status st = gr.Finish(); !st.ok()) r.Fail(st);
    if (r.ok()) {
      auto built = edges ? core::QueryGraph::FromEdges(std::move(qnodes), pairs)
                         : core::QueryGraph::Build(std::move(qnodes),
                                                   core::EdgeRule{settings.thresholds.knn,
                                                                  settings.thresholds.edge_max_range_m});
      if (!built.ok()) r.Fail(built.status().field().rfind("/graph", 0) == 0 ? built.status()
                                                                              : built.status().WithFieldPrefix("/graph"));
      else query = std::move(*built);
    }
  }
  if (core::Status st = r.Finish(); !st.ok()) return st;
  if (resume && robot_id.empty()) {
    return core::InvalidArgument("resume_session needs a robot_id", "/robot_id");
  }
  if (ctx.principal.role == Role::kRobot && !robot_id.empty() && robot_id != ctx.principal.robot_id) {
    return core::Status(core::StatusCode::kPermissionDenied,
                        "this token may only localize as robot " + ctx.principal.robot_id, "/robot_id");
  }
  if (core::Status st = auth().Admit(ctx.principal, MonotonicSeconds()); !st.ok()) return st;
  if (options.heading_known) {
    if (!heading) {
      return core::InvalidArgument("compass_heading_deg is required unless heading_known is false",
                                   "/compass_heading_deg");
    }
    options.query_yaw_enu_rad = core::YawEnuFromCompassDeg(*heading);
  }
  return LocalizeRequest{std::move(query), options, resume, std::move(robot_id)};
}

void App::Localize(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  // A token out of requests is refused here, before its body is parsed (it
  // is charged once the body is valid: ParseLocalization).
  if (core::Status st = auth().WouldAdmit(ctx.principal, MonotonicSeconds()); !st.ok()) {
    return respond(ProblemResponse(st));
  }
  // The body is parsed, and the query built from its frames, on the localize
  // thread too (api/compute_queue.h; milliseconds for a window of frames):
  // it runs at ThreadRole::kInteractive, the I/O threads share the cores
  // with the fleet's ingest at the default priority. The query itself costs
  // tens of milliseconds on a large map, which on this I/O thread every other
  // connection it serves would wait for.
  auto task = [this, rt = *runtime, ctx = std::move(ctx), respond, queued_at = MonotonicSeconds()](bool run) {
    if (!run) return respond(ProblemResponse(core::Unavailable("the service is shutting down")));
    const double parse_started = MonotonicSeconds();
    auto request = ParseLocalization(ctx, *rt);
    if (!request.ok()) return respond(ProblemResponse(request.status()));
    RunLocalization(*rt, ctx.params.at("map"), *request, queued_at, parse_started, respond);
  };
  if (!localize_queue_.Post(std::move(task))) {
    respond(ProblemResponse(core::Unavailable(
        "too many localizations waiting (" + std::to_string(kMaxQueuedLocalizations) + "); retry later")));
  }
}

void App::RunLocalization(MapRuntime& runtime, const std::string& map, const LocalizeRequest& request,
                          double queued_at, double parse_started, const Respond& respond) {
  const core::QueryGraph& query = request.query;
  const core::LocalizeOptions& options = request.options;
  const bool resume = request.resume;
  const std::string& robot_id = request.robot_id;
  const double started = MonotonicSeconds();
  auto snap = runtime.snapshot();
  // Regions and answers come from the published component frames (they may
  // trail the snapshot: what they do not hold is solved per region).
  const std::shared_ptr<const core::ComponentFrames> frames = runtime.layout().Get(snap->revision);
  core::Localizer localizer(snap->graph, *snap->index, frames.get());
  localizer.SetLanes(&localize_lanes_);
  auto result = localizer.Localize(query, options);
  if (!result.ok()) return respond(ProblemResponse(result.status()));
  const double done = MonotonicSeconds();
  json out = LocalizationToJson(*result, map, snap->graph);
  out["revision"] = snap->revision;
  // The revision of the component frames the pose is in (0: none published
  // yet; the anchor's component was solved at `revision`).
  out["layout_revision"] = frames ? frames->revision : 0;
  out["query_nodes"] = query.size();
  // Where the answer's time went on the server: waiting for the localize
  // thread, reading the body and building the query, then matching (the
  // session resume below is not in it).
  out["timing"] = {{"queued_ms", std::round((parse_started - queued_at) * 1e5) / 100},
                   {"parse_ms", std::round((started - parse_started) * 1e5) / 100},
                   {"compute_ms", std::round((done - started) * 1e5) / 100}};
  if (resume && result->status == core::LocalizationStatus::kLocalized) {
    const core::NodeId anchor = result->anchor;
    const Eigen::Vector3d offset = result->anchor_p_robot;
    auto resumed = std::make_shared<std::promise<core::Status>>();
    auto fut = resumed->get_future();
    core::Status posted = runtime.Post([robot_id, anchor, offset, resumed](core::Mapper& m) {
      resumed->set_value(m.ResumeSession(robot_id, anchor, offset));
    });
    core::Status st = posted.ok() ? fut.get() : posted;
    out["resumed"] = st.ok();
    if (!st.ok()) out["resume_error"] = st.message();
  }
  RecordLocalization(metrics_, map, result->status, parse_started - queued_at, done - started);
  respond(JsonResponse(200, out));
}

void App::ListRobots(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  auto limit = IntParam(ctx, "limit", 100, 1, 1000);
  if (!limit.ok()) return respond(ProblemResponse(limit.status()));
  std::string after;  // the page token: the last robot id of the page before
  if (auto it = ctx.query.find("page_token"); it != ctx.query.end()) after = it->second;
  std::optional<core::SessionState> state;
  if (auto it = ctx.query.find("state"); it != ctx.query.end()) {
    for (core::SessionState s : {core::SessionState::kNew, core::SessionState::kTracking, core::SessionState::kLost}) {
      if (it->second == core::SessionStateName(s)) state = s;
    }
    if (!state) return respond(ProblemResponse(core::InvalidArgument("must be new, tracking or lost", "state")));
  }
  for (const auto& [key, _] : ctx.query) {
    if (key != "limit" && key != "page_token" && key != "state") {
      return respond(ProblemResponse(core::InvalidArgument("unknown query parameter", key)));
    }
  }
  auto snap = (*runtime)->snapshot();
  const auto frames = (*runtime)->layout().Get(snap->revision);
  json list = json::array();
  std::string last;
  bool more = false;
  snap->robots.ForEachAfter(after, [&](const RobotView& robot) {
    if (state && robot.state != *state) return true;
    if (static_cast<std::int64_t>(list.size()) == *limit) {
      more = true;
      return false;
    }
    list.push_back(RobotViewToJson(robot, ctx.params["map"], &snap->graph, frames.get()));
    last = robot.robot_id;
    return true;
  });
  json out = {{"robots", list}, {"revision", snap->revision}};
  if (more) out["next_page_token"] = last;
  respond(JsonResponse(200, out));
}

void App::GetRobot(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  auto snap = (*runtime)->snapshot();
  const RobotView* robot = snap->robots.Find(ctx.params["robot"]);
  if (!robot) return respond(ProblemResponse(core::NotFound("robot not found on this map")));
  json out = RobotViewToJson(*robot, ctx.params["map"], &snap->graph, (*runtime)->layout().Get(snap->revision).get());
  out["revision"] = snap->revision;
  respond(JsonResponse(200, out));
}

void App::ListNodes(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  const core::MapSettings& settings = (*runtime)->settings();
  auto limit = IntParam(ctx, "limit", 100, 1, 1000);
  if (!limit.ok()) return respond(ProblemResponse(limit.status()));
  auto after = IntParam(ctx, "page_token", 0, 0, INT64_MAX);
  if (!after.ok()) return respond(ProblemResponse(after.status()));
  std::optional<core::ClassId> cls;
  if (auto it = ctx.query.find("class"); it != ctx.query.end()) {
    cls = settings.Classify(it->second);
    if (!cls->valid()) return respond(ProblemResponse(core::InvalidArgument("not a landmark class of this map", "class")));
  }
  std::optional<core::NodeState> state;
  if (auto it = ctx.query.find("state"); it != ctx.query.end()) {
    if (it->second == "active") state = core::NodeState::kActive;
    else if (it->second == "retired") state = core::NodeState::kRetired;
    else return respond(ProblemResponse(core::InvalidArgument("must be active or retired", "state")));
  }
  for (const auto& [key, _] : ctx.query) {
    if (key != "limit" && key != "page_token" && key != "class" && key != "state") {
      return respond(ProblemResponse(core::InvalidArgument("unknown query parameter", key)));
    }
  }
  auto snap = (*runtime)->snapshot();
  const core::Graph& g = snap->graph;
  json items = json::array();
  std::int64_t last = *after;
  bool more = false;
  for (std::int64_t id = *after + 1; id <= g.max_id().value; ++id) {
    const core::NodeId nid{id};
    if (g.Resolve(nid) != nid) continue;  // aliases and gaps
    const core::Node* n = g.FindNode(nid);
    if ((cls && n->class_id != *cls) || (state && n->state != *state)) continue;
    if (static_cast<std::int64_t>(items.size()) == *limit) {
      more = true;
      break;
    }
    items.push_back(NodeToJson(*n, settings, g));
    last = id;
  }
  json out = {{"nodes", items}, {"revision", snap->revision}};
  if (more) out["next_page_token"] = std::to_string(last);
  respond(JsonResponse(200, out));
}

void App::GetNode(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  auto id = NodeIdParam(ctx);
  if (!id.ok()) return respond(ProblemResponse(id.status()));
  auto snap = (*runtime)->snapshot();
  const core::Node* n = snap->graph.FindNode(*id);
  if (!n) return respond(ProblemResponse(core::NotFound("node " + std::to_string(id->value) + " not found")));
  json out = NodeToJson(*n, (*runtime)->settings(), snap->graph);
  if (n->id != *id) out["alias_of_requested"] = id->value;  // the survivor answers for an alias
  json edges = json::array();
  for (core::NodeId k : snap->graph.Neighbours(n->id)) edges.push_back(EdgeToJson(*snap->graph.FindEdge(n->id, k)));
  out["edges"] = edges;
  out["revision"] = snap->revision;
  respond(JsonResponse(200, out));
}

void App::GetNeighbours(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  auto id = NodeIdParam(ctx);
  if (!id.ok()) return respond(ProblemResponse(id.status()));
  auto depth = IntParam(ctx, "depth", 1, 1, 5);
  if (!depth.ok()) return respond(ProblemResponse(depth.status()));
  auto snap = (*runtime)->snapshot();
  const core::Graph& g = snap->graph;
  const core::Node* n = g.FindNode(*id);
  if (!n) return respond(ProblemResponse(core::NotFound("node " + std::to_string(id->value) + " not found")));
  std::vector<core::NodeId> ids = core::NodesWithinHops(g, {n->id}, static_cast<int>(*depth), true);
  constexpr std::size_t kMaxNodes = 2000;
  const bool truncated = ids.size() > kMaxNodes;
  if (truncated) ids.resize(kMaxNodes);
  std::unordered_set<core::NodeId> in(ids.begin(), ids.end());
  json nodes = json::array(), edges = json::array();
  for (core::NodeId k : ids) {
    nodes.push_back(NodeToJson(*g.FindNode(k), (*runtime)->settings(), g));
    for (core::NodeId m : g.Neighbours(k)) {
      if (k < m && in.count(m)) edges.push_back(EdgeToJson(*g.FindEdge(k, m)));
    }
  }
  respond(JsonResponse(200, {{"root", n->id.value},
                             {"depth", *depth},
                             {"nodes", nodes},
                             {"edges", edges},
                             {"truncated", truncated},
                             {"revision", snap->revision}}));
}

void App::ListEdges(RequestContext ctx, Respond respond) {
  auto runtime = GetMap(ctx.params["map"]);
  if (!runtime.ok()) return respond(ProblemResponse(runtime.status()));
  auto limit = IntParam(ctx, "limit", 500, 1, 5000);
  if (!limit.ok()) return respond(ProblemResponse(limit.status()));
  auto after = IntParam(ctx, "page_token", 0, 0, INT64_MAX);
  if (!after.ok()) return respond(ProblemResponse(after.status()));
  auto snap = (*runtime)->snapshot();
  const core::Graph& g = snap->graph;
  // Page by the smaller endpoint: edges of nodes (after, ...] in id order.
  json items = json::array();
  std::int64_t last = *after;
  bool more = false;
  for (std::int64_t id = *after + 1; id <= g.max_id().value && !more; ++id) {
    const core::NodeId nid{id};
    if (g.Resolve(nid) != nid) continue;
    std::vector<core::NodeId> ks = g.Neighbours(nid);
    std::sort(ks.begin(), ks.end());
    json page;
    for (core::NodeId k : ks) {
      if (nid < k) page.push_back(EdgeToJson(*g.FindEdge(nid, k)));
    }
    if (!items.empty() && static_cast<std::int64_t>(items.size() + page.size()) > *limit) {
      more = true;
      break;
    }
    for (auto& e : page) items.push_back(std::move(e));
    last = id;
  }
  json out = {{"edges", items}, {"revision", snap->revision}};
  if (more) out["next_page_token"] = std::to_string(last);
  respond(JsonResponse(200, out));
}

}  // namespace oltsm::api
