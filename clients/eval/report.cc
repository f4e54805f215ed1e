#include "clients/eval/report.h"

#include <fmt/format.h>

#include <fstream>
#include <thread>

namespace oltsm::eval {
namespace {

using nlohmann::json;

json NumberOrNull(double v) { return v < 0 ? json(nullptr) : json(v); }

json SessionJson(const SessionResult& r, double threshold) {
  json curve = json::array();
  for (const PrPoint& p : r.curve) curve.push_back({p.threshold, p.precision, p.recall});
  json out = {
      {"auc", r.auc},
      {"success_rate", r.op.recall},
      {"median_position_error_m", r.median_error_m ? json(*r.median_error_m) : json(nullptr)},
      {"queries", r.outcomes.size()},
      {"queries_in_map", r.op.in_map},
      {"accepted", r.op.accepted},
      {"correct_accepted", r.op.correct},
      {"precision_at_threshold", r.op.accepted > 0 ? json(r.op.precision) : json(nullptr)},
      {"threshold", std::isfinite(threshold) ? json(threshold) : json(nullptr)},
      {"timing_ms",
       {{"descriptor", NumberOrNull(r.median_descriptor_ms)},
        {"matching", NumberOrNull(r.median_matching_ms)},
        {"verification", NumberOrNull(r.median_verification_ms)},
        {"total", r.median_total_ms}}},
      {"pr_curve", curve},
  };
  int localized = 0, ambiguous = 0;
  // Every window's answer, so that a loss can be read window by window.
  json windows = json::array();
  for (const QueryOutcome& o : r.outcomes) {
    localized += o.status == core::LocalizationStatus::kLocalized;
    ambiguous += o.status == core::LocalizationStatus::kAmbiguous;
    windows.push_back({{"frame", o.window_last},
                       {"status", core::LocalizationStatusName(o.status)},
                       {"score", o.score},
                       {"in_map", o.in_map},
                       {"error_m", NumberOrNull(o.error_m)},
                       {"correct", o.correct}});
  }
  out["localized"] = localized;
  out["ambiguous"] = ambiguous;
  out["windows"] = windows;
  return out;
}

json MappingJson(const MappingReport& m) {
  return {
      {"frames", m.frames},
      {"nodes", m.nodes},
      {"edges", m.edges},
      {"components", m.components},
      {"true_objects", m.true_objects},
      {"node_precision", m.node_precision},
      {"object_recall", m.object_recall},
      {"duplicate_rate", m.duplicate_rate},
      {"layout_rmse_m", m.layout_rmse_m},
      {"map_bytes", m.map_bytes ? json(*m.map_bytes) : json(nullptr)},
      {"memory_bytes", m.memory_bytes},
      {"export_bytes", m.export_bytes},
      {"grid_bytes", m.grid_bytes},
      {"grid_png_bytes", m.grid_png_bytes ? json(*m.grid_png_bytes) : json(nullptr)},
      {"mapping_ms_per_frame", m.mapping_ms_per_frame},
  };
}

core::Status Require(const json& j, const std::string& pointer, const char* key, bool nullable) {
  if (!j.is_object() || !j.contains(key)) return core::InvalidArgument("missing", pointer + "/" + key);
  const json& v = j.at(key);
  if (v.is_number() || (nullable && v.is_null())) return core::Status::Ok();
  return core::InvalidArgument(nullable ? "must be a number or null" : "must be a number", pointer + "/" + key);
}

}  // namespace

json ReportToJson(const EvalReport& report) {
  const MappingReport& m = report.mapping;
  json out;
  out["dataset"] = report.dataset;
  out["seed"] = report.seed;
  out["base"] = report.base;
  out["machine"] = report.machine;
  out["mapping"] = MappingJson(m);
  json loc = json::object();
  json params = json::object();
  for (const std::string& method : report.methods) {
    const Calibration& c = report.calibration.at(method);
    json sessions = json::object();
    if (auto it = report.localization.find(method); it != report.localization.end()) {
      for (const std::string& s : report.queries) {
        if (auto r = it->second.find(s); r != it->second.end()) sessions[s] = SessionJson(r->second, c.threshold);
      }
    }
    loc[method] = sessions;
    json p = json::object();
    for (const auto& [k, v] : report.parameters.at(method)) p[k] = v;
    p["threshold"] = std::isfinite(c.threshold) ? json(c.threshold) : json(nullptr);
    p["threshold_target_precision"] = 0.95;
    p["threshold_target_met"] = c.target_met;
    p["threshold_chosen_on"] = report.base;
    p["base_precision"] = c.base.accepted > 0 ? json(c.base.precision) : json(nullptr);
    p["base_recall"] = c.base.recall;
    if (auto b = report.base_windows.find(method); b != report.base_windows.end()) {
      p["base_windows"] = b->second.outcomes.size();
      p["base_auc"] = b->second.auc;
    }
    params[method] = p;
  }
  // A method not run (`--no-baselines`) keeps its place in the fixed layout,
  // empty, and says so in its parameters.
  for (const char* method : {kOurs, kXView, kHistogram}) {
    if (!loc.contains(method)) {
      loc[method] = json::object();
      params[method] = {{"not_run", true}};
    }
  }
  out["localization"] = loc;
  out["parameters"] = params;
  out["success_radius_m"] = report.success_radius_m;
  if (report.server) {
    out["mode"] = "server";
    out["server"] = {
        {"url", report.server->url},
        {"map", report.server->map},
        {"ours", "oltsm and oltsm_heading_withheld answered by the server: base session replayed with POST "
                 "/v1/maps/{map}/frames, each window's query graph (the same graph as in process) sent to POST "
                 "/v1/maps/{map}/localize; scored against the server's map, tied and aligned by the same rule"},
        {"baselines", "xview and histogram in process on the same query graphs, against the in-process map "
                      "(\"mapping\")"},
        {"mapping", MappingJson(report.server->mapping)},
    };
    for (const char* method : {kOurs, kOursNoHeading}) {
      if (out["parameters"].contains(method)) out["parameters"][method]["answered_by"] = "server";
    }
  } else {
    out["mode"] = "in_process";
  }
  return out;
}

core::Status ValidateReportLayout(const json& r) {
  if (!r.is_object()) return core::InvalidArgument("report must be an object", "");
  if (!r.contains("dataset") || !r["dataset"].is_string()) return core::InvalidArgument("must be a string", "/dataset");
  if (!r.contains("base") || !r["base"].is_string()) return core::InvalidArgument("must be a string", "/base");
  if (!r.contains("machine") || !r["machine"].is_string()) return core::InvalidArgument("must be a string", "/machine");
  OLTSM_RETURN_IF_ERROR(Require(r, "", "seed", false));
  if (!r.contains("mapping") || !r["mapping"].is_object()) return core::InvalidArgument("must be an object", "/mapping");
  for (const char* k : {"nodes", "true_objects", "node_precision", "object_recall", "duplicate_rate", "layout_rmse_m",
                        "export_bytes", "grid_bytes"}) {
    OLTSM_RETURN_IF_ERROR(Require(r["mapping"], "/mapping", k, false));
  }
  for (const char* k : {"map_bytes", "grid_png_bytes"}) OLTSM_RETURN_IF_ERROR(Require(r["mapping"], "/mapping", k, true));
  // Server mode: the server's map has the mapping block's numbers too.
  if (r.contains("mode") && r["mode"] == "server") {
    if (!r.contains("server") || !r["server"].is_object() || !r["server"].contains("url") ||
        !r["server"]["url"].is_string()) {
      return core::InvalidArgument("must be an object with the server's url", "/server");
    }
    if (!r["server"].contains("mapping") || !r["server"]["mapping"].is_object()) {
      return core::InvalidArgument("must be an object", "/server/mapping");
    }
    for (const char* k : {"nodes", "true_objects", "node_precision", "object_recall", "duplicate_rate",
                          "layout_rmse_m", "export_bytes"}) {
      OLTSM_RETURN_IF_ERROR(Require(r["server"]["mapping"], "/server/mapping", k, false));
    }
    OLTSM_RETURN_IF_ERROR(Require(r["server"]["mapping"], "/server/mapping", "map_bytes", true));
  }
  for (const char* top : {"localization", "parameters"}) {
    if (!r.contains(top) || !r[top].is_object()) return core::InvalidArgument("must be an object", std::string("/") + top);
    for (const char* method : {kOurs, kXView, kHistogram}) {
      if (!r[top].contains(method) || !r[top][method].is_object()) {
        return core::InvalidArgument("must be an object", fmt::format("/{}/{}", top, method));
      }
    }
  }
  for (const auto& [method, sessions] : r["localization"].items()) {
    for (const auto& [session, s] : sessions.items()) {
      const std::string at = fmt::format("/localization/{}/{}", method, session);
      for (const char* k : {"auc", "success_rate", "queries"}) OLTSM_RETURN_IF_ERROR(Require(s, at, k, false));
      OLTSM_RETURN_IF_ERROR(Require(s, at, "median_position_error_m", true));
      if (!s.contains("timing_ms") || !s["timing_ms"].is_object()) return core::InvalidArgument("must be an object", at + "/timing_ms");
      for (const char* k : {"descriptor", "matching", "verification"}) {
        OLTSM_RETURN_IF_ERROR(Require(s["timing_ms"], at + "/timing_ms", k, true));
      }
      for (const char* k : {"auc", "success_rate"}) {
        const double v = s[k].get<double>();
        if (v < 0.0 || v > 1.0) return core::InvalidArgument("must be in [0, 1]", at + "/" + k);
      }
    }
  }
  return core::Status::Ok();
}

std::string PrCurvesSvg(const EvalReport& report) {
  static const char* kColours[] = {"#d62728", "#ff9896", "#1f77b4", "#2ca02c", "#9467bd"};
  const int panel = 260, margin = 40, cols = std::max<std::size_t>(1, std::min<std::size_t>(report.queries.size(), 4));
  const int rows = static_cast<int>((report.queries.size() + cols - 1) / cols);
  const int width = cols * (panel + margin) + margin, height = std::max(1, rows) * (panel + margin + 20) + 60;
  std::string svg = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" "
      "font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
      "<text x=\"{}\" y=\"18\" font-size=\"14\">{}: precision-recall per session (map: {})</text>\n",
      width, height, margin, report.dataset, report.base);
  for (std::size_t si = 0; si < report.queries.size(); ++si) {
    const std::string& s = report.queries[si];
    const int x0 = margin + static_cast<int>(si % cols) * (panel + margin);
    const int y0 = 40 + static_cast<int>(si / cols) * (panel + margin + 20);
    svg += fmt::format("<g><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#444\"/>\n", x0, y0,
                       panel, panel);
    svg += fmt::format("<text x=\"{}\" y=\"{}\">{}</text>\n", x0 + 4, y0 - 4, s);
    for (int t = 0; t <= 4; ++t) {
      const double f = t / 4.0;
      svg += fmt::format("<text x=\"{}\" y=\"{}\" fill=\"#666\">{:.2f}</text>", x0 + f * panel - 8, y0 + panel + 12, f);
      svg += fmt::format("<text x=\"{}\" y=\"{}\" fill=\"#666\">{:.2f}</text>\n", x0 - 30, y0 + (1 - f) * panel + 4, f);
    }
    svg += fmt::format("<text x=\"{}\" y=\"{}\" fill=\"#666\">recall</text>", x0 + panel / 2 - 15, y0 + panel + 26);
    for (std::size_t mi = 0; mi < report.methods.size(); ++mi) {
      const std::string& method = report.methods[mi];
      auto it = report.localization.find(method);
      if (it == report.localization.end() || !it->second.count(s)) continue;
      const SessionResult& r = it->second.at(s);
      // A step curve: precision holds until the next threshold's recall.
      std::string points = fmt::format("{:.1f},{:.1f} ", x0 + 0.0, y0 + 0.0);
      double last_recall = 0.0, last_precision = 1.0;
      for (const PrPoint& p : r.curve) {
        points += fmt::format("{:.1f},{:.1f} ", x0 + p.recall * panel, y0 + (1 - last_precision) * panel);
        points += fmt::format("{:.1f},{:.1f} ", x0 + p.recall * panel, y0 + (1 - p.precision) * panel);
        last_recall = p.recall;
        last_precision = p.precision;
      }
      (void)last_recall;
      svg += fmt::format("<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"1.8\" points=\"{}\"/>\n",
                         kColours[mi % 5], points);
      svg += fmt::format("<text x=\"{}\" y=\"{}\" fill=\"{}\">{} AP {:.2f}</text>\n", x0 + panel - 150,
                         y0 + panel - 8 - 13 * static_cast<int>(report.methods.size() - 1 - mi), kColours[mi % 5],
                         method, r.auc);
    }
    svg += "</g>\n";
  }
  svg += "</svg>\n";
  return svg;
}

std::string MachineDescription() {
  std::string model = "unknown CPU";
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) model = line.substr(colon + 2);
      break;
    }
  }
  return fmt::format("{}, {} hardware threads", model, std::thread::hardware_concurrency());
}

}  // namespace oltsm::eval
