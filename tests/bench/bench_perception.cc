// bench_perception (issue 11, docs/PERCEPTION.md): time per frame of the
// robot-side object extraction — 10 detector boxes on a 1280×720 depth image
// (a synthetic scene: objects at 1.5–14 m before a wall, stereo noise), from
// boxes to camera-frame centres with covariance; with and without the colour
// of each box; 16-bit millimetre and 32-bit float metre depth. The detector
// itself (YOLO) is not part of it.

#include <benchmark/benchmark.h>

#include <vector>

#include "clients/perception/perception.h"
#include "tests/clients/perception/synthetic_scene.h"

namespace oltsm::perception {
namespace {

struct Fixture {
  CameraModel cam = testing::TestCamera(1280, 720, 700.0);
  testing::Scene scene;
  cv::Mat depth_mm;
  std::vector<BoxDetection> boxes;
  Fixture() {
    std::vector<testing::SceneObject> objects;
    for (int i = 0; i < 10; ++i) {
      const double z = 1.5 + 1.4 * i;
      const double x = (i % 2 ? 1.0 : -1.0) * (0.15 * z) * (1 + i % 3);
      objects.push_back({{x, 0.1 * (i % 4) * z * 0.2, z}, 0.12 * z + 0.2, 0.2 * z + 0.3,
                         {static_cast<unsigned char>(40 * i), 90, static_cast<unsigned char>(250 - 20 * i)}, "chair"});
    }
    scene = testing::Render(cam, 16.0, {200, 120, 40}, objects, 0.1, 1);
    depth_mm = testing::ToMillimetres(scene.depth);
    // Boxes a little larger than the objects, as detectors draw them.
    for (const auto& o : objects) boxes.push_back(testing::BoxOf(cam, o, 1.15));
  }
};

const Fixture& Data() {
  static const Fixture f;
  return f;
}

void Run(benchmark::State& state, bool millimetres, bool colour) {
  const Fixture& f = Data();
  const PerceptionSettings settings;
  const cv::Mat& depth = millimetres ? f.depth_mm : f.scene.depth;
  std::size_t ok = 0;
  for (auto _ : state) {
    auto objects = PerceiveBoxes(f.cam, depth, colour ? &f.scene.bgr : nullptr, f.boxes, settings, "bench");
    for (const auto& o : objects) ok += o.ok() ? 1 : 0;
    benchmark::DoNotOptimize(objects);
  }
  state.counters["boxes"] = static_cast<double>(f.boxes.size());
  state.counters["ok_per_frame"] = static_cast<double>(ok) / static_cast<double>(state.iterations());
}

void BM_Frame10Boxes_Depth16(benchmark::State& state) { Run(state, true, false); }
void BM_Frame10Boxes_Depth16_Colour(benchmark::State& state) { Run(state, true, true); }
void BM_Frame10Boxes_Depth32(benchmark::State& state) { Run(state, false, false); }
void BM_Frame10Boxes_Depth32_Colour(benchmark::State& state) { Run(state, false, true); }

BENCHMARK(BM_Frame10Boxes_Depth16)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Frame10Boxes_Depth16_Colour)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Frame10Boxes_Depth32)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Frame10Boxes_Depth32_Colour)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace oltsm::perception

BENCHMARK_MAIN();
