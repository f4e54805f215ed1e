#pragma once
// The evaluation of DESIGN §7, in process: maps the base session with the
// core Mapper, then localizes one query window every 1 m of travel of each
// session with this method (heading known, and heading withheld) and both
// baselines on the SAME query graphs, scoring each answer against the truth.
//
// Order, which the tests hold it to:
//   1. the base session is read and mapped; nodes are tied to true objects
//      by the mapping ground truth (detections' object ids) and each
//      component is aligned to the world with them (alignment.h);
//   2. every method localizes the base session's own windows and its
//      operating threshold is fixed (scoring.h: precision ≥ 0.95) — before
//      any query session is read;
//   3. each query session is read and scored at those thresholds.
// Nothing is tuned on a query session.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "clients/eval/alignment.h"
#include "clients/eval/eval_dataset.h"
#include "clients/eval/scoring.h"
#include "core/place_recognizer.h"
#include "core/status.h"

namespace oltsm::eval {

// Methods, in report order.
inline constexpr const char* kOurs = "oltsm";
inline constexpr const char* kOursNoHeading = "oltsm_heading_withheld";
inline constexpr const char* kXView = "xview";
inline constexpr const char* kHistogram = "histogram";

struct EvalOptions {
  std::string base;                  // the mapping session
  std::vector<std::string> queries;  // sessions localized against it
  double success_radius_m = 2.0;     // correct = within this (TUM: 0.3)
  double query_spacing_m = 1.0;      // one window every 1 m of travel
  double window_m = 5.0;             // a window holds the last 5 m of travel ...
  int window_max_frames = 64;        // ... and at most 64 frames (the API limit)
  int min_mapped_objects = 3;        // "place in the map": ≥ 3 mapped true objects seen
  double target_precision = 0.95;    // operating point on the base session
  std::uint64_t seed = 7;            // yaw of the heading-withheld queries
  bool baselines = true;
  // The base session is mapped with loop closure (a LocalizerPlaceMatcher),
  // as the server maps by default; false = no place matcher (the server's
  // --no-loop-closure).
  bool loop_closure = true;
  int max_queries_per_session = 0;   // 0 = every window (tests use fewer)
  std::string machine;               // free text for the report
};

// The success radius of a dataset: 0.3 m for TUM fr2/desk, else 2 m.
double SuccessRadiusFor(const std::string& world);

// The windows of a session: [first, last] frame indices; a window ends at
// each 1 m of travel (truth positions) and reaches back window_m of travel,
// at most window_max_frames frames.
struct Window {
  std::size_t first = 0;
  std::size_t last = 0;
};
std::vector<Window> QueryWindows(const SessionData& session, const EvalOptions& options);

// One method's answer to one query.
struct QueryOutcome {
  std::size_t window_last = 0;   // frame index of the query time
  core::LocalizationStatus status = core::LocalizationStatus::kNotLocalized;
  double score = 0.0;
  bool in_map = false;
  bool aligned = false;          // the answer's component had an alignment
  double error_m = -1.0;         // position error after alignment; −1 if none
  bool correct = false;
  double descriptor_ms = -1.0;   // −1 = not separately measurable
  double matching_ms = 0.0;      // −1 = not measured for this query
  double verification_ms = -1.0;
  double total_ms = 0.0;
};

struct SessionResult {
  std::vector<QueryOutcome> outcomes;
  std::vector<PrPoint> curve;
  double auc = 0.0;
  OperatingPoint op;                     // at the method's base threshold
  std::optional<double> median_error_m;  // over accepted answers at the threshold
  double median_descriptor_ms = -1.0, median_matching_ms = 0.0, median_verification_ms = -1.0,
         median_total_ms = 0.0;
};

struct MappingReport {
  std::int64_t frames = 0;
  std::int64_t nodes = 0;
  std::int64_t edges = 0;
  std::int64_t components = 0;
  std::int64_t true_objects = 0;   // static objects detected in the base session
  double node_precision = 0.0;     // nodes tied to a true object of their class
  double object_recall = 0.0;      // true objects with ≥ 1 node
  double duplicate_rate = 0.0;     // extra nodes of an already covered object / tied nodes
  double layout_rmse_m = 0.0;      // tied nodes after per-component alignment
  std::optional<std::int64_t> map_bytes;  // SQLite file: only with a server (not in process)
  std::int64_t memory_bytes = 0;   // graph + walk index, approximate heap bytes
  std::int64_t export_bytes = 0;   // compact JSON export of nodes and edges
  std::int64_t grid_bytes = 0;     // bounding box + 1 m at 5 cm, 1 byte per cell
  std::optional<std::int64_t> grid_png_bytes;  // filled by tests/eval/run.sh when measured
  double mapping_ms_per_frame = 0.0;
};

// `oltsm eval --server`: where ours ran and the map the server built.
struct ServerRun {
  std::string url;
  std::string map;        // the temporary map (deleted afterwards)
  MappingReport mapping;  // the server's map, tied and aligned as in process
};

struct EvalReport {
  std::string dataset;
  std::int64_t seed = 0;
  std::string base;
  std::string machine;
  double success_radius_m = 2.0;
  MappingReport mapping;
  std::vector<std::string> methods;
  std::map<std::string, core::ParameterList> parameters;
  std::map<std::string, Calibration> calibration;          // per method, base session only
  std::map<std::string, SessionResult> base_windows;       // per method: the calibration windows
  std::map<std::string, std::map<std::string, SessionResult>> localization;  // method → session
  std::vector<std::string> queries;                        // session names, in order
  std::optional<ServerRun> server;                         // set when ours ran through a server
  // What the run did, in order ("load:LH0", "calibrated", "load:LH1", ...).
  std::vector<std::string> trace;
};

// Runs steps 1–3. Errors from reading or mapping the base session pass
// through; a query session that cannot be read is an error too.
[[nodiscard]] core::Result<EvalReport> RunEvaluation(const WorldTruth& world, SessionSource& sessions,
                                                     const EvalOptions& options);

class RemoteOurs;  // remote.h
// The same with ours (heading known and withheld) answered by `remote`: the
// base session is also mapped there (step 1 on the server, its nodes tied and
// aligned by the same rule), and ours' queries — the same query graphs as in
// process — go to the server; "place in the map" for ours is judged against
// the server's map. The baselines run in process on the same windows.
// `mapping` stays the in-process map's (the baselines'); the server's is in
// `server`. The caller cleans up the remote map.
[[nodiscard]] core::Result<EvalReport> RunEvaluation(const WorldTruth& world, SessionSource& sessions,
                                                     const EvalOptions& options, RemoteOurs* remote);

}  // namespace oltsm::eval
