#pragma once
// The evaluation's outputs: report.json in the fixed layout of issue 10,
// its layout check, and the PR curves as an SVG (one panel per session, all
// methods; like the paper's Fig. 13).
//
// report.json:
//   {"dataset", "seed", "base", "machine",
//    "mapping": {"nodes", "true_objects", "node_precision", "object_recall", "duplicate_rate",
//                "layout_rmse_m", "map_bytes", "export_bytes", "grid_bytes", "grid_png_bytes", ...},
//    "localization": {METHOD: {SESSION: {"auc", "success_rate", "median_position_error_m", "queries",
//                                        "timing_ms": {"descriptor", "matching", "verification"}, ...}}},
//    "parameters": {METHOD: {NAME: VALUE, ..., "threshold", ...}}}
// METHOD ∈ oltsm, oltsm_heading_withheld, xview, histogram. A number that was
// not measured is null (map_bytes in process; a median with no answer).

#include <nlohmann/json.hpp>
#include <string>

#include "clients/eval/evaluation.h"
#include "core/status.h"

namespace oltsm::eval {

nlohmann::json ReportToJson(const EvalReport& report);

// OK if `report` has the fixed layout (every required key with its type:
// numbers, or null where a value may be unmeasured); InvalidArgument naming
// the first offending JSON pointer otherwise.
core::Status ValidateReportLayout(const nlohmann::json& report);

// The PR curves, one panel per query session, one polyline per method.
std::string PrCurvesSvg(const EvalReport& report);

// "<cpu model>, <n> hardware threads" from /proc/cpuinfo when readable.
std::string MachineDescription();

}  // namespace oltsm::eval
