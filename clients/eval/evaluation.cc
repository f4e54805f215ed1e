#include "clients/eval/evaluation.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <unordered_map>

#include "clients/eval/frame_decoder.h"
#include "clients/eval/remote.h"
#include "core/baselines/semantic_histogram.h"
#include "core/baselines/xview.h"
#include "core/frames.h"
#include "core/localizer.h"
#include "core/localizer_place_matcher.h"
#include "core/mapper.h"
#include "core/query_builder.h"
#include "core/walk_index.h"
#include "core/walks.h"

namespace oltsm::eval {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

double Median(std::vector<double> v) {
  if (v.empty()) return -1.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// SplitMix64: a fixed, platform-independent stream for the withheld yaws.
std::uint64_t SplitMix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// How one map's nodes are tied to the world by the mapping ground truth.
struct Ties {
  std::unordered_map<core::NodeId, std::int64_t> object_of;  // node → true object (tied nodes only)
  std::map<std::int64_t, RigidYaw> alignment;                 // component → world
  std::set<std::int64_t> mapped_objects;                      // objects some node is tied to
  // The component of an answer's anchor node (merged-away ids resolved); 0 if unknown.
  std::function<std::int64_t(core::NodeId)> anchor_component;
};

// What TieAndAlign needs of a map node.
struct NodeFacts {
  std::string cls;                         // landmark class name
  std::int64_t component = 0;
  std::optional<Eigen::Vector3d> position;  // component frame
};

// The map after mapping the base session, with its ground-truth ties.
struct MappedBase {
  std::unique_ptr<core::Mapper> mapper;
  core::Positions positions;                          // every live node, component frame
  Ties ties;
  std::set<std::int64_t> detected_objects;             // static objects detected in the base session
};

// Ties nodes to true objects and aligns each component (Method steps 2–3):
// `votes` are per live node the detections of each true object associated to
// it. A node is tied to the object that holds the majority of its associated
// detections, if that object is static and of the node's class; each
// component is aligned with its tied nodes. Fills the mapping-quality fields
// of `report` (not nodes/components/frames).
void TieAndAlign(const WorldTruth& world, const std::unordered_map<core::NodeId, std::map<std::int64_t, int>>& votes,
                 const std::unordered_map<core::NodeId, NodeFacts>& facts, std::int64_t nodes,
                 std::int64_t detected_objects, Ties* ties, MappingReport* report) {
  for (const auto& [node, by_object] : votes) {
    int total = 0, best_n = 0;
    std::int64_t best = 0;
    for (const auto& [object, n] : by_object) {
      total += n;
      if (n > best_n) best_n = n, best = object;
    }
    auto f = facts.find(node);
    const TrueObject* o = best != 0 ? world.FindStatic(best) : nullptr;
    if (f == facts.end() || !o || 2 * best_n < total) continue;
    if (f->second.cls != o->cls) continue;
    ties->object_of[node] = best;
    ties->mapped_objects.insert(best);
  }
  // Per-component alignment by the mapping ground truth.
  std::map<std::int64_t, std::pair<std::vector<Eigen::Vector3d>, std::vector<Eigen::Vector3d>>> pairs;
  for (const auto& [node, object] : ties->object_of) {
    const NodeFacts& f = facts.at(node);
    if (!f.position) continue;
    auto& [map_pts, world_pts] = pairs[f.component];
    map_pts.push_back(*f.position);
    world_pts.push_back(world.FindStatic(object)->position);
  }
  double sq = 0.0;
  int tied = 0;
  for (const auto& [c, pts] : pairs) {
    auto fit = FitYawTranslation(pts.first, pts.second);
    if (!fit.ok()) continue;
    ties->alignment[c] = *fit;
    sq += fit->rmse_m * fit->rmse_m * fit->points;
    tied += fit->points;
  }
  report->true_objects = detected_objects;
  report->node_precision = nodes > 0 ? static_cast<double>(ties->object_of.size()) / nodes : 0.0;
  report->object_recall =
      report->true_objects > 0 ? static_cast<double>(ties->mapped_objects.size()) / report->true_objects : 0.0;
  report->duplicate_rate =
      ties->object_of.empty()
          ? 0.0
          : static_cast<double>(ties->object_of.size() - ties->mapped_objects.size()) / ties->object_of.size();
  report->layout_rmse_m = tied > 0 ? std::sqrt(sq / tied) : 0.0;
}

// Decodes every frame of a session.
core::Result<std::vector<core::Frame>> DecodeSession(const SessionData& s, const core::MapSettings& settings) {
  std::vector<core::Frame> frames;
  frames.reserve(s.frame_lines.size());
  for (std::size_t i = 0; i < s.frame_lines.size(); ++i) {
    auto f = DecodeFrame(s.frame_lines[i], settings);
    if (!f.ok()) return core::InvalidArgument(fmt::format("{} frame {}: {}", s.name, i + 1, f.status().ToString()));
    frames.push_back(std::move(*f));
  }
  return frames;
}

core::Result<MappedBase> MapBase(const WorldTruth& world, const core::MapSettings& settings, const SessionData& base,
                                 const std::vector<core::Frame>& frames, bool loop_closure, MappingReport* report) {
  MappedBase m;
  auto mapper = core::Mapper::Create(settings);
  if (!mapper.ok()) return mapper.status();
  m.mapper = std::move(*mapper);
  // In process the matcher keeps its own index, updated before each match:
  // the same answers as the server's published one without its lag.
  if (loop_closure) m.mapper->SetPlaceMatcher(std::make_unique<core::LocalizerPlaceMatcher>());
  // votes[node][object] = detections of `object` associated to `node`.
  std::unordered_map<core::NodeId, std::map<std::int64_t, int>> votes;
  const auto start = Clock::now();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    auto r = m.mapper->ProcessFrame(frames[i]);
    if (!r.ok()) return core::Internal(fmt::format("mapping {} frame {}: {}", base.name, i + 1, r.status().ToString()));
    const std::vector<std::int64_t>& truth = base.truth[i].detection_objects;
    for (const auto& [det, node] : r->associations) {
      const std::int64_t object = det < truth.size() ? truth[det] : 0;
      votes[node][object]++;
    }
    for (std::int64_t object : truth) {
      if (object != 0 && world.FindStatic(object)) m.detected_objects.insert(object);
    }
  }
  report->frames = static_cast<std::int64_t>(frames.size());
  report->mapping_ms_per_frame = frames.empty() ? 0.0 : MsSince(start) / static_cast<double>(frames.size());

  const core::Graph& graph = m.mapper->graph();
  // Merged-away ids vote for their survivor.
  std::unordered_map<core::NodeId, std::map<std::int64_t, int>> resolved;
  for (const auto& [node, by_object] : votes) {
    const core::NodeId live = graph.Resolve(node);
    if (!live.valid()) continue;
    for (const auto& [object, n] : by_object) resolved[live][object] += n;
  }
  // The final layout: every component re-solved by weighted least squares.
  core::ComponentLayouts& layouts = m.mapper->mutable_layouts();
  for (core::ComponentId c : layouts.Components()) {
    if (core::Status st = layouts.Solve(graph, c); !st.ok()) return st;
  }
  for (core::NodeId id : graph.NodeIds()) {
    if (auto p = layouts.Position(id)) m.positions[id] = *p;
  }
  std::unordered_map<core::NodeId, NodeFacts> facts;
  for (core::NodeId id : graph.NodeIds()) {
    const core::Node* n = graph.FindNode(id);
    const auto cls = static_cast<std::size_t>(n->class_id.value);
    NodeFacts f;
    f.cls = cls < settings.landmark_classes.size() ? settings.landmark_classes[cls] : std::string();
    f.component = layouts.ComponentOf(id).value;
    if (auto p = m.positions.find(id); p != m.positions.end()) f.position = p->second;
    facts[id] = std::move(f);
  }
  report->nodes = static_cast<std::int64_t>(graph.node_count());
  report->edges = static_cast<std::int64_t>(graph.edge_count());
  report->components = static_cast<std::int64_t>(layouts.component_count());
  TieAndAlign(world, resolved, facts, report->nodes, static_cast<std::int64_t>(m.detected_objects.size()), &m.ties,
              report);
  const core::Mapper* mapper_raw = m.mapper.get();
  m.ties.anchor_component = [mapper_raw](core::NodeId anchor) {
    return mapper_raw->layouts().ComponentOf(mapper_raw->graph().Resolve(anchor)).value;
  };
  return m;
}

// The base session mapped by the server: the same ties and alignment,
// from the server's associations (frame answers) and its export.
core::Result<Ties> TieRemote(const WorldTruth& world, const core::MapSettings& settings, const SessionData& base,
                             RemoteOurs& remote, MappingReport* report, std::string* map_name) {
  auto mapped = remote.MapBase(base, settings);
  if (!mapped.ok()) return mapped.status();
  *map_name = mapped->map;
  if (mapped->associations.size() != base.truth.size()) return core::Internal("server mapped a different frame count");
  std::unordered_map<std::int64_t, std::int64_t> alias(mapped->aliases.begin(), mapped->aliases.end());
  auto resolve = [alias](std::int64_t id) {
    for (int hops = 0; hops < 64; ++hops) {
      auto it = alias.find(id);
      if (it == alias.end()) break;
      id = it->second;
    }
    return id;
  };
  std::unordered_map<core::NodeId, NodeFacts> facts;
  std::unordered_map<std::int64_t, std::int64_t> component_of;
  for (const RemoteMap::Node& n : mapped->nodes) {
    NodeFacts f;
    f.cls = n.cls;
    f.component = n.component;
    if (n.component != 0) f.position = n.position;
    facts[core::NodeId{n.id}] = std::move(f);
    component_of[n.id] = n.component;
  }
  // votes[node][object] = detections of `object` associated to `node`;
  // merged-away ids vote for their survivor.
  std::unordered_map<core::NodeId, std::map<std::int64_t, int>> votes;
  std::set<std::int64_t> detected;
  for (std::size_t i = 0; i < base.truth.size(); ++i) {
    const std::vector<std::int64_t>& truth = base.truth[i].detection_objects;
    for (const auto& [det, node] : mapped->associations[i]) {
      const core::NodeId live{resolve(node)};
      if (!facts.count(live)) continue;
      votes[live][det < truth.size() ? truth[det] : 0]++;
    }
    for (std::int64_t object : truth) {
      if (object != 0 && world.FindStatic(object)) detected.insert(object);
    }
  }
  report->frames = static_cast<std::int64_t>(base.truth.size());
  report->nodes = static_cast<std::int64_t>(mapped->nodes.size());
  report->components = mapped->components;
  report->edges = mapped->edges;
  report->map_bytes = mapped->map_bytes;
  report->export_bytes = mapped->export_bytes;
  report->mapping_ms_per_frame = mapped->mapping_ms_per_frame;
  Ties ties;
  TieAndAlign(world, votes, facts, report->nodes, static_cast<std::int64_t>(detected.size()), &ties, report);
  ties.anchor_component = [resolve, component_of](core::NodeId anchor) {
    auto it = component_of.find(resolve(anchor.value));
    return it == component_of.end() ? std::int64_t{0} : it->second;
  };
  return ties;
}

// The compact export: nodes (id, class, colour) and edges (i, j, d in mm).
std::int64_t CompactExportBytes(const core::Graph& graph, const core::MapSettings& settings) {
  std::string out = "{\"nodes\":[";
  bool first = true;
  for (core::NodeId id : graph.NodeIds()) {
    const core::Node* n = graph.FindNode(id);
    out += fmt::format("{}[{},{},\"{}\"]", first ? "" : ",", id.value, n->class_id.value, n->colour);
    first = false;
  }
  out += "],\"edges\":[";
  first = true;
  for (const core::Edge& e : graph.Edges()) {
    out += fmt::format("{}[{},{},{:.3f},{:.3f},{:.3f}]", first ? "" : ",", e.i.value, e.j.value, e.d.x(), e.d.y(), e.d.z());
    first = false;
  }
  out += "],\"classes\":[";
  for (std::size_t i = 0; i < settings.landmark_classes.size(); ++i) {
    out += fmt::format("{}\"{}\"", i ? "," : "", settings.landmark_classes[i]);
  }
  out += "]}";
  return static_cast<std::int64_t>(out.size());
}

// Bounding box (declared bounds, else the static objects') plus 1 m, at 5 cm.
std::int64_t GridBytes(const WorldTruth& world) {
  Eigen::Vector2d lo, hi;
  if (world.bounds_min && world.bounds_max) {
    lo = *world.bounds_min;
    hi = *world.bounds_max;
  } else {
    lo = Eigen::Vector2d::Constant(1e18);
    hi = Eigen::Vector2d::Constant(-1e18);
    for (const TrueObject& o : world.objects) {
      if (o.dynamic) continue;
      lo = lo.cwiseMin(o.position.head<2>());
      hi = hi.cwiseMax(o.position.head<2>());
    }
    if (lo.x() > hi.x()) return 0;
  }
  const double cell = 0.05;
  const auto nx = static_cast<std::int64_t>(std::ceil((hi.x() - lo.x() + 2.0) / cell));
  const auto ny = static_cast<std::int64_t>(std::ceil((hi.y() - lo.y() + 2.0) / cell));
  return nx * ny;
}

// One query, ready for every method.
struct PreparedQuery {
  bool built = false;
  core::QueryGraph aligned;  // heading-aligned (compass)
  core::QueryGraph rotated;  // the same graph turned by an unknown yaw
  double heading_deg = 0.0;
  double build_ms = 0.0;
  bool in_map = false;         // against the in-process map
  bool in_map_remote = false;  // against the server's map (--server)
  Eigen::Vector3d truth = Eigen::Vector3d::Zero();
};

core::Result<core::QueryGraph> Rotated(const core::QueryGraph& q, double yaw_rad) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::vector<core::QueryNode> nodes = q.nodes();
  for (core::QueryNode& n : nodes) n.position = R * n.position;
  std::vector<std::pair<int, int>> edges;
  for (const core::QueryEdge& e : q.edges()) edges.emplace_back(e.a, e.b);
  return core::QueryGraph::FromEdges(std::move(nodes), edges);
}

class Runner {
 public:
  // `remote` (may be null) answers ours' queries over HTTP, judged with
  // `remote_ties`; the baselines always run here.
  Runner(const WorldTruth& world, const core::MapSettings& settings, const EvalOptions& options, MappedBase& base,
         RemoteOurs* remote, const Ties* remote_ties)
      : world_(world), settings_(settings), options_(options), base_(base), remote_(remote), remote_ties_(remote_ties) {}

  core::Status Init(EvalReport* report) {
    auto index = core::WalkIndex::Build(base_.mapper->graph());
    if (!index.ok()) return index.status();
    index_ = std::move(*index);
    const core::Graph& graph = base_.mapper->graph();
    ours_ = std::make_unique<core::Localizer>(graph, index_, &base_.positions);
    report->methods = {kOurs, kOursNoHeading};
    report->parameters[kOurs] = ours_->Parameters();
    report->parameters[kOursNoHeading] = ours_->Parameters();
    report->parameters[kOursNoHeading].emplace_back("heading_known", "false");
    if (options_.baselines) {
      xview_ = std::make_unique<core::baselines::XView>(graph, base_.positions);
      histogram_ = std::make_unique<core::baselines::SemanticHistogram>(graph, base_.positions);
      report->methods.push_back(kXView);
      report->methods.push_back(kHistogram);
      report->parameters[kXView] = xview_->Parameters();
      report->parameters[kHistogram] = histogram_->Parameters();
    }
    report->mapping.memory_bytes = static_cast<std::int64_t>(graph.ApproxBytes() + index_.ApproxBytes());
    return core::Status::Ok();
  }

  // Every method on every window of `session`: method → outcomes.
  core::Result<std::map<std::string, std::vector<QueryOutcome>>> Run(const SessionData& session,
                                                                     std::uint64_t session_salt) {
    auto frames = DecodeSession(session, settings_);
    if (!frames.ok()) return frames.status();
    std::map<std::string, std::vector<QueryOutcome>> out;
    std::vector<Window> windows = QueryWindows(session, options_);
    if (options_.max_queries_per_session > 0 &&
        windows.size() > static_cast<std::size_t>(options_.max_queries_per_session)) {
      windows.resize(static_cast<std::size_t>(options_.max_queries_per_session));
    }
    for (std::size_t qi = 0; qi < windows.size(); ++qi) {
      const Window& w = windows[qi];
      PreparedQuery q = Prepare(session, *frames, w, SplitMix(options_.seed ^ SplitMix(session_salt + qi)));
      for (const std::string& method : Methods()) {
        auto o = Answer(method, q);
        if (!o.ok()) return o.status();
        o->window_last = w.last;
        out[method].push_back(*o);
      }
    }
    return out;
  }

  std::vector<std::string> Methods() const {
    std::vector<std::string> m = {kOurs, kOursNoHeading};
    if (options_.baselines) {
      m.push_back(kXView);
      m.push_back(kHistogram);
    }
    return m;
  }

 private:
  PreparedQuery Prepare(const SessionData& session, const std::vector<core::Frame>& frames, const Window& w,
                        std::uint64_t yaw_bits) {
    PreparedQuery q;
    q.truth = session.truth[w.last].position;
    std::set<std::int64_t> seen, seen_remote;
    for (std::size_t i = w.first; i <= w.last; ++i) {
      for (std::int64_t object : session.truth[i].detection_objects) {
        if (object != 0 && base_.ties.mapped_objects.count(object)) seen.insert(object);
        if (object != 0 && remote_ties_ && remote_ties_->mapped_objects.count(object)) seen_remote.insert(object);
      }
    }
    q.in_map = static_cast<int>(seen.size()) >= options_.min_mapped_objects;
    q.in_map_remote = static_cast<int>(seen_remote.size()) >= options_.min_mapped_objects;
    const std::vector<core::Frame> window(frames.begin() + static_cast<std::ptrdiff_t>(w.first),
                                          frames.begin() + static_cast<std::ptrdiff_t>(w.last + 1));
    const auto start = Clock::now();
    auto built = core::BuildQueryFromFrames(window, settings_);
    q.build_ms = MsSince(start);
    if (!built.ok()) return q;  // nothing seen often enough: every method answers NOT_LOCALIZED
    // ψ uniform in [0, 2π) from the top 53 bits.
    const double yaw = static_cast<double>(yaw_bits >> 11) * (1.0 / 9007199254740992.0) * 2.0 * M_PI;
    auto rotated = Rotated(built->query, yaw);
    if (!rotated.ok()) return q;
    q.aligned = std::move(built->query);
    q.rotated = std::move(*rotated);
    q.heading_deg = built->heading_deg;
    q.built = true;
    return q;
  }

  core::Result<QueryOutcome> Answer(const std::string& method, const PreparedQuery& q) {
    const bool ours = method == kOurs || method == kOursNoHeading;
    if (ours && remote_) return AnswerRemote(method, q);
    QueryOutcome o;
    o.in_map = q.in_map;
    if (!q.built) return o;
    core::LocalizeOptions lo;
    const core::PlaceRecognizer* recognizer = ours_.get();
    const core::QueryGraph* query = &q.rotated;
    if (method == kOurs) {
      lo.heading_known = true;
      lo.query_yaw_enu_rad = core::YawEnuFromCompassDeg(q.heading_deg);
      query = &q.aligned;
    } else {
      lo.heading_known = false;
      lo.query_yaw_enu_rad = 0.0;
      if (method == kXView) recognizer = xview_.get();
      if (method == kHistogram) recognizer = histogram_.get();
    }
    if ((method == kOurs || method == kOursNoHeading) && (split_counter_[method]++ % kSplitEvery) == 0) {
      // Every kSplitEvery-th query of ours is also timed stage by stage
      // (that costs a second pass over stages 1–3); descriptor: the query's walks (both lengths); matching: candidates
      // and scoring (stages 1–3 minus the walks); verification: the rest.
      auto t0 = Clock::now();
      core::WalkGraph wg = core::WalkGraph::FromQuery(*query);
      std::size_t walks = 0;
      for (const core::WalkOptions& wo : core::DescriptorWalkOptions(index_.options())) {
        for (int v = 0; v < static_cast<int>(query->size()); ++v) walks += core::EnumerateWalks(wg, v, wo).size();
      }
      o.descriptor_ms = MsSince(t0);
      (void)walks;
      t0 = Clock::now();
      auto ranked = ours_->RankCandidates(*query, lo);
      if (!ranked.ok()) return ranked.status();
      const double rank_ms = MsSince(t0);
      o.matching_ms = std::max(0.0, rank_ms - o.descriptor_ms);
      t0 = Clock::now();
      auto r = ours_->Localize(*query, lo);
      o.total_ms = MsSince(t0);
      if (!r.ok()) return r.status();
      o.verification_ms = std::max(0.0, o.total_ms - rank_ms);
      Judge(*r, q, base_.ties, &o);
      return o;
    }
    const auto t0 = Clock::now();
    auto r = recognizer->Localize(*query, lo);
    o.total_ms = MsSince(t0);
    // Baselines: one call, reported as matching. Ours when not split: only
    // the total (matching −1 is left out of the medians).
    o.matching_ms = recognizer == ours_.get() ? -1.0 : o.total_ms;
    if (!r.ok()) return r.status();
    Judge(*r, q, base_.ties, &o);
    return o;
  }

  // Ours through the server: the same query graph (heading-aligned, or the
  // same graph turned by the same random yaw), one POST /localize; timed as
  // a whole (HTTP included), so only the total is reported.
  core::Result<QueryOutcome> AnswerRemote(const std::string& method, const PreparedQuery& q) {
    QueryOutcome o;
    o.in_map = q.in_map_remote;
    o.matching_ms = -1.0;
    if (!q.built) return o;
    core::LocalizeOptions lo;
    lo.heading_known = method == kOurs;
    lo.query_yaw_enu_rad = lo.heading_known ? core::YawEnuFromCompassDeg(q.heading_deg) : 0.0;
    const auto t0 = Clock::now();
    auto r = remote_->Localize(lo.heading_known ? q.aligned : q.rotated, lo, q.heading_deg);
    o.total_ms = MsSince(t0);
    if (!r.ok()) return r.status();
    Judge(*r, q, *remote_ties_, &o);
    return o;
  }

  void Judge(const core::LocalizationResult& r, const PreparedQuery& q, const Ties& ties, QueryOutcome* o) const {
    o->status = r.status;
    o->score = r.score;
    if (r.status == core::LocalizationStatus::kNotLocalized) return;
    // The answer's component: from its anchor when it names one (the layout
    // passed to every recognizer is ours, so the frames agree).
    std::int64_t component = r.component.value;
    if (r.anchor.valid()) {
      const std::int64_t c = ties.anchor_component(r.anchor);
      if (c != 0) component = c;
    }
    auto it = ties.alignment.find(component);
    if (it == ties.alignment.end()) return;  // unaligned component: cannot be judged correct
    o->aligned = true;
    o->error_m = (it->second.Apply(r.position) - q.truth).norm();
    o->correct = o->error_m <= options_.success_radius_m;
  }

  static constexpr int kSplitEvery = 4;
  std::map<std::string, int> split_counter_;  // per method
  const WorldTruth& world_;
  const core::MapSettings& settings_;
  const EvalOptions& options_;
  MappedBase& base_;
  RemoteOurs* remote_;
  const Ties* remote_ties_;
  core::WalkIndex index_;
  std::unique_ptr<core::Localizer> ours_;
  std::unique_ptr<core::baselines::XView> xview_;
  std::unique_ptr<core::baselines::SemanticHistogram> histogram_;
};

std::vector<ScoredQuery> Scored(const std::vector<QueryOutcome>& outcomes) {
  std::vector<ScoredQuery> s;
  for (const QueryOutcome& o : outcomes) {
    s.push_back({o.status == core::LocalizationStatus::kLocalized, o.score, o.correct, o.in_map});
  }
  return s;
}

SessionResult Summarize(std::vector<QueryOutcome> outcomes, double threshold) {
  SessionResult r;
  const std::vector<ScoredQuery> scored = Scored(outcomes);
  r.curve = PrCurve(scored);
  r.auc = AveragePrecision(scored);
  r.op = AtThreshold(scored, threshold);
  std::vector<double> errors, d, m, v, t;
  for (const QueryOutcome& o : outcomes) {
    if (o.status == core::LocalizationStatus::kLocalized && o.score >= threshold && o.error_m >= 0) {
      errors.push_back(o.error_m);
    }
    if (o.descriptor_ms >= 0) d.push_back(o.descriptor_ms);
    if (o.matching_ms >= 0) m.push_back(o.matching_ms);
    if (o.verification_ms >= 0) v.push_back(o.verification_ms);
    t.push_back(o.total_ms);
  }
  if (!errors.empty()) r.median_error_m = Median(errors);
  r.median_descriptor_ms = Median(d);
  r.median_matching_ms = Median(m);
  r.median_verification_ms = Median(v);
  r.median_total_ms = std::max(0.0, Median(t));
  r.outcomes = std::move(outcomes);
  return r;
}

}  // namespace

double SuccessRadiusFor(const std::string& world) { return world.rfind("tum", 0) == 0 ? 0.3 : 2.0; }

std::vector<Window> QueryWindows(const SessionData& session, const EvalOptions& options) {
  std::vector<Window> out;
  const std::size_t n = session.truth.size();
  if (n == 0) return out;
  std::vector<double> travel(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) {
    travel[i] = travel[i - 1] + (session.truth[i].position - session.truth[i - 1].position).head<2>().norm();
  }
  double next = options.query_spacing_m;
  for (std::size_t i = 0; i < n; ++i) {
    if (travel[i] < next) continue;
    while (next <= travel[i]) next += options.query_spacing_m;
    Window w;
    w.last = i;
    w.first = i;
    while (w.first > 0 && travel[i] - travel[w.first - 1] <= options.window_m &&
           static_cast<int>(i - (w.first - 1) + 1) <= options.window_max_frames) {
      --w.first;
    }
    out.push_back(w);
  }
  return out;
}

core::Result<EvalReport> RunEvaluation(const WorldTruth& world, SessionSource& sessions, const EvalOptions& options) {
  return RunEvaluation(world, sessions, options, nullptr);
}

core::Result<EvalReport> RunEvaluation(const WorldTruth& world, SessionSource& sessions, const EvalOptions& options,
                                       RemoteOurs* remote) {
  EvalReport report;
  report.dataset = world.world;
  report.seed = world.seed;
  report.base = options.base;
  report.machine = options.machine;
  report.success_radius_m = options.success_radius_m;
  report.queries = options.queries;
  const core::MapSettings settings = SettingsFor(world);

  // 1. Map the base session.
  report.trace.push_back("load:" + options.base);
  auto base = sessions.Load(options.base);
  if (!base.ok()) return base.status();
  auto base_frames = DecodeSession(*base, settings);
  if (!base_frames.ok()) return base_frames.status();
  auto mapped = MapBase(world, settings, *base, *base_frames, options.loop_closure, &report.mapping);
  if (!mapped.ok()) return mapped.status();
  report.mapping.export_bytes = CompactExportBytes(mapped->mapper->graph(), settings);
  report.mapping.grid_bytes = GridBytes(world);

  std::optional<Ties> remote_ties;
  if (remote) {
    ServerRun server;
    server.url = remote->Describe();
    auto ties = TieRemote(world, settings, *base, *remote, &server.mapping, &server.map);
    if (!ties.ok()) return ties.status();
    server.mapping.grid_bytes = report.mapping.grid_bytes;
    remote_ties = std::move(*ties);
    report.server = std::move(server);
    report.trace.push_back("server-mapped:" + options.base);
  }

  Runner runner(world, settings, options, *mapped, remote, remote_ties ? &*remote_ties : nullptr);
  if (core::Status st = runner.Init(&report); !st.ok()) return st;

  // 2. Calibrate every method on the base session's own windows.
  auto own = runner.Run(*base, 0);
  if (!own.ok()) return own.status();
  for (const std::string& method : runner.Methods()) {
    const Calibration c = ChooseOperatingThreshold(Scored((*own)[method]), options.target_precision);
    report.calibration[method] = c;
    report.base_windows[method] = Summarize(std::move((*own)[method]), c.threshold);
  }
  report.trace.push_back("calibrated");

  // 3. Each query session at the fixed thresholds.
  for (std::size_t si = 0; si < options.queries.size(); ++si) {
    const std::string& name = options.queries[si];
    report.trace.push_back("load:" + name);
    auto session = sessions.Load(name);
    if (!session.ok()) return session.status();
    auto results = runner.Run(*session, 1000003ULL * (si + 1));
    if (!results.ok()) return results.status();
    for (const std::string& method : runner.Methods()) {
      report.localization[method][name] = Summarize(std::move((*results)[method]), report.calibration[method].threshold);
    }
  }
  return report;
}

}  // namespace oltsm::eval
