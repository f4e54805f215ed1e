// bench_api: what the I/O threads spend on a frame before the map sees it.
// A frame request's body (the ROS 2 wire shape of api/frame_json.h, 8
// detections: 6 landmarks and 2 people, ~2.5 KB like the campus frames)
// decoded two ways side by side: parsed into nlohmann's DOM (ParseJsonBody)
// and read (FramesFromBody), which was a third of the I/O threads' CPU at 64
// robots × 30 frames/s (docs/PERFORMANCE.md "Twenty-first session"), and
// FramesFromText, the frame path's simdjson parse under the same reader; and a bearer token looked up in files of 200 and
// 10,000 tokens (api/auth.h). Then one robot's frame through a map as the
// robots the map has seen grow (BM_RuntimeFrame), and as the map does
// (BM_RuntimeFrameOnMap), and a restart's open of such a map (BM_MapOpen).

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <future>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "api/auth.h"
#include "api/frame_json.h"
#include "api/json_util.h"
#include "api/map_runtime.h"
#include "core/graph_delta.h"
#include "storage/catalog.h"
#include "core/map_settings.h"

namespace oltsm::api {
namespace {

std::string Detection(const char* cls, double x, double y, double z) {
  char text[512];
  std::snprintf(text, sizeof text,
                R"({"results":[{"hypothesis":{"class_id":"%s","score":0.8420}}],)"
                R"("bbox":{"center":{"position":{"x":%.4f,"y":%.4f,"z":%.4f},"orientation":{"x":0,"y":0,"z":0,"w":1}},)"
                R"("size":{"x":0.5019,"y":0.5090,"z":1.8264}},"colour":"white"})",
                cls, x, y, z);
  return text;
}

std::string FrameBody() {
  std::string body =
      R"({"robot_id":"campus-c0","boot_id":"campus-c0-seed1","seq":1,"stamp":{"sec":1700036000,"nanosec":0},)"
      R"("compass_heading_deg":90.6799,"extrinsics":{"header":{"frame_id":"base_link"},"child_frame_id":"camera",)"
      R"("transform":{"translation":{"x":0.3000,"y":0.0000,"z":1.2000},)"
      R"("rotation":{"x":-0.521334,"y":0.521334,"z":-0.477714,"w":0.477714}}},)"
      R"("odometry":{"pose":{"position":{"x":0.0000,"y":0.0000,"z":0.0000},)"
      R"("orientation":{"x":0.000000,"y":0.000000,"z":0.000000,"w":1.000000}}},)"
      R"("detections":{"header":{"stamp":{"sec":1700036000,"nanosec":0},"frame_id":"camera"},"detections":[)";
  const char* classes[] = {"door", "person", "sign", "pillar", "person", "chair", "table", "trash_can"};
  for (int k = 0; k < 8; ++k) {
    if (k > 0) body.push_back(',');
    body.append(Detection(classes[k], 0.3 * k - 1.0, -0.2 * k + 0.5, 2.0 + 1.3 * k));
  }
  body.append("]}}");
  return body;
}

core::MapSettings Settings() {
  core::MapSettings s;
  s.name = "bench";
  s.landmark_classes = core::DefaultLandmarkClasses();
  s.dynamic_classes = {"person"};
  return s;
}

void BM_FrameDecode(benchmark::State& state) {
  const std::string body = FrameBody();
  const core::MapSettings settings = Settings();
  for (auto _ : state) {
    auto parsed = ParseJsonBody(body);
    if (!parsed.ok()) {
      state.SkipWithError(parsed.status().ToString().c_str());
      return;
    }
    auto frames = FramesFromBody(*parsed, settings);
    if (!frames.ok() || frames->size() != 1) {
      state.SkipWithError(frames.ok() ? "not one frame" : frames.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(frames);
  }
  state.counters["body_bytes"] = static_cast<double>(body.size());
}
BENCHMARK(BM_FrameDecode);

// The frame path's decoder (FramesFromText: simdjson, the same reader), on
// the same body: what POST /frames and the robot stream run.
void BM_FrameDecodeText(benchmark::State& state) {
  const std::string body = FrameBody();
  const core::MapSettings settings = Settings();
  for (auto _ : state) {
    bool batch = true;
    auto frames = FramesFromText(body, settings, &batch);
    if (!frames.ok() || frames->size() != 1 || batch) {
      state.SkipWithError(frames.ok() ? "not one frame" : frames.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(frames);
  }
  state.counters["body_bytes"] = static_cast<double>(body.size());
}
BENCHMARK(BM_FrameDecodeText);

// The two halves of BM_FrameDecode: the parse alone, and the strict reading
// of an already parsed body.
void BM_FrameParse(benchmark::State& state) {
  const std::string body = FrameBody();
  for (auto _ : state) {
    auto parsed = ParseJsonBody(body);
    if (!parsed.ok()) {
      state.SkipWithError(parsed.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(parsed);
  }
}
BENCHMARK(BM_FrameParse);

void BM_FrameRead(benchmark::State& state) {
  const std::string body = FrameBody();
  const core::MapSettings settings = Settings();
  auto parsed = ParseJsonBody(body);
  if (!parsed.ok()) {
    state.SkipWithError(parsed.status().ToString().c_str());
    return;
  }
  for (auto _ : state) {
    auto frames = FramesFromBody(*parsed, settings);
    if (!frames.ok() || frames->size() != 1) {
      state.SkipWithError(frames.ok() ? "not one frame" : frames.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(frames);
  }
}
BENCHMARK(BM_FrameRead);

void BM_Authenticate(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::string text = R"({"tokens":[)";
  for (int i = 0; i < n; ++i) {
    if (i > 0) text.push_back(',');
    text.append(R"({"token":"fleet-token-)").append(std::to_string(100000 + i));
    text.append(R"(","role":"robot","robot_id":"r)").append(std::to_string(i)).append(R"("})");
  }
  text.append("]}");
  auto auth = Authenticator::FromJson(text);
  if (!auth.ok()) {
    state.SkipWithError(auth.status().ToString().c_str());
    return;
  }
  const std::string header = std::string("Bearer fleet-token-").append(std::to_string(100000 + n / 2));
  for (auto _ : state) benchmark::DoNotOptimize((*auth)->Authenticate(header));
  state.counters["tokens"] = n;
}
BENCHMARK(BM_Authenticate)->Arg(200)->Arg(10000);


// A map of its own (a real map file in a fresh directory, made by the
// catalog as the server makes it) and one robot's frames through its
// MapRuntime: the strand's mapping, the snapshot it publishes, the writer's
// append — with durability off and no group-commit window, so the work is
// timed, not a sync or a wait. The body is BM_FrameDecode's (6 landmarks, 2
// people), seen again at every frame by a robot standing still.
class RuntimeBench {
 public:
  explicit RuntimeBench(benchmark::State& state) : state_(state) {
    bool is_batch = false;
    auto decoded = FramesFromText(FrameBody(), Settings(), &is_batch);
    if (!decoded.ok() || decoded->size() != 1) {
      Fail("the body did not decode to one frame");
      return;
    }
    model_ = decoded->front();
    stamp_ = model_.stamp.seconds();
    dir_ = std::filesystem::temp_directory_path() / ("bench_api_runtime_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    auto catalog = storage::Catalog::Open(dir_.string());
    if (!catalog.ok()) {
      Fail(catalog.status().ToString());
      return;
    }
    auto record = (*catalog)->CreateMap(Settings(), 0);
    if (!record.ok()) {
      Fail(record.status().ToString());
      return;
    }
    record_ = *record;
    options_.store.durability = storage::Durability::kOff;
    options_.store.group_commit_window_us = 0;
    auto rt = MapRuntime::Open(record_, options_);
    if (!rt.ok()) {
      Fail(rt.status().ToString());
      return;
    }
    rt_ = std::move(*rt);
  }
  // Closes the map and opens its file again, as a restarted server does.
  bool Reopen() {
    rt_->Close();
    rt_.reset();
    auto rt = MapRuntime::Open(record_, options_);
    if (!rt.ok()) {
      Fail(rt.status().ToString());
      return false;
    }
    rt_ = std::move(*rt);
    return true;
  }
  ~RuntimeBench() {
    if (rt_) rt_->Close();
    rt_.reset();
    std::error_code ignored;
    if (!dir_.empty()) std::filesystem::remove_all(dir_, ignored);
  }
  bool ok() const { return rt_ != nullptr; }
  MapRuntime& runtime() { return *rt_; }

  core::Frame FrameOf(const std::string& robot, std::int64_t seq) {
    core::Frame f = model_;
    f.robot_id = robot;
    f.boot_id = "boot-1";
    f.seq = seq;
    stamp_ += 0.1;
    f.stamp = core::Stamp::FromSeconds(stamp_);
    return f;
  }
  // Submits and waits for the answer; false (and the benchmark skipped) if refused.
  bool Submit(std::vector<core::Frame> frames) {
    std::promise<core::Status> done;
    std::future<core::Status> answered = done.get_future();
    rt_->SubmitFrames(std::move(frames), [&done](core::Result<std::vector<FrameOutcome>> r) {
      done.set_value(r.ok() ? core::Status::Ok() : r.status());
    });
    const core::Status st = answered.get();
    if (!st.ok()) Fail(st.ToString());
    return st.ok();
  }
  // The timed loop: one frame of robot "r0" per iteration.
  void Run() {
    std::int64_t seq = 0;
    for (auto _ : state_) {
      if (!Submit({FrameOf("r0", ++seq)})) break;
    }
  }

 private:
  void Fail(const std::string& why) {
    state_.SkipWithError(why.c_str());
    if (rt_) rt_->Close();
    rt_.reset();
  }
  benchmark::State& state_;
  core::Frame model_;
  double stamp_ = 0;
  std::filesystem::path dir_;
  storage::MapRecord record_;
  MapRuntimeOptions options_;
  std::unique_ptr<MapRuntime> rt_;
};

// On a map that `robots` robots have mapped on, one frame each. A robot's
// frame should cost the same whatever the fleet's history: a map keeps every
// robot that ever mapped on it, and the strand publishes a snapshot per
// batch (api/robot_table.h).
void BM_RuntimeFrame(benchmark::State& state) {
  const int robots = static_cast<int>(state.range(0));
  RuntimeBench bench(state);
  for (int first = 1; bench.ok() && first < robots; first += 256) {
    std::vector<core::Frame> batch;
    for (int r = first; r < std::min(robots, first + 256); ++r) {
      batch.push_back(bench.FrameOf(std::string("r").append(std::to_string(r)), 1));
    }
    bench.Submit(std::move(batch));
  }
  if (!bench.ok()) return;
  bench.Run();
  if (bench.ok()) state.counters["robots_on_map"] = static_cast<double>(bench.runtime().snapshot()->robots.size());
}
BENCHMARK(BM_RuntimeFrame)->Arg(1)->Arg(64)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond)->UseRealTime();

// On a map of `nodes` nodes elsewhere (a grid 2 m apart, each node tied to
// its right and upper neighbours, imported as POST /import does:
// MapRuntime::EditGraph): what the map's size adds to a frame at the
// runtime's level — the snapshot's copy of the graph, the index's offer, the
// writer — beside the mapping itself (bench_mapping).
// Imports a grid of `nodes` nodes 2 m apart, each tied to its right and
// upper neighbours, as POST /import does (MapRuntime::EditGraph), and waits
// for the import's aftermath: the index rebuilt, the import folded into the
// map file (Stats waits for the fold). False (the benchmark skipped) on an
// error.
bool ImportGrid(benchmark::State& state, RuntimeBench& bench, int nodes) {
  std::promise<core::Result<std::int64_t>> imported;
  bench.runtime().EditGraph(
      [nodes](core::Graph& g) -> core::Result<core::GraphDelta> {
        core::DeltaRecorder rec;
        const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(nodes))));
        std::vector<core::NodeId> ids;
        for (int k = 0; k < nodes; ++k) {
          core::Node n;
          n.class_id = core::ClassId{k % 10};
          n.mean_score = 0.9;
          n.observations = 5;
          ids.push_back(g.AddNode(n));
          rec.TouchNode(ids.back());
        }
        for (int k = 0; k < nodes; ++k) {
          for (int other : {k % side + 1 < side && k + 1 < nodes ? k + 1 : -1, k + side < nodes ? k + side : -1}) {
            if (other < 0) continue;
            core::Edge e;
            e.i = ids[k];
            e.j = ids[other];
            e.d = other == k + 1 ? Eigen::Vector3d(2.0, 0.0, 0.0) : Eigen::Vector3d(0.0, 2.0, 0.0);
            e.cov = Eigen::Matrix3d::Identity() * 0.01;
            e.n_obs = 3;
            if (core::Status st = g.SetEdge(e); !st.ok()) return st;
            rec.TouchEdge(e.i, e.j);
          }
        }
        return rec.Collect(g);
      },
      [&imported](core::Result<std::int64_t> r) { imported.set_value(std::move(r)); });
  if (auto r = imported.get_future().get(); !r.ok()) {
    state.SkipWithError(r.status().ToString().c_str());
    return false;
  }
  while (!bench.runtime().index_current()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (auto st = bench.runtime().store().Stats(); !st.ok()) {
    state.SkipWithError(st.status().ToString().c_str());
    return false;
  }
  return true;
}

// On a map of `nodes` nodes elsewhere (ImportGrid): what the map's size adds
// to a frame at the runtime's level — the snapshot's copy of the graph, the
// index's offer, the writer — beside the mapping itself (bench_mapping).
void BM_RuntimeFrameOnMap(benchmark::State& state) {
  const int nodes = static_cast<int>(state.range(0));
  RuntimeBench bench(state);
  if (!bench.ok() || !ImportGrid(state, bench, nodes)) return;
  bench.Run();
  if (bench.ok()) state.counters["map_nodes"] = static_cast<double>(bench.runtime().snapshot()->graph.node_count());
}
BENCHMARK(BM_RuntimeFrameOnMap)->Arg(1000)->Arg(10000)->Arg(100000)->Iterations(40000)->Unit(benchmark::kMicrosecond)->UseRealTime();  // fixed: the import takes ~8 s at 100k

// A restart's open of a map of `nodes` nodes in one component (ImportGrid):
// MapRuntime::Open from the file to a map that takes frames — the load from
// SQLite, the mapper's component layouts (one sparse solve) and the first
// walk index beside them, the first snapshot. Until it ends the server
// answers the map's routes 503 (docs/SERVER.md "Start-up"), so this is how
// long a restart keeps the map's robots waiting.
void BM_MapOpen(benchmark::State& state) {
  const int nodes = static_cast<int>(state.range(0));
  RuntimeBench bench(state);
  if (!bench.ok() || !ImportGrid(state, bench, nodes)) return;
  for (auto _ : state) {
    if (!bench.Reopen()) break;
  }
  if (bench.ok()) state.counters["map_nodes"] = static_cast<double>(bench.runtime().snapshot()->graph.node_count());
}
BENCHMARK(BM_MapOpen)->Arg(10000)->Arg(100000)->Iterations(2)->Unit(benchmark::kMillisecond)->UseRealTime();  // fixed: one open takes seconds at 100k

}  // namespace
}  // namespace oltsm::api

BENCHMARK_MAIN();
