// Localization benchmark (DESIGN §5, §8): descriptor extraction and matching
// per query against maps of 1k/10k/100k(/1M) nodes, ours beside X-View and
// Guo et al. on the same queries; index bytes per node, postings read and
// candidates verified per query as counters.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "core/baselines/semantic_histogram.h"
#include "core/baselines/xview.h"
#include "core/localizer.h"
#include "tests/core/test_worlds.h"

namespace {

using namespace oltsm::core;

struct Map {
  testing::World world;
  WalkIndex index;
  std::vector<testing::QuerySample> queries;
};

Map& MapOf(int nodes) {
  static std::map<int, std::unique_ptr<Map>> maps;
  auto& m = maps[nodes];
  if (!m) {
    m = std::make_unique<Map>();
    m->world = testing::RandomWorld(nodes, 1234);
    m->index = std::move(*WalkIndex::Build(m->world.graph));
    std::mt19937_64 rng(5);
    testing::QueryNoise n;
    n.missing = 0.3;
    n.false_rate = 0.2;
    n.position_sigma_m = 0.2;
    n.heading_sigma_deg = 5;
    for (int k = 0; k < 64; ++k) m->queries.push_back(testing::MakeQuery(m->world, rng, n));
  }
  return *m;
}

void Report(benchmark::State& state, const Map& m, double postings, double verified, double right, double n) {
  state.counters["postings_read"] = postings / n;
  state.counters["candidates_verified"] = verified / n;
  state.counters["success"] = right / n;
  state.counters["graph_bytes_per_node"] = static_cast<double>(m.world.graph.ApproxBytes()) / m.world.graph.node_count();
  state.counters["index_bytes_per_node"] = static_cast<double>(m.index.ApproxBytes()) / m.world.graph.node_count();
}

// CPU time of this thread, ms (the machine is shared: wall time is not the
// cost of a query).
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

void Run(benchmark::State& state, const PlaceRecognizer& r, const Map& m, const LocalizeOptions& o) {
  double postings = 0, verified = 0, right = 0, n = 0;
  std::size_t k = 0;
  std::vector<double> cpu_ms;
  for (auto _ : state) {
    const testing::QuerySample& s = m.queries[k++ % m.queries.size()];
    const double t0 = ThreadCpuMs();
    Result<LocalizationResult> res = r.Localize(s.query, o);
    cpu_ms.push_back(ThreadCpuMs() - t0);
    benchmark::DoNotOptimize(res);
    if (std::getenv("BENCH_LOC_TRACE")) {
      std::fprintf(stderr, "query %zu: %.2f ms cpu, %zu postings, %zu verified, status %d\n", (k - 1) % m.queries.size(),
                   cpu_ms.back(), static_cast<std::size_t>(res->postings_read),
                   static_cast<std::size_t>(res->candidates_verified), static_cast<int>(res->status));
    }
    postings += static_cast<double>(res->postings_read);
    verified += static_cast<double>(res->candidates_verified);
    // Right: the robot within 2 m of the truth relative to the answer's
    // anchor (the same test as against the layout when one is published,
    // and one that holds in the frame of a solved component when none is).
    if (res->status == LocalizationStatus::kLocalized &&
        (res->anchor_p_robot - testing::TruthRelativeTo(m.world, s, res->anchor)).norm() <= 2.0) {
      right += 1;
    }
    n += 1;
  }
  Report(state, m, postings, verified, right, n);
  // Per-query CPU percentiles (nearest rank) over the iterations run.
  std::sort(cpu_ms.begin(), cpu_ms.end());
  auto pct = [&](double p) {
    if (cpu_ms.empty()) return 0.0;
    const auto i = static_cast<std::size_t>(std::ceil(p * static_cast<double>(cpu_ms.size()))) - 1;
    return cpu_ms[std::min(i, cpu_ms.size() - 1)];
  };
  state.counters["cpu_ms_p50"] = pct(0.50);
  state.counters["cpu_ms_p99"] = pct(0.99);
}

void BM_OursHeading(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  Localizer loc(m.world.graph, m.index, &m.world.layout);
  Run(state, loc, m, LocalizeOptions{});
}
// As the server runs it with its published component frames current
// (api/layout_publisher.h): regions cut from them, answers placed in them.
void BM_OursFrames(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  static std::map<long, ComponentFrames> cache;
  auto it = cache.find(state.range(0));
  if (it == cache.end()) {
    Result<ComponentFrames> solved = SolveComponentFrames(m.world.graph);
    if (!solved.ok()) return state.SkipWithError("frames not solved");
    it = cache.emplace(state.range(0), std::move(*solved)).first;
  }
  Localizer loc(m.world.graph, m.index, &it->second);
  Run(state, loc, m, LocalizeOptions{});
}
// As the server runs it before any frames are published (or with
// --layout-refresh-ms 0, and before the tenth session always): every
// candidate region is solved around its seed and an answer solves its
// anchor's whole component to place the robot in that component's frame —
// O(component) per answer (RandomWorld is one component).
void BM_OursNoLayout(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  Localizer loc(m.world.graph, m.index);
  Run(state, loc, m, LocalizeOptions{});
}
void BM_OursHeadingWithheld(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  Localizer loc(m.world.graph, m.index, &m.world.layout);
  LocalizeOptions o;
  o.heading_known = false;
  Run(state, loc, m, o);
}
void BM_XView(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  static std::map<long, std::unique_ptr<baselines::XView>> cache;
  auto& r = cache[state.range(0)];
  if (!r) r = std::make_unique<baselines::XView>(m.world.graph, m.world.layout);
  LocalizeOptions o;
  o.heading_known = false;
  Run(state, *r, m, o);
  state.counters["baseline_bytes_per_node"] = static_cast<double>(r->ApproxBytes()) / m.world.graph.node_count();
}
void BM_SemanticHistogram(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  static std::map<long, std::unique_ptr<baselines::SemanticHistogram>> cache;
  auto& r = cache[state.range(0)];
  if (!r) r = std::make_unique<baselines::SemanticHistogram>(m.world.graph, m.world.layout);
  LocalizeOptions o;
  o.heading_known = false;
  Run(state, *r, m, o);
  state.counters["baseline_bytes_per_node"] = static_cast<double>(r->ApproxBytes()) / m.world.graph.node_count();
}
// Descriptor extraction alone: the query's walks (both lengths).
void BM_QueryDescriptors(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  std::size_t k = 0, walks = 0;
  for (auto _ : state) {
    const testing::QuerySample& s = m.queries[k++ % m.queries.size()];
    WalkGraph g = WalkGraph::FromQuery(s.query);
    for (const WalkOptions& wo : DescriptorWalkOptions(m.index.options()))
      for (int i = 0; i < static_cast<int>(s.query.size()); ++i) walks += EnumerateWalks(g, i, wo).size();
  }
  benchmark::DoNotOptimize(walks);
}

// Publishing a snapshot copies the walk index (api/map_runtime): the cost
// of one copy of the whole index.
void BM_IndexCopy(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    WalkIndex copy = m.index;
    benchmark::DoNotOptimize(copy);
  }
  state.counters["index_bytes_per_node"] = static_cast<double>(m.index.ApproxBytes()) / m.world.graph.node_count();
}
// The writer's cycle: one new node joined to two map nodes, the incremental
// update, then the copy published with the snapshot (update and copy timed
// apart: copy_us is the publishing cost).
void BM_IndexUpdateAndCopy(benchmark::State& state) {
  Map& m = MapOf(static_cast<int>(state.range(0)));
  Graph graph = m.world.graph;  // copy-on-write: the other cases keep theirs
  WalkIndex index = m.index;
  std::mt19937_64 rng(9);
  std::uniform_int_distribution<std::size_t> pick(0, m.world.ids.size() - 1);
  double copy_us = 0, update_us = 0, n = 0;
  for (auto _ : state) {
    const NodeId a = m.world.ids[pick(rng)];
    std::vector<NodeId> nbrs = graph.Neighbours(a);
    Node node;
    node.class_id = ClassId{static_cast<std::int32_t>(pick(rng) % 10)};
    const NodeId added = graph.AddNode(node);
    (void)graph.SetEdge(Edge{a, added, {1.0, 0.5, 0}, Eigen::Matrix3d::Identity() * 0.01, 1, 0});
    std::vector<NodeId> changed{added, a};
    if (!nbrs.empty()) {
      (void)graph.SetEdge(Edge{nbrs.front(), added, {-0.5, 1.0, 0}, Eigen::Matrix3d::Identity() * 0.01, 1, 0});
      changed.push_back(nbrs.front());
    }
    const double t0 = ThreadCpuMs();
    (void)index.Update(graph, changed);
    const double t1 = ThreadCpuMs();
    auto published = std::make_shared<const WalkIndex>(index);
    const double t2 = ThreadCpuMs();
    benchmark::DoNotOptimize(published);
    update_us += (t1 - t0) * 1e3;
    copy_us += (t2 - t1) * 1e3;
    n += 1;
  }
  state.counters["update_cpu_us"] = update_us / n;
  state.counters["copy_cpu_us"] = copy_us / n;
}

void Sizes(benchmark::internal::Benchmark* b) {
  const char* full = std::getenv("BENCH_LOC_FULL");
  b->Arg(1000)->Arg(10000);
  if (full && std::string(full) == "1") b->Arg(100000);
  if (full && std::string(full) == "1m") b->Arg(100000)->Arg(1000000);
  b->Unit(benchmark::kMillisecond);
}

// Every one of the 64 fixed queries exactly once (BENCH_LOC_QUERIES to run
// fewer): the same work in every run, so p99 is over the same queries and a
// callgrind run of it counts the same instructions each time.
void FixedQueries(benchmark::internal::Benchmark* b) {
  Sizes(b);
  const char* q = std::getenv("BENCH_LOC_QUERIES");
  b->Iterations(q ? std::max(1, std::atoi(q)) : 64);
}
void BM_OursFixed(benchmark::State& state) { BM_OursHeading(state); }
void BM_OursFixedWithheld(benchmark::State& state) { BM_OursHeadingWithheld(state); }

BENCHMARK(BM_QueryDescriptors)->Apply(Sizes);
BENCHMARK(BM_OursFixed)->Apply(FixedQueries);
BENCHMARK(BM_OursFixedWithheld)->Apply(FixedQueries);
BENCHMARK(BM_OursHeading)->Apply(Sizes);
// 1k and 10k only: past that each answer's component solve is the whole run.
BENCHMARK(BM_OursNoLayout)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursFrames)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursHeadingWithheld)->Apply(Sizes);
BENCHMARK(BM_XView)->Apply(Sizes);
BENCHMARK(BM_SemanticHistogram)->Apply(Sizes);
BENCHMARK(BM_IndexCopy)->Apply(Sizes);
BENCHMARK(BM_IndexUpdateAndCopy)->Apply(Sizes);

}  // namespace

BENCHMARK_MAIN();
