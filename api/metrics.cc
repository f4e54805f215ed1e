#include "api/metrics.h"

#include <array>
#include <map>
#include <mutex>
#include <prometheus/counter.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>
#include <set>

namespace oltsm::api {

struct ServiceMetrics::Impl {
  prometheus::Registry registry;
  prometheus::Family<prometheus::Counter>& frames_received =
      prometheus::BuildCounter()
          .Name("oltsm_frames_received_total")
          .Help("Frames answered (committed or duplicate), per map")
          .Register(registry);
  prometheus::Family<prometheus::Counter>& frames_applied =
      prometheus::BuildCounter().Name("oltsm_frames_applied_total").Help("Frames mapped, per map").Register(registry);
  prometheus::Family<prometheus::Counter>& frames_duplicate =
      prometheus::BuildCounter()
          .Name("oltsm_frames_duplicate_total")
          .Help("Frames answered duplicate: true (repeated robot, boot_id, seq), per map")
          .Register(registry);
  prometheus::Family<prometheus::Counter>& loop_closure_checks =
      prometheus::BuildCounter()
          .Name("oltsm_loop_closure_checks_total")
          .Help("Frames whose mapping asked a loop-closure query (answered off the writer strand), per map")
          .Register(registry);
  prometheus::Family<prometheus::Counter>& relocalization_queries =
      prometheus::BuildCounter()
          .Name("oltsm_relocalization_queries_total")
          .Help("Frames whose mapping asked a relocalization query (a NEW or LOST session), per map")
          .Register(registry);
  prometheus::Family<prometheus::Counter>& localizations =
      prometheus::BuildCounter()
          .Name("oltsm_localizations_total")
          .Help("Localization answers by status, per map")
          .Register(registry);
  prometheus::Family<prometheus::Histogram>& localization_stages =
      prometheus::BuildHistogram()
          .Name("oltsm_localization_stage_seconds")
          .Help("Where a localization answer's server time went: queued (waiting for the localize thread) and "
                "compute (matching), per map")
          .Register(registry);
  prometheus::Family<prometheus::Histogram>& frame_stages =
      prometheus::BuildHistogram()
          .Name("oltsm_frame_stage_seconds")
          .Help("Where a committed request of frames spent its time from admission to its answer, per map: queue "
                "(waiting for the map's strand), map (the strand's mapping), write (the writer's queue and append), "
                "sync (the WAL sync's share), ack (durable until the answer is handed back)")
          .Register(registry);
  prometheus::Family<prometheus::Histogram>& latency =
      prometheus::BuildHistogram()
          .Name("oltsm_http_request_duration_seconds")
          .Help("Time from a routed request's arrival to its answer, per route, method, map and status class")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& revision =
      prometheus::BuildGauge().Name("oltsm_map_revision").Help("Committed revision of the map").Register(registry);
  prometheus::Family<prometheus::Gauge>& nodes =
      prometheus::BuildGauge().Name("oltsm_map_nodes").Help("Live nodes of the map").Register(registry);
  prometheus::Family<prometheus::Gauge>& edges =
      prometheus::BuildGauge().Name("oltsm_map_edges").Help("Live edges of the map").Register(registry);
  prometheus::Family<prometheus::Gauge>& robots =
      prometheus::BuildGauge().Name("oltsm_map_robots").Help("Robots known to the map").Register(registry);
  prometheus::Family<prometheus::Gauge>& layout_revision =
      prometheus::BuildGauge()
          .Name("oltsm_map_layout_revision")
          .Help("Revision of the published component frames answers are placed in (0: none yet)")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& layout_solves =
      prometheus::BuildGauge()
          .Name("oltsm_map_layout_solves")
          .Help("Background solves of the component frames since the map was opened")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& layout_solve_seconds =
      prometheus::BuildGauge()
          .Name("oltsm_map_layout_solve_seconds")
          .Help("Time the last background solve of the component frames took")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& admission_refuse_fraction =
      prometheus::BuildGauge()
          .Name("oltsm_map_admission_refuse_fraction")
          .Help("Share of offered frames admission by sojourn refuses now (0 when off or below capacity)")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& admission_refused =
      prometheus::BuildGauge()
          .Name("oltsm_map_admission_refused_frames")
          .Help("Requests of frames admission by sojourn refused (503) since the map was opened")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& admission_delay =
      prometheus::BuildGauge()
          .Name("oltsm_map_admission_delay_seconds")
          .Help("The --admission-quantile (0.75) of the time from admission to durable commit, less the wait on the "
                "WAL sync and the strand's own mapping, over the requests committed in the last 100 ms interval that "
                "had any (what --admission-target-ms is compared with)")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& queued_frames =
      prometheus::BuildGauge()
          .Name("oltsm_map_queued_frames")
          .Help("Frames admitted and waiting for the map's strand")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& shedding =
      prometheus::BuildGauge()
          .Name("oltsm_map_shedding")
          .Help("1 while the map sheds its background work (index rounds and loop-closure checks spaced out) after "
                "refusing frames past capacity, else 0")
          .Register(registry);
  prometheus::Family<prometheus::Gauge>& shed_episodes =
      prometheus::BuildGauge()
          .Name("oltsm_map_shed_episodes")
          .Help("Times the map began to shed its background work since it was opened")
          .Register(registry);
  prometheus::Gauge& loop_lag = prometheus::BuildGauge()
                                    .Name("oltsm_io_loop_lag_seconds")
                                    .Help("0.75 quantile of how late the I/O threads ran a handler that was due, over "
                                          "the last 100 ms (their event-loop probe)")
                                    .Register(registry)
                                    .Add({});
  prometheus::Gauge& loop_lag_max = prometheus::BuildGauge()
                                        .Name("oltsm_io_loop_lag_max_seconds")
                                        .Help("Longest the I/O threads ran a due handler late over the last second")
                                        .Register(registry)
                                        .Add({});
  prometheus::Gauge& localize_nice = prometheus::BuildGauge()
                                         .Name("oltsm_localize_thread_nice")
                                         .Help("Nice value the localize threads run at (-10, or 0 when raising "
                                               "priorities is not permitted)")
                                         .Register(registry)
                                         .Add({});

  std::mutex maps_mutex;  // guards maps (the bounded set of map label values)
  std::set<std::string> maps;

  // The label value for `map`: itself while fewer than kMaxMapLabels maps
  // have been seen, else "_other" (a deleted-and-recreated name keeps its slot).
  std::string MapLabel(const std::string& map) {
    std::lock_guard lock(maps_mutex);
    if (maps.count(map)) return map;
    if (maps.size() >= kMaxMapLabels) return "_other";
    maps.insert(map);
    return map;
  }

  // The five stage histograms of each map label, made once: a commit
  // observes all five on the WAL sync's thread, ahead of its answer.
  using StageSet = std::array<prometheus::Histogram*, 5>;  // queue, map, write, sync, ack
  std::mutex stages_mutex;  // guards stage_sets
  std::map<std::string, StageSet> stage_sets;
  StageSet& StagesOf(const std::string& map, const prometheus::Histogram::BucketBoundaries& buckets) {
    const std::string label = MapLabel(map);
    std::lock_guard lock(stages_mutex);
    auto [it, added] = stage_sets.try_emplace(label);
    if (added) {
      const char* names[] = {"queue", "map", "write", "sync", "ack"};
      for (std::size_t k = 0; k < it->second.size(); ++k) {
        it->second[k] = &frame_stages.Add({{"map", label}, {"stage", names[k]}}, buckets);
      }
    }
    return it->second;
  }
};

namespace {

const prometheus::Histogram::BucketBoundaries& LatencyBuckets() {
  static const prometheus::Histogram::BucketBoundaries buckets = {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05,
                                                                   0.1,    0.2,   0.5,   1.0,   2.0,  5.0};
  return buckets;
}

// Finer below a millisecond: a stage of a frame's commit is often tens of µs.
const prometheus::Histogram::BucketBoundaries& StageBuckets() {
  static const prometheus::Histogram::BucketBoundaries buckets = {0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005,
                                                                   0.01,   0.02,   0.05,   0.1,   0.2,   0.5, 1.0};
  return buckets;
}

std::string StatusClass(int status) { return std::to_string(status / 100) + "xx"; }

}  // namespace

ServiceMetrics::ServiceMetrics() : impl_(std::make_unique<Impl>()) {}
ServiceMetrics::~ServiceMetrics() = default;

void ServiceMetrics::CountFrames(const std::string& map, std::size_t received, std::size_t applied,
                                 std::size_t duplicates, std::size_t loop_closure_checks,
                                 std::size_t relocalization_queries) {
  const prometheus::Labels labels{{"map", impl_->MapLabel(map)}};
  impl_->frames_received.Add(labels).Increment(static_cast<double>(received));
  impl_->frames_applied.Add(labels).Increment(static_cast<double>(applied));
  impl_->frames_duplicate.Add(labels).Increment(static_cast<double>(duplicates));
  impl_->loop_closure_checks.Add(labels).Increment(static_cast<double>(loop_closure_checks));
  impl_->relocalization_queries.Add(labels).Increment(static_cast<double>(relocalization_queries));
}

void ServiceMetrics::CountLocalization(const std::string& map, const std::string& status) {
  impl_->localizations.Add({{"map", impl_->MapLabel(map)}, {"status", status}}).Increment();
}

void ServiceMetrics::ObserveLocalization(const std::string& map, double queued_seconds, double compute_seconds) {
  const std::string label = impl_->MapLabel(map);
  impl_->localization_stages.Add({{"map", label}, {"stage", "queued"}}, LatencyBuckets()).Observe(queued_seconds);
  impl_->localization_stages.Add({{"map", label}, {"stage", "compute"}}, LatencyBuckets()).Observe(compute_seconds);
}

void ServiceMetrics::ObserveFrameStages(const std::string& map, const FrameStages& stages) {
  Impl::StageSet& set = impl_->StagesOf(map, StageBuckets());
  const double ms[] = {stages.queue_ms, stages.map_ms, stages.write_ms, stages.sync_ms, stages.ack_ms};
  for (std::size_t k = 0; k < set.size(); ++k) set[k]->Observe(ms[k] / 1000.0);
}

void ServiceMetrics::ObserveRequest(const std::string& route, const std::string& method, const std::string& map,
                                    int http_status, double seconds) {
  impl_->latency
      .Add({{"route", route}, {"method", method}, {"map", map.empty() ? "" : impl_->MapLabel(map)},
            {"code", StatusClass(http_status)}},
           LatencyBuckets())
      .Observe(seconds);
}

void ServiceMetrics::SetMapGauges(const std::string& map, std::int64_t revision, std::int64_t nodes,
                                  std::int64_t edges, std::int64_t robots) {
  const prometheus::Labels labels{{"map", impl_->MapLabel(map)}};
  impl_->revision.Add(labels).Set(static_cast<double>(revision));
  impl_->nodes.Add(labels).Set(static_cast<double>(nodes));
  impl_->edges.Add(labels).Set(static_cast<double>(edges));
  impl_->robots.Add(labels).Set(static_cast<double>(robots));
}

void ServiceMetrics::SetLayoutGauges(const std::string& map, std::int64_t revision, std::size_t solves,
                                     double last_solve_seconds) {
  const prometheus::Labels labels{{"map", impl_->MapLabel(map)}};
  impl_->layout_revision.Add(labels).Set(static_cast<double>(revision));
  impl_->layout_solves.Add(labels).Set(static_cast<double>(solves));
  impl_->layout_solve_seconds.Add(labels).Set(last_solve_seconds);
}

void ServiceMetrics::SetAdmissionGauges(const std::string& map, double refuse_fraction, std::uint64_t refused,
                                        double delay_ms, std::size_t queued_frames, bool shedding,
                                        std::uint64_t shed_episodes) {
  const prometheus::Labels labels{{"map", impl_->MapLabel(map)}};
  impl_->admission_refuse_fraction.Add(labels).Set(refuse_fraction);
  impl_->admission_refused.Add(labels).Set(static_cast<double>(refused));
  impl_->admission_delay.Add(labels).Set(delay_ms / 1000.0);
  impl_->queued_frames.Add(labels).Set(static_cast<double>(queued_frames));
  impl_->shedding.Add(labels).Set(shedding ? 1.0 : 0.0);
  impl_->shed_episodes.Add(labels).Set(static_cast<double>(shed_episodes));
}

void ServiceMetrics::SetLoopLag(const LoopLag& lag, std::chrono::steady_clock::time_point now) {
  using std::chrono::milliseconds;
  impl_->loop_lag.Set(lag.Between(now - milliseconds(100), now, 0.75).quantile_ms / 1000.0);
  impl_->loop_lag_max.Set(lag.Between(now - milliseconds(1000), now, 1.0).max_ms / 1000.0);
}

void ServiceMetrics::SetLocalizeNice(int nice) { impl_->localize_nice.Set(nice); }

std::string ServiceMetrics::Text() const {
  prometheus::TextSerializer serializer;
  return serializer.Serialize(impl_->registry.Collect());
}

void RecordFrames(ServiceMetrics& metrics, const std::string& map, const std::vector<FrameOutcome>& outcomes) {
  std::size_t duplicates = 0, checks = 0, relocalizations = 0;
  for (const FrameOutcome& o : outcomes) {
    duplicates += o.duplicate ? 1 : 0;
    checks += o.result && o.result->loop_closure_checked ? 1 : 0;
    relocalizations += o.result && o.result->relocalization_queried ? 1 : 0;
  }
  metrics.CountFrames(map, outcomes.size(), outcomes.size() - duplicates, duplicates, checks, relocalizations);
}

void RecordLocalization(ServiceMetrics& metrics, const std::string& map, core::LocalizationStatus status,
                        double queued_seconds, double compute_seconds) {
  metrics.CountLocalization(map, core::LocalizationStatusName(status));
  metrics.ObserveLocalization(map, queued_seconds, compute_seconds);
}

void RecordRequest(ServiceMetrics& metrics, const std::string& route, const std::string& method,
                   const std::string& map, int http_status, double seconds) {
  metrics.ObserveRequest(route, method, http_status == 404 ? "" : map, http_status, seconds);
}

const char* MetricsContentType() { return "text/plain; version=0.0.4; charset=utf-8"; }

}  // namespace oltsm::api
