// bench_mapping: the per-frame cost of mapping (DESIGN §3) as the map grows.
// One frame of 8 detections (7 mapped objects + 1 new object that appears
// for 4 frames out of every 10, so a promotion every 10 frames) — association,
// WG refresh, promotion, loop-closure bookkeeping and the mapping result —
// against maps of 1k, 10k and 100k nodes grown at the same density (one
// object per 4 m², edges by the edge rule: 6 nearest within 8 m). The robot
// drives back and forth along a 100 m line through the middle of the map.
// Reported: time per frame, WG size, map size.

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <unordered_map>
#include <vector>

#include "core/frames.h"
#include "core/localizer_place_matcher.h"
#include "core/mapper.h"

namespace oltsm::core {
namespace {

constexpr double kSpacing = 2.0;  // one object per 4 m²

struct World {
  std::vector<Eigen::Vector3d> p;
  std::vector<int> cls;
  std::unordered_map<std::int64_t, std::vector<int>> cells;  // 4 m grid
  static std::int64_t Key(int cx, int cy) { return (static_cast<std::int64_t>(cx) << 32) ^ (cy & 0xffffffff); }
  void Index(int i) {
    cells[Key(static_cast<int>(std::floor(p[i].x() / 4)), static_cast<int>(std::floor(p[i].y() / 4)))].push_back(i);
  }
  std::vector<int> Near(const Eigen::Vector3d& q, double r) const {
    std::vector<int> out;
    const int cx = static_cast<int>(std::floor(q.x() / 4)), cy = static_cast<int>(std::floor(q.y() / 4));
    const int n = static_cast<int>(std::ceil(r / 4));
    for (int dx = -n; dx <= n; ++dx)
      for (int dy = -n; dy <= n; ++dy) {
        auto it = cells.find(Key(cx + dx, cy + dy));
        if (it == cells.end()) continue;
        for (int i : it->second)
          if ((p[i] - q).norm() <= r) out.push_back(i);
      }
    return out;
  }
};

struct Fixture {
  World world;
  std::unique_ptr<Mapper> mapper;
  double side = 0;
  std::mt19937 rng{1};
  std::int64_t frame = 0;
  Eigen::Vector3d new_object = Eigen::Vector3d::Zero();
  int new_class = 0;
};

std::unique_ptr<Fixture> Build(int nodes) {
  auto f = std::make_unique<Fixture>();
  const int per_row = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(nodes))));
  f->side = per_row * kSpacing;
  std::uniform_real_distribution<double> jitter(-0.4, 0.4);
  std::uniform_int_distribution<int> cls(0, 9);
  Graph g;
  for (int k = 0; k < nodes; ++k) {
    const Eigen::Vector3d p((k % per_row) * kSpacing + jitter(f->rng), (k / per_row) * kSpacing + jitter(f->rng),
                            1.0 + jitter(f->rng));
    f->world.p.push_back(p);
    f->world.cls.push_back(cls(f->rng));
    f->world.Index(k);
    Node n;
    n.class_id = ClassId{f->world.cls.back()};
    n.mean_score = 0.9;
    n.observations = 5;
    g.AddNode(n);
  }
  // Edge rule: each node to its 6 nearest within 8 m.
  for (int a = 0; a < nodes; ++a) {
    std::vector<std::pair<double, int>> near;
    for (int b : f->world.Near(f->world.p[a], 8.0))
      if (b != a) near.emplace_back((f->world.p[b] - f->world.p[a]).norm(), b);
    std::sort(near.begin(), near.end());
    for (std::size_t k = 0; k < std::min<std::size_t>(6, near.size()); ++k) {
      Edge e;
      e.i = NodeId{a + 1};
      e.j = NodeId{near[k].second + 1};
      e.d = f->world.p[near[k].second] - f->world.p[a];
      e.cov = Eigen::Matrix3d::Identity() * 0.01;
      e.n_obs = 3;
      (void)g.SetEdge(e);
    }
  }
  MapSettings s;
  s.name = "bench";
  s.landmark_classes = DefaultLandmarkClasses();
  f->mapper = std::move(Mapper::Create(s)).value();
  if (!f->mapper->LoadFrom(std::move(g), {RobotState{"r1", "boot", -1}}).ok()) std::abort();
  return f;
}

// The robot's pose at frame k: back and forth along y = side/2, x ∈ [side/2 − 50, side/2 + 50] (∩ the map).
Eigen::Vector3d RobotAt(const Fixture& f, std::int64_t k, double* heading) {
  const double len = std::min(100.0, f.side - 10.0);
  const double x0 = f.side / 2 - len / 2;
  const double s = std::fmod(0.1 * static_cast<double>(k), 2 * len);
  *heading = s < len ? 90.0 : 270.0;
  return Eigen::Vector3d(x0 + (s < len ? s : 2 * len - s), f.side / 2 + 1.0, 0.0);
}

Frame Render(Fixture& f) {
  double heading = 0;
  const Eigen::Vector3d robot = RobotAt(f, f.frame, &heading);
  Frame fr;
  fr.robot_id = "r1";
  fr.boot_id = "boot";
  fr.seq = f.frame;
  fr.stamp = Stamp::FromSeconds(0.1 * static_cast<double>(f.frame));
  fr.detections_frame = SensorFrame::kBody;
  fr.attitude.compass_heading_deg = heading;
  const Eigen::Matrix3d R = HeadingRotationFromBody(fr.attitude);
  // The 7 nearest mapped objects ahead of the robot.
  const double dir = heading == 90.0 ? 1.0 : -1.0;
  std::vector<std::pair<double, int>> cand;
  for (int i : f.world.Near(robot, 12.0)) {
    const Eigen::Vector3d d = f.world.p[i] - robot;
    if (d.x() * dir > 1.0) cand.emplace_back(d.norm(), i);
  }
  std::sort(cand.begin(), cand.end());
  for (std::size_t k = 0; k < std::min<std::size_t>(7, cand.size()); ++k) {
    Detection d;
    d.class_name = DefaultLandmarkClasses()[static_cast<std::size_t>(f.world.cls[cand[k].second])];
    d.score = 0.9;
    d.centre = R.transpose() * (f.world.p[cand[k].second] - robot);
    fr.detections.push_back(d);
  }
  // A new object for frames 0–3 of every 10: promoted on the 4th.
  if (f.frame % 10 == 0) {
    f.new_object = robot + Eigen::Vector3d(4.0 * dir, 1.0, 0.3);
    f.new_class = static_cast<int>(f.rng() % 10);
  }
  if (f.frame % 10 < 4) {
    Detection d;
    d.class_name = DefaultLandmarkClasses()[static_cast<std::size_t>(f.new_class)];
    d.score = 0.9;
    d.centre = R.transpose() * (f.new_object - robot);
    fr.detections.push_back(d);
  }
  ++f.frame;
  return fr;
}

Fixture& Get(int nodes) {
  static std::map<int, std::unique_ptr<Fixture>> cache;
  auto& f = cache[nodes];
  if (!f) {
    f = Build(nodes);
    // Tie the session at the node nearest the start, then warm up.
    double heading = 0;
    const Eigen::Vector3d start = RobotAt(*f, 0, &heading);
    int best = 0;
    for (int i : f->world.Near(start, 4.0))
      if ((f->world.p[i] - start).norm() < (f->world.p[best] - start).norm()) best = i;
    if (!f->mapper->ResumeSession("r1", NodeId{best + 1}, start - f->world.p[best]).ok()) std::abort();
    for (int k = 0; k < 50; ++k) (void)f->mapper->ProcessFrame(Render(*f));
  }
  return *f;
}

void BM_MappingFrame(benchmark::State& state) {
  Fixture& f = Get(static_cast<int>(state.range(0)));
  std::size_t wg = 0, frames = 0, promotions = 0, tracking = 0;
  for (auto _ : state) {
    Result<MappingResult> r = f.mapper->ProcessFrame(Render(f));
    if (!r.ok()) {
      state.SkipWithError("frame failed");
      break;
    }
    wg += r->wg_size;
    promotions += r->new_nodes.size();
    tracking += r->state == SessionState::kTracking ? 1 : 0;
    ++frames;
    benchmark::DoNotOptimize(r->delta);
  }
  state.counters["wg_nodes"] = frames ? static_cast<double>(wg) / frames : 0;
  state.counters["promotions_per_10"] = frames ? 10.0 * promotions / frames : 0;
  state.counters["tracking_frac"] = frames ? static_cast<double>(tracking) / frames : 0;
  state.counters["map_nodes"] = static_cast<double>(f.mapper->graph().node_count());
}
BENCHMARK(BM_MappingFrame)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMicrosecond);

// A frame as the server's strand pays for it with one frame per request:
// the frame mapped, then the snapshot of the graph published (a copy-on-write
// copy, api/map_runtime.h) and the one before it released. The copy's cost
// grows with the map; the rest must not (DESIGN §4).
void BM_MappingFrameSnapshot(benchmark::State& state) {
  Fixture& f = Get(static_cast<int>(state.range(0)));
  std::shared_ptr<const Graph> published = std::make_shared<const Graph>(f.mapper->graph());
  for (auto _ : state) {
    Result<MappingResult> r = f.mapper->ProcessFrame(Render(f));
    if (!r.ok()) {
      state.SkipWithError("frame failed");
      break;
    }
    published = std::make_shared<const Graph>(f.mapper->graph());
    benchmark::DoNotOptimize(published.get());
  }
  state.counters["map_nodes"] = static_cast<double>(f.mapper->graph().node_count());
  state.counters["map_edges"] = static_cast<double>(f.mapper->graph().edge_count());
}
BENCHMARK(BM_MappingFrameSnapshot)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMicrosecond);

// The snapshot alone: a copy of the graph made and released, as above,
// after one node and one edge are written (a frame's smallest change).
void BM_GraphSnapshot(benchmark::State& state) {
  Fixture& f = Get(static_cast<int>(state.range(0)));
  Graph g = f.mapper->graph();
  std::shared_ptr<const Graph> published = std::make_shared<const Graph>(g);
  const NodeId node{1};
  for (auto _ : state) {
    if (Node* n = g.MutableNode(node)) n->observations += 1;
    published = std::make_shared<const Graph>(g);
    benchmark::DoNotOptimize(published.get());
  }
  state.counters["map_nodes"] = static_cast<double>(g.node_count());
  state.counters["map_edges"] = static_cast<double>(g.edge_count());
}
BENCHMARK(BM_GraphSnapshot)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMicrosecond);

// The same frames with the map's walk index following the graph, as the
// server keeps it (api/map_runtime): each frame's delta is noted, and the
// index recomputes the touched regions every range(1) frames (1 = after every
// frame; 8 ≈ one robot at 30 frames/s with a 250 ms refresh). The time per
// frame includes the amortized index update.
void BM_MappingFrameIndexed(benchmark::State& state) {
  Fixture& f = Get(static_cast<int>(state.range(0)));
  const int flush_every = static_cast<int>(state.range(1));
  LocalizerPlaceMatcher matcher;
  if (!matcher.Index(f.mapper->graph()).ok()) {
    state.SkipWithError("index build failed");
    return;
  }
  std::size_t frames = 0, flushes = 0, recomputed = 0;
  for (auto _ : state) {
    Result<MappingResult> r = f.mapper->ProcessFrame(Render(f));
    if (!r.ok()) {
      state.SkipWithError("frame failed");
      break;
    }
    matcher.OnGraphChanged(f.mapper->graph(), r->delta);
    if (++frames % static_cast<std::size_t>(flush_every) == 0) {
      matcher.Flush(f.mapper->graph());
      ++flushes;
      if (auto idx = matcher.Index(f.mapper->graph()); idx.ok()) recomputed += (*idx)->last_update_recomputed();
    }
  }
  matcher.Flush(f.mapper->graph());
  auto index = matcher.Index(f.mapper->graph());
  state.counters["index_postings"] = index.ok() ? static_cast<double>((*index)->posting_count()) : 0;
  state.counters["map_nodes"] = static_cast<double>(f.mapper->graph().node_count());
  state.counters["flushes"] = static_cast<double>(flushes);
  state.counters["recomputed_per_frame"] = frames ? static_cast<double>(recomputed) / frames : 0;
}
BENCHMARK(BM_MappingFrameIndexed)
    ->Args({1000, 1})
    ->Args({1000, 8})
    ->Args({10000, 1})
    ->Args({10000, 8})
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace oltsm::core

BENCHMARK_MAIN();
