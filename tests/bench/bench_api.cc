// bench_api: what the I/O threads spend on a frame before the map sees it.
// A frame request's body (the ROS 2 wire shape of api/frame_json.h, 8
// detections: 6 landmarks and 2 people, ~2.5 KB like the campus frames)
// decoded two ways side by side: parsed into nlohmann's DOM (ParseJsonBody)
// and read (FramesFromBody), which was a third of the I/O threads' CPU at 64
// robots × 30 frames/s (docs/PERFORMANCE.md "Twenty-first session"), and
// FramesFromText, the frame path's simdjson parse under the same reader; and a bearer token looked up in files of 200 and
// 10,000 tokens (api/auth.h). Then what the map's strand spends on one robot's
// frame as the robots the map has seen grow (BM_RuntimeFrame).

#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <future>
#include <string>
#include <vector>

#include <unistd.h>

#include "api/auth.h"
#include "api/frame_json.h"
#include "api/json_util.h"
#include "api/map_runtime.h"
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


// One robot's frame through a map (MapRuntime: the strand's mapping, the
// snapshot it publishes, the writer's append; durability off, so no fsync
// is timed) on a map that has seen `robots` robots, one frame each. A
// robot's frame should cost the same whatever the fleet's history: a map's
// robots accumulate (every robot that ever mapped on it), and each snapshot
// is published per batch. The body is BM_FrameDecode's (6 landmarks, 2
// people), seen again at every frame by a robot standing still.
void BM_RuntimeFrame(benchmark::State& state) {
  const int robots = static_cast<int>(state.range(0));
  const core::MapSettings settings = Settings();
  bool is_batch = false;
  auto decoded = FramesFromText(FrameBody(), settings, &is_batch);
  if (!decoded.ok() || decoded->size() != 1) {
    state.SkipWithError("the body did not decode to one frame");
    return;
  }
  const core::Frame model = decoded->front();
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("bench_api_runtime_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  auto catalog = storage::Catalog::Open(dir.string());
  if (!catalog.ok()) {
    state.SkipWithError(catalog.status().ToString().c_str());
    return;
  }
  auto record = (*catalog)->CreateMap(settings, 0);
  if (!record.ok()) {
    state.SkipWithError(record.status().ToString().c_str());
    return;
  }
  MapRuntimeOptions options;
  options.store.durability = storage::Durability::kOff;
  options.store.group_commit_window_us = 0;  // time the work, not the window
  auto rt = MapRuntime::Open(*record, options);
  if (!rt.ok()) {
    state.SkipWithError(rt.status().ToString().c_str());
    return;
  }
  std::string refusal;
  auto submit = [&](std::vector<core::Frame> frames) {
    std::promise<core::Status> done;
    std::future<core::Status> answered = done.get_future();
    (*rt)->SubmitFrames(std::move(frames), [&done](core::Result<std::vector<FrameOutcome>> r) {
      done.set_value(r.ok() ? core::Status::Ok() : r.status());
    });
    const core::Status st = answered.get();
    if (!st.ok()) refusal = st.ToString();
    return st.ok();
  };
  double stamp = model.stamp.seconds();
  auto frame_of = [&](const std::string& robot, std::int64_t seq) {
    core::Frame f = model;
    f.robot_id = robot;
    f.boot_id = "boot-1";
    f.seq = seq;
    stamp += 0.1;
    f.stamp = core::Stamp::FromSeconds(stamp);
    return f;
  };
  // The fleet's history: one frame of each robot but the measured one.
  for (int first = 1; first < robots; first += 256) {
    std::vector<core::Frame> batch;
    for (int r = first; r < std::min(robots, first + 256); ++r) batch.push_back(frame_of(std::string("r").append(std::to_string(r)), 1));
    if (!submit(std::move(batch))) {
      state.SkipWithError(refusal.c_str());
      return;
    }
  }
  std::int64_t seq = 0;
  for (auto _ : state) {
    if (!submit({frame_of("r0", ++seq)})) {
      state.SkipWithError(refusal.c_str());
      break;
    }
  }
  state.counters["robots_on_map"] = static_cast<double>((*rt)->snapshot()->robots.size());
  (*rt)->Close();
  rt->reset();
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_RuntimeFrame)->Arg(1)->Arg(64)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace oltsm::api

BENCHMARK_MAIN();
