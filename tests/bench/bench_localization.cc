// Localization benchmark (DESIGN §5, §8): descriptor extraction and matching
// per query against maps of 1k/10k/100k(/1M) nodes, ours beside X-View and
// Guo et al. on the same queries; index bytes per node, postings read and
// candidates verified per query as counters.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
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
    postings += static_cast<double>(res->postings_read);
    verified += static_cast<double>(res->candidates_verified);
    if (res->status == LocalizationStatus::kLocalized &&
        (res->position - testing::TruthInLayout(m.world, s, res->anchor)).norm() <= 2.0) {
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

void Sizes(benchmark::internal::Benchmark* b) {
  const char* full = std::getenv("BENCH_LOC_FULL");
  b->Arg(1000)->Arg(10000);
  if (full && std::string(full) == "1") b->Arg(100000);
  if (full && std::string(full) == "1m") b->Arg(100000)->Arg(1000000);
  b->Unit(benchmark::kMillisecond);
}

BENCHMARK(BM_QueryDescriptors)->Apply(Sizes);
BENCHMARK(BM_OursHeading)->Apply(Sizes);
BENCHMARK(BM_OursHeadingWithheld)->Apply(Sizes);
BENCHMARK(BM_XView)->Apply(Sizes);
BENCHMARK(BM_SemanticHistogram)->Apply(Sizes);

}  // namespace

BENCHMARK_MAIN();
