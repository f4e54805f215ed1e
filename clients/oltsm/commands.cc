#include "clients/oltsm/commands.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <unistd.h>

#include "clients/client/client.h"
#include "clients/eval/eval_dataset.h"
#include "clients/eval/evaluation.h"
#include "clients/eval/remote.h"
#include "clients/eval/report.h"

namespace oltsm::tool {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Frames and localize bodies are limited to 64 KB by the server (DESIGN §6).
constexpr std::size_t kBodyBudget = 60 * 1024;

json ParseOrNull(const std::string& text) { return json::parse(text, nullptr, /*allow_exceptions=*/false); }

// An error answer (problem+json or transport) on stderr; the exit code.
int Refused(const std::string& what, const core::Result<client::HttpResponse>& r) {
  if (!r.ok()) {
    std::cerr << what << ": " << r.status().ToString() << "\n";
    return kExitRefused;
  }
  std::cerr << what << ": HTTP " << r->status << " " << r->body << "\n";
  return kExitRefused;
}

core::Result<std::vector<std::string>> ReadLines(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return core::NotFound("cannot open " + path);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

void PrintLeaves(const json& j, const std::string& prefix) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) PrintLeaves(v, prefix.empty() ? k : prefix + "." + k);
  } else if (j.is_array() && !j.empty() && j.front().is_object()) {
    std::cout << prefix << ": " << j.size() << " items\n";
    for (std::size_t i = 0; i < j.size(); ++i) {
      std::string row;
      for (const auto& [k, v] : j[i].items()) {
        if (!row.empty()) row += "  ";
        row += k + "=" + (v.is_string() ? v.get<std::string>() : v.dump());
      }
      std::cout << "  [" << i << "] " << row << "\n";
    }
  } else {
    std::cout << prefix << ": " << (j.is_string() ? j.get<std::string>() : j.dump()) << "\n";
  }
}

// Drops what a localization window does not need (covariances, box
// orientation and size) so that more frames fit the 64 KB body limit.
json CompactFrame(json frame) {
  if (frame.contains("detections") && frame["detections"].contains("detections")) {
    for (json& d : frame["detections"]["detections"]) {
      if (d.contains("results")) {
        for (json& r : d["results"]) r.erase("pose");
      }
      if (d.contains("bbox")) {
        d["bbox"].erase("size");
        if (d["bbox"].contains("center")) d["bbox"]["center"].erase("orientation");
      }
    }
  }
  return frame;
}

struct RobotPlan {
  std::string robot_id;
  std::vector<json> frames;
};

struct ReplayTotals {
  std::mutex mutex;  // guards everything below
  std::int64_t sent = 0, duplicates = 0, new_nodes = 0, refused = 0;
  std::map<std::string, std::int64_t> states;
  std::vector<double> latency_ms;
  std::string first_error;
};

// A frame refused (client::RetryAfterMs: 429, 503, slow_down) this many
// times in a row ends the robot's replay; until then it is sent again after
// each refusal's retry_after_ms.
constexpr int kMaxRefusals = 1000;

void ReplayRobot(const Common& common, const ReplayArgs& args, const RobotPlan& plan, ReplayTotals* totals) {
  auto fail = [&](const std::string& e) {
    std::lock_guard lock(totals->mutex);
    if (totals->first_error.empty()) totals->first_error = plan.robot_id + ": " + e;
  };
  std::unique_ptr<client::HttpClient> http;
  std::unique_ptr<client::WebSocketStream> ws;
  if (args.transport == "ws") {
    auto c = client::WebSocketStream::Connect(common.server, "/v1/maps/" + args.map + "/stream?robot=" + plan.robot_id,
                                              common.token);
    if (!c.ok()) return fail(c.status().ToString());
    ws = std::move(*c);
  } else {
    auto c = client::HttpClient::Connect(common.server, common.token);
    if (!c.ok()) return fail(c.status().ToString());
    http = std::move(*c);
  }
  const auto start = Clock::now();
  const double t0 = plan.frames.empty() ? 0.0
                                        : plan.frames.front()["stamp"]["sec"].get<double>() +
                                              1e-9 * plan.frames.front()["stamp"]["nanosec"].get<double>();
  auto account = [&](const json& answer, double ms) {
    std::lock_guard lock(totals->mutex);
    totals->sent++;
    totals->latency_ms.push_back(ms);
    if (answer.value("duplicate", false)) totals->duplicates++;
    totals->states[answer.value("state", "?")]++;
    if (answer.contains("new_nodes") && answer["new_nodes"].is_array()) totals->new_nodes += answer["new_nodes"].size();
  };
  for (std::size_t i = 0; i < plan.frames.size();) {
    // A batch: consecutive frames under the body budget (≥ 1 frame).
    std::vector<const json*> group;
    std::size_t bytes = 16;
    std::vector<std::string> texts;
    while (i < plan.frames.size() && static_cast<int>(group.size()) < (ws ? 1 : args.batch)) {
      std::string text = plan.frames[i].dump();
      if (!group.empty() && bytes + text.size() + 1 > kBodyBudget) break;
      bytes += text.size() + 1;
      group.push_back(&plan.frames[i]);
      texts.push_back(std::move(text));
      ++i;
    }
    if (args.realtime) {
      const json& f = *group.front();
      const double t = f["stamp"]["sec"].get<double>() + 1e-9 * f["stamp"]["nanosec"].get<double>() - t0;
      std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t)));
    }
    const auto sent_at = Clock::now();
    int refusals = 0;
    if (ws) {
      core::Result<std::string> answer = core::Unavailable("not sent");
      for (;;) {
        if (core::Status st = ws->Send(texts.front()); !st.ok()) return fail(st.ToString());
        answer = ws->Receive();
        if (!answer.ok()) return fail(answer.status().ToString());
        const int wait = client::RetryAfterMs(0, *answer);
        if (wait < 0) break;
        if (refusals == kMaxRefusals) return fail("refused " + std::to_string(refusals + 1) + " times: " + *answer);
        ++refusals;
        std::this_thread::sleep_for(std::chrono::milliseconds(wait));
      }
      {
        std::lock_guard lock(totals->mutex);
        totals->refused += refusals;
      }
      const json a = ParseOrNull(*answer);
      if (a.is_discarded() || (a.contains("status") && a["status"].is_number())) return fail("refused: " + *answer);
      account(a, std::chrono::duration<double, std::milli>(Clock::now() - sent_at).count());
      continue;
    }
    std::string body;
    if (group.size() == 1) {
      body = texts.front();
    } else {
      body = "{\"frames\":[";
      for (std::size_t k = 0; k < texts.size(); ++k) body += (k ? "," : "") + texts[k];
      body += "]}";
    }
    auto r = client::PostResending(*http, "/v1/maps/" + args.map + "/frames", body, kMaxRefusals, &refusals);
    {
      std::lock_guard lock(totals->mutex);
      totals->refused += refusals;
    }
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - sent_at).count();
    if (!r.ok()) return fail(r.status().ToString());
    if (!r->ok()) return fail(fmt::format("HTTP {} {}", r->status, r->body));
    const json a = ParseOrNull(r->body);
    if (a.is_discarded()) return fail("answer is not JSON");
    if (group.size() == 1) {
      account(a, ms);
    } else {
      for (const json& one : a.value("frames", json::array())) account(one, ms / static_cast<double>(group.size()));
    }
  }
  if (ws) (void)ws->Close();
}

}  // namespace

void PrintJson(const std::string& body, OutputFormat format) {
  const json j = ParseOrNull(body);
  if (format == OutputFormat::kJson || j.is_discarded()) {
    std::cout << (j.is_discarded() ? body : j.dump(2)) << "\n";
    return;
  }
  PrintLeaves(j, "");
}

int RunGet(const Common& common, const std::string& target) {
  auto c = client::HttpClient::Connect(common.server, common.token);
  if (!c.ok()) {
    std::cerr << c.status().ToString() << "\n";
    return kExitRefused;
  }
  auto r = (*c)->Get(target);
  if (!r.ok() || !r->ok()) return Refused("GET " + target, r);
  PrintJson(r->body, common.format);
  return kExitOk;
}

int RunCreateMap(const Common& common, const std::string& map, const std::vector<std::string>& classes,
                 bool if_absent) {
  auto c = client::HttpClient::Connect(common.server, common.token);
  if (!c.ok()) {
    std::cerr << c.status().ToString() << "\n";
    return kExitRefused;
  }
  json body = {{"name", map}};
  if (!classes.empty()) body["landmark_classes"] = classes;
  auto r = (*c)->Post("/v1/maps", body.dump());
  if (r.ok() && r->status == 409 && if_absent) {
    std::cout << "map " << map << " exists\n";
    return kExitOk;
  }
  if (!r.ok() || !r->ok()) return Refused("POST /v1/maps", r);
  PrintJson(r->body, common.format);
  return kExitOk;
}

int RunExport(const Common& common, const std::string& map, const std::string& format, const std::string& out) {
  auto c = client::HttpClient::Connect(common.server, common.token);
  if (!c.ok()) {
    std::cerr << c.status().ToString() << "\n";
    return kExitRefused;
  }
  const std::string target = "/v1/maps/" + map + "/export?format=" + format;
  auto r = (*c)->Get(target);
  if (!r.ok() || !r->ok()) return Refused("GET " + target, r);
  if (out.empty()) {
    std::cout << r->body;
    return kExitOk;
  }
  std::ofstream f(out, std::ios::binary | std::ios::trunc);
  f << r->body;
  if (!f) {
    std::cerr << "cannot write " << out << "\n";
    return kExitUsage;
  }
  std::cout << fmt::format("exported {} bytes to {}\n", r->body.size(), out);
  return kExitOk;
}

int RunImport(const Common& common, const std::string& map, const std::string& in) {
  std::ifstream f(in, std::ios::binary);
  if (!f) {
    std::cerr << "cannot open " << in << "\n";
    return kExitUsage;
  }
  std::stringstream buffer;
  buffer << f.rdbuf();
  auto c = client::HttpClient::Connect(common.server, common.token);
  if (!c.ok()) {
    std::cerr << c.status().ToString() << "\n";
    return kExitRefused;
  }
  const std::string target = "/v1/maps/" + map + "/import";
  const std::string content_type = in.size() > 8 && in.substr(in.size() - 8) == ".graphml" ? "application/xml"
                                                                                            : "application/json";
  auto r = (*c)->Request("POST", target, buffer.str(), content_type);
  if (!r.ok() || !r->ok()) return Refused("POST " + target, r);
  PrintJson(r->body, common.format);
  return kExitOk;
}

int RunReplay(const Common& common, const ReplayArgs& args) {
  std::vector<RobotPlan> plans;
  for (const std::string& session : args.sessions) {
    auto lines = ReadLines(args.dataset + "/" + session + ".frames.jsonl");
    if (!lines.ok()) {
      std::cerr << lines.status().ToString() << "\n";
      return kExitUsage;
    }
    std::vector<json> frames;
    for (const std::string& l : *lines) {
      json f = ParseOrNull(l);
      if (f.is_discarded() || !f.is_object()) {
        std::cerr << session << ": a frame line is not JSON\n";
        return kExitUsage;
      }
      frames.push_back(std::move(f));
      if (args.limit > 0 && static_cast<int>(frames.size()) >= args.limit) break;
    }
    if (args.robots.empty()) {
      plans.push_back({frames.empty() ? session : frames.front().value("robot_id", session), std::move(frames)});
      continue;
    }
    // Split the session between robots: halves (contiguous parts) or
    // alternate segments. Each robot gets its own boot id.
    const std::size_t r = args.robots.size();
    std::vector<RobotPlan> split(r);
    for (std::size_t k = 0; k < r; ++k) split[k].robot_id = args.robots[k];
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const std::size_t k = args.split == "halves" ? std::min(r - 1, i * r / frames.size())
                                                   : (i / static_cast<std::size_t>(args.segment)) % r;
      json f = frames[i];
      f["boot_id"] = f.value("boot_id", session) + "-" + args.robots[k];
      f["robot_id"] = args.robots[k];
      split[k].frames.push_back(std::move(f));
    }
    for (RobotPlan& p : split) plans.push_back(std::move(p));
  }
  ReplayTotals totals;
  const auto start = Clock::now();
  std::vector<std::thread> threads;
  for (const RobotPlan& p : plans) threads.emplace_back([&, &plan = p] { ReplayRobot(common, args, plan, &totals); });
  for (std::thread& t : threads) t.join();
  const double s = std::chrono::duration<double>(Clock::now() - start).count();
  std::sort(totals.latency_ms.begin(), totals.latency_ms.end());
  auto pct = [&](double p) {
    return totals.latency_ms.empty() ? 0.0
                                     : totals.latency_ms[std::min(totals.latency_ms.size() - 1,
                                                                  static_cast<std::size_t>(p * totals.latency_ms.size()))];
  };
  json summary = {{"robots", plans.size()},
                  {"frames_acknowledged", totals.sent},
                  {"duplicates", totals.duplicates},
                  {"refused_and_resent", totals.refused},
                  {"new_nodes", totals.new_nodes},
                  {"states", totals.states},
                  {"seconds", s},
                  {"frames_per_s", s > 0 ? totals.sent / s : 0.0},
                  {"latency_ms", {{"p50", pct(0.5)}, {"p99", pct(0.99)}}},
                  {"transport", args.transport}};
  if (!totals.first_error.empty()) summary["error"] = totals.first_error;
  if (!args.quiet || !totals.first_error.empty()) {
    std::cout << "robots:";
    for (const RobotPlan& p : plans) std::cout << " " << p.robot_id << " (" << p.frames.size() << " frames)";
    std::cout << "\n";
  }
  PrintJson(summary.dump(), common.format);
  return totals.first_error.empty() ? kExitOk : kExitRefused;
}

int RunLocalize(const Common& common, const LocalizeArgs& args) {
  auto lines = ReadLines(args.dataset + "/" + args.session + ".frames.jsonl");
  if (!lines.ok()) {
    std::cerr << lines.status().ToString() << "\n";
    return kExitUsage;
  }
  auto truth = ReadLines(args.dataset + "/" + args.session + ".truth.jsonl");
  auto c = client::HttpClient::Connect(common.server, common.token);
  if (!c.ok()) {
    std::cerr << c.status().ToString() << "\n";
    return kExitRefused;
  }
  const int n = static_cast<int>(lines->size());
  int refused = 0;
  json answers = json::array();
  for (int q = 0; q < args.count; ++q) {
    const int last = (args.at >= 0 ? args.at : args.window - 1) + q * args.every;
    if (last >= n || last < 0) break;
    // The newest frames of the window that fit the body limit.
    std::vector<std::string> texts;
    std::size_t bytes = 128;
    double heading = 0.0;
    for (int i = last; i > last - args.window && i >= 0; --i) {
      json f = ParseOrNull((*lines)[static_cast<std::size_t>(i)]);
      if (f.is_discarded()) {
        std::cerr << "frame " << i << " is not JSON\n";
        return kExitUsage;
      }
      if (i == last) heading = f.value("compass_heading_deg", 0.0);
      std::string text = CompactFrame(std::move(f)).dump();
      if (bytes + text.size() + 1 > kBodyBudget) break;
      bytes += text.size() + 1;
      texts.push_back(std::move(text));
    }
    std::reverse(texts.begin(), texts.end());
    std::string body = "{\"frames\":[";
    for (std::size_t k = 0; k < texts.size(); ++k) body += (k ? "," : "") + texts[k];
    body += fmt::format("],\"compass_heading_deg\":{},\"heading_known\":{}}}", heading,
                        args.heading_withheld ? "false" : "true");
    auto r = (*c)->Post("/v1/maps/" + args.map + "/localize", body);
    json row = {{"query", q}, {"last_frame", last}, {"frames", texts.size()}};
    if (!r.ok()) return Refused("POST localize", r);
    if (!r->ok()) {
      ++refused;
      const json p = ParseOrNull(r->body);
      row["refused"] = r->status;
      row["detail"] = p.is_discarded() ? r->body : p.value("detail", r->body);
    } else {
      const json a = ParseOrNull(r->body);
      row["status"] = a.value("status", "?");
      row["score"] = a.value("score", 0.0);
      if (a.contains("pose")) {
        row["frame_id"] = a["pose"]["header"].value("frame_id", "");
        row["position"] = a["pose"]["pose"]["pose"]["position"];
        row["yaw_correction_deg"] = a.value("yaw_correction_deg", 0.0);
        row["anchor"] = a["anchor"].value("node", 0);
      }
      row["inliers"] = a.contains("pairs") ? a["pairs"].size() : 0;
      row["query_nodes"] = a.value("query_nodes", 0);
    }
    if (truth.ok() && last < static_cast<int>(truth->size())) {
      const json t = ParseOrNull((*truth)[static_cast<std::size_t>(last)]);
      if (!t.is_discarded() && t.contains("pose")) {
        row["true_world_xy"] = {t["pose"].value("x", 0.0), t["pose"].value("y", 0.0)};
      }
    }
    answers.push_back(row);
  }
  if (common.format == OutputFormat::kJson) {
    std::cout << answers.dump(2) << "\n";
  } else {
    std::cout << fmt::format("{:>5} {:>6} {:>6} {:>14} {:>6} {:>7} {:>24} {:>16} {:>8}\n", "query", "frame", "frames",
                             "status", "score", "inliers", "position (component)", "frame_id", "true xy");
    for (const json& row : answers) {
      std::string pos = "-", fid = "-", txy = "-";
      if (row.contains("position")) {
        pos = fmt::format("({:.2f}, {:.2f})", row["position"].value("x", 0.0), row["position"].value("y", 0.0));
        fid = row.value("frame_id", "");
      }
      if (row.contains("true_world_xy")) {
        txy = fmt::format("({:.1f},{:.1f})", row["true_world_xy"][0].get<double>(), row["true_world_xy"][1].get<double>());
      }
      const std::string status = row.contains("refused") ? fmt::format("HTTP {}", row["refused"].get<int>())
                                                         : row.value("status", "?");
      std::cout << fmt::format("{:>5} {:>6} {:>6} {:>14} {:>6.3f} {:>7} {:>24} {:>16} {:>8}\n", row["query"].get<int>(),
                               row["last_frame"].get<int>(), row["frames"].get<std::size_t>(), status,
                               row.value("score", 0.0), row.value("inliers", 0), pos, fid, txy);
      if (row.contains("detail")) std::cout << "      " << row["detail"].get<std::string>() << "\n";
    }
  }
  return refused == 0 ? kExitOk : kExitRefused;
}

int RunEval(const Common& common, const EvalArgs& args) {
  auto world = eval::LoadWorld(args.dataset);
  if (!world.ok()) {
    std::cerr << world.status().ToString() << "\n";
    return kExitUsage;
  }
  eval::EvalOptions options;
  options.base = args.base;
  options.queries = args.queries;
  options.success_radius_m = eval::SuccessRadiusFor(world->world);
  options.seed = static_cast<std::uint64_t>(world->seed);
  options.baselines = !args.no_baselines;
  options.loop_closure = !args.no_loop_closure;
  options.max_queries_per_session = args.max_queries;
  options.machine = eval::MachineDescription();
  eval::DirectorySessionSource sessions(args.dataset);
  const auto start = Clock::now();
  // --eval-server: ours through the server, on a temporary map deleted afterwards.
  std::unique_ptr<eval::RemoteOurs> remote;
  if (!args.server.empty()) {
    const std::string map = fmt::format(
        "eval-{}-{}", static_cast<long long>(getpid()),
        std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
                .count() %
            100000000);
    auto connected = eval::ConnectServer(args.server, common.token, map);
    if (!connected.ok()) {
      std::cerr << "server " << args.server << ": " << connected.status().ToString() << "\n";
      return kExitRefused;
    }
    remote = std::move(*connected);
  }
  auto report = eval::RunEvaluation(*world, sessions, options, remote.get());
  if (remote) {
    if (core::Status st = remote->Cleanup(); !st.ok()) std::cerr << "deleting the temporary map: " << st.ToString() << "\n";
  }
  if (!report.ok()) {
    std::cerr << "evaluation failed: " << report.status().ToString() << "\n";
    return kExitRefused;
  }
  const json j = eval::ReportToJson(*report);
  if (core::Status st = eval::ValidateReportLayout(j); !st.ok()) {
    std::cerr << "report layout: " << st.ToString() << "\n";
    return kExitRefused;
  }
  std::ofstream out(args.out, std::ios::binary | std::ios::trunc);
  out << j.dump(2) << "\n";
  if (!out) {
    std::cerr << "cannot write " << args.out << "\n";
    return kExitUsage;
  }
  std::string svg_path = args.svg;
  if (svg_path.empty()) {
    svg_path = args.out;
    if (svg_path.size() > 5 && svg_path.substr(svg_path.size() - 5) == ".json") svg_path.resize(svg_path.size() - 5);
    svg_path += ".pr.svg";
  }
  std::ofstream svg(svg_path, std::ios::binary | std::ios::trunc);
  svg << eval::PrCurvesSvg(*report);
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  if (common.format == OutputFormat::kJson) {
    std::cout << j.dump(2) << "\n";
    return kExitOk;
  }
  const eval::MappingReport& m = report->mapping;
  std::cout << fmt::format("{} (seed {}), map from {}: {} frames, {} nodes, {} components, {} true objects; "
                           "node precision {:.3f}, object recall {:.3f}, duplicates {:.3f}, layout RMSE {:.2f} m\n",
                           report->dataset, report->seed, report->base, m.frames, m.nodes, m.components, m.true_objects,
                           m.node_precision, m.object_recall, m.duplicate_rate, m.layout_rmse_m);
  std::cout << fmt::format("{:<24} {:>10} {:>8} {:>8} {:>8} {:>10} {:>9}\n", "method", "session", "AP", "success",
                           "queries", "med err m", "total ms");
  for (const std::string& method : report->methods) {
    const eval::Calibration& c = report->calibration.at(method);
    std::cout << fmt::format("{:<24} {:>10} {:>8.3f} {:>8.3f} {:>8} {:>10} {:>9}   threshold {}\n", method,
                             report->base + "*", report->base_windows.at(method).auc, c.base.recall,
                             report->base_windows.at(method).outcomes.size(), "", "",
                             c.target_met ? fmt::format("{:.3f}", c.threshold) : "none reaches precision 0.95");
    for (const std::string& s : report->queries) {
      const eval::SessionResult& r = report->localization.at(method).at(s);
      std::cout << fmt::format("{:<24} {:>10} {:>8.3f} {:>8.3f} {:>8} {:>10} {:>9.2f}\n", method, s, r.auc, r.op.recall,
                               r.outcomes.size(),
                               r.median_error_m ? fmt::format("{:.2f}", *r.median_error_m) : std::string("-"),
                               r.median_total_ms);
    }
  }
  if (report->server) {
    const eval::MappingReport& sm = report->server->mapping;
    std::cout << fmt::format("ours answered by {} (map {}, deleted): {} nodes, {} components; node precision {:.3f}, "
                             "object recall {:.3f}, duplicates {:.3f}, layout RMSE {:.2f} m; baselines in process\n",
                             report->server->url, report->server->map, sm.nodes, sm.components, sm.node_precision,
                             sm.object_recall, sm.duplicate_rate, sm.layout_rmse_m);
  }
  std::cout << fmt::format("(* = the base session's own windows, where the threshold is chosen)\nwrote {} and {} in {:.1f} s\n",
                           args.out, svg_path, seconds);
  return kExitOk;
}

}  // namespace oltsm::tool
