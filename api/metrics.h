#pragma once
// Prometheus metrics of the service (DESIGN §6 "/metrics"): a prometheus-cpp
// core registry owned by the App (no process-wide instance), served as text
// on our own route GET /metrics. The registry sits behind a pimpl so that
// prometheus-cpp headers stay in api/metrics.cc.
//
//   oltsm_frames_received_total{map}                 frames committed or answered duplicate
//   oltsm_frames_applied_total{map}                  frames mapped (not duplicates)
//   oltsm_frames_duplicate_total{map}                repeated (robot, boot_id, seq)
//   oltsm_loop_closure_checks_total{map}             frames whose mapping asked a loop-closure query
//                                                    (each is a localizer query, answered on the
//                                                    map's place worker: api/place_worker.h)
//   oltsm_relocalization_queries_total{map}          frames whose mapping asked a relocalization query
//                                                    (a NEW/LOST session; on the strand, or on the
//                                                    place worker with --async-relocalization)
//   oltsm_localizations_total{map,status}            localized / ambiguous / not_localized
//   oltsm_http_request_duration_seconds{route,method,map,code}   histogram (code: 2xx, 4xx, 5xx)
//   oltsm_frame_stage_seconds{map,stage}             histogram of where a committed request of frames
//                                                    spent its time: queue, map, write, sync, ack
//                                                    (api/map_runtime.h FrameStages)
//   oltsm_map_revision{map}, oltsm_map_nodes{map}, oltsm_map_edges{map}, oltsm_map_robots{map}
//                                                    gauges, set from the snapshots at each scrape
//   oltsm_map_admission_refuse_fraction{map}, oltsm_map_admission_refused_frames{map},
//   oltsm_map_admission_delay_seconds{map},
//   oltsm_map_queued_frames{map}, oltsm_map_shedding{map},
//   oltsm_map_shed_episodes{map}                     gauges of admission, set at each scrape
//   oltsm_io_loop_lag_seconds, oltsm_io_loop_lag_max_seconds
//                                                    the I/O threads' event-loop lag (api/loop_lag.h):
//                                                    its 0.75 quantile over the last 100 ms and its
//                                                    maximum over the last second, at each scrape
//   oltsm_localize_thread_nice                       nice value of the localize threads (−10, or 0
//                                                    when raising priorities is not permitted)
//
// Label values are bounded: at most kMaxMapLabels distinct maps, later ones
// count under map="_other"; routes are the route table's patterns.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "api/loop_lag.h"
#include "api/map_runtime.h"
#include "core/place_recognizer.h"

namespace oltsm::api {

inline constexpr std::size_t kMaxMapLabels = 256;

// Thread-safe: every method may be called from any thread.
class ServiceMetrics {
 public:
  ServiceMetrics();
  ~ServiceMetrics();
  ServiceMetrics(const ServiceMetrics&) = delete;
  ServiceMetrics& operator=(const ServiceMetrics&) = delete;

  // Adds to the frame counters of `map`.
  void CountFrames(const std::string& map, std::size_t received, std::size_t applied, std::size_t duplicates,
                   std::size_t loop_closure_checks = 0, std::size_t relocalization_queries = 0);
  // Counts one localization answer of `map` with `status` ("localized", ...).
  void CountLocalization(const std::string& map, const std::string& status);
  // Observes one localization answer's server time: waiting for the
  // localize thread, and matching.
  void ObserveLocalization(const std::string& map, double queued_seconds, double compute_seconds);
  // Observes where one committed request of frames spent its time
  // (FrameStages: queue, map, write, sync, ack).
  void ObserveFrameStages(const std::string& map, const FrameStages& stages);
  // Observes one answered request: `route` is the route table's pattern
  // ("/v1/maps/{map}/frames"), `map` the {map} parameter or "" (give "" for
  // a 404 so unknown names never become labels), `seconds` from arrival to
  // the answer.
  void ObserveRequest(const std::string& route, const std::string& method, const std::string& map, int http_status,
                      double seconds);
  // Sets the per-map gauges (called at each scrape from the snapshots).
  void SetMapGauges(const std::string& map, std::int64_t revision, std::int64_t nodes, std::int64_t edges,
                    std::int64_t robots);
  // Sets the per-map gauges of the published component frames.
  void SetLayoutGauges(const std::string& map, std::int64_t revision, std::size_t solves,
                       double last_solve_seconds);
  // Sets the per-map gauges of admission: the share of frames refused now
  // (admission by sojourn), those it refused since the map was opened, the
  // delay d_q (api/admission.h) it last saw, the frames queued for the
  // map's strand, whether it sheds its background work and how often it began to.
  void SetAdmissionGauges(const std::string& map, double refuse_fraction, std::uint64_t refused,
                          double delay_ms, std::size_t queued_frames, bool shedding = false,
                          std::uint64_t shed_episodes = 0);
  // Sets the event-loop lag gauges (api/loop_lag.h) from `lag`, as of `now`.
  void SetLoopLag(const LoopLag& lag, std::chrono::steady_clock::time_point now);
  // Sets the nice value the localize threads run at (App::localize_nice).
  void SetLocalizeNice(int nice);
  // The Prometheus text exposition (format 0.0.4) of everything above.
  std::string Text() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The hooks the handlers call (one line each; see docs/API.md "Metrics"):
// after frames (a request, or a stream message) are answered with their
// outcomes,
void RecordFrames(ServiceMetrics& metrics, const std::string& map, const std::vector<FrameOutcome>& outcomes);
// after a localization answer (with its time queued and matching),
void RecordLocalization(ServiceMetrics& metrics, const std::string& map, core::LocalizationStatus status,
                        double queued_seconds, double compute_seconds);
// and when any routed request is answered.
void RecordRequest(ServiceMetrics& metrics, const std::string& route, const std::string& method,
                   const std::string& map, int http_status, double seconds);

// The content type of Text(): "text/plain; version=0.0.4; charset=utf-8".
const char* MetricsContentType();

}  // namespace oltsm::api
