#include "clients/dataset/stats.h"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <unordered_map>

#include "clients/dataset/dataset_io.h"
#include "core/map_settings.h"

namespace oltsm::dataset {
namespace {

using nlohmann::json;

core::Result<json> ParseJson(const std::string& text, const std::string& where) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    return core::InvalidArgument(where + ": " + e.what(), where);
  }
}

double Num(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : 0.0;
}

}  // namespace

core::Result<DatasetStats> ComputeStats(const std::string& dir) {
  core::Result<std::string> world_text = ReadFile(dir + "/world.json");
  if (!world_text.ok()) return world_text.status();
  core::Result<json> world = ParseJson(*world_text, dir + "/world.json");
  if (!world.ok()) return world.status();
  DatasetStats stats;
  const core::MappingThresholds mapper;  // the mapper's defaults: m, min score, span
  std::unordered_map<long, bool> dynamic;
  try {
    stats.world = world->value("world", "");
    for (const json& o : world->at("objects")) {
      const bool dyn = o.value("dynamic", false);
      dynamic[o.at("id").get<long>()] = dyn;
      if (dyn) {
        stats.dynamic_objects++;
      } else {
        stats.static_objects++;
        stats.class_counts[o.at("class").get<std::string>()]++;
      }
    }
    for (const json& s : world->at("sessions")) {
      SessionStats ss;
      ss.name = s.at("name").get<std::string>();
      const std::string frames_path = dir + "/" + ss.name + ".frames.jsonl";
      const std::string truth_path = dir + "/" + ss.name + ".truth.jsonl";
      std::ifstream frames_in(frames_path), truth_in(truth_path);
      if (!frames_in || !truth_in) return core::NotFound("missing files of session " + ss.name + " in " + dir);
      std::string fline, tline;
      double sum_true = 0, sum_false = 0, sum_herr = 0;
      double first_stamp = 0, first_x = 0, first_y = 0, last_x = 0, last_y = 0, last_t = 0, px = 0, py = 0;
      std::unordered_map<long, double> last_seen;
      std::set<long> observed, revisited;
      struct Promotion {
        int frames = 0;            // frames with a detection of score ≥ min_score
        double first = 0.0, last = 0.0;
      };
      std::unordered_map<long, Promotion> promotion;
      int line = 0;
      while (std::getline(truth_in, tline)) {
        ++line;
        if (!std::getline(frames_in, fline)) {
          return core::InvalidArgument(fmt::format("{} has fewer lines than {}", frames_path, truth_path));
        }
        core::Result<json> t = ParseJson(tline, fmt::format("{}:{}", truth_path, line));
        if (!t.ok()) return t.status();
        core::Result<json> f = ParseJson(fline, fmt::format("{}:{}", frames_path, line));
        if (!f.ok()) return f.status();
        const json& pose = t->at("pose");
        // Session time: "t" when written (generator), else from the stamp.
        const json& st = t->at("stamp");
        const double stamp_s = Num(st, "sec") + 1e-9 * Num(st, "nanosec");
        if (ss.frames == 0) first_stamp = stamp_s;
        const double x = Num(pose, "x"), y = Num(pose, "y");
        const double time = t->contains("t") ? Num(*t, "t") : stamp_s - first_stamp;
        if (ss.frames == 0) {
          first_x = x, first_y = y;
        } else {
          ss.path_m += std::hypot(x - px, y - py);
        }
        px = x, py = y, last_x = x, last_y = y, last_t = time;
        ss.frames++;
        const double herr = std::abs(Num(*t, "heading_error_deg"));
        sum_herr += herr;
        ss.max_abs_heading_error_deg = std::max(ss.max_abs_heading_error_deg, herr);
        if (f->contains("odometry")) ss.frames_with_odometry++;
        const json& dets = f->at("detections").at("detections");
        const json& truths = t->at("detections");
        if (dets.size() != truths.size()) {
          return core::InvalidArgument(fmt::format("{}:{}: detections and truth differ in length", truth_path, line));
        }
        ss.detections += static_cast<long>(dets.size());
        std::set<long> detected_static, scored_static;
        for (std::size_t i = 0; i < dets.size(); ++i) {
          const json& hyp = dets[i].at("results").at(0).at("hypothesis");
          const double score = hyp.at("score").get<double>();
          const json& td = truths[i];
          if (td.at("object_id").is_null()) {
            ss.false_detections++;
            sum_false += score;
            continue;
          }
          const long id = td.at("object_id").get<long>();
          sum_true += score;
          if (td.value("occluded", false)) ss.occluded++;
          if (hyp.at("class_id").get<std::string>() != td.at("class").get<std::string>()) ss.confused++;
          if (dynamic[id]) {
            ss.true_person++;
            continue;
          }
          ss.true_landmark++;
          detected_static.insert(id);
          if (score >= mapper.min_score) scored_static.insert(id);
          if (observed.count(id) && time - last_seen[id] >= 30.0) revisited.insert(id);
          observed.insert(id);
          last_seen[id] = time;
        }
        for (const long id : scored_static) {
          Promotion& p = promotion[id];
          if (p.frames++ == 0) p.first = time;
          p.last = time;
        }
        static const json kEmpty = json::array();
        const json& vis = t->contains("visible_ids") ? t->at("visible_ids") : kEmpty;  // generator only
        const json& vr = t->contains("visible_range_m") ? t->at("visible_range_m") : kEmpty;
        for (std::size_t i = 0; i < vis.size(); ++i) {
          const long id = vis[i].get<long>();
          if (dynamic[id]) continue;
          const bool near = vr[i].get<double>() <= 8.0;
          const bool hit = detected_static.count(id) > 0;
          (near ? ss.visible_near : ss.visible_far)++;
          if (hit) (near ? ss.detected_near : ss.detected_far)++;
        }
      }
      ss.duration_s = last_t;
      ss.net_dx_m = last_x - first_x;
      ss.net_dy_m = last_y - first_y;
      const long n_true = ss.true_landmark + ss.true_person;
      ss.mean_score_true = n_true ? sum_true / n_true : 0.0;
      ss.mean_score_false = ss.false_detections ? sum_false / ss.false_detections : 0.0;
      ss.mean_abs_heading_error_deg = ss.frames ? sum_herr / ss.frames : 0.0;
      ss.landmarks_observed = static_cast<int>(observed.size());
      ss.landmarks_revisited = static_cast<int>(revisited.size());
      for (const auto& [id, p] : promotion) {
        if (p.frames >= mapper.promote_frames && p.last - p.first >= mapper.promote_span_s) ss.landmarks_promotable++;
      }
      stats.sessions.push_back(ss);
    }
  } catch (const json::exception& e) {
    return core::InvalidArgument(std::string("bad dataset JSON: ") + e.what());
  }
  return stats;
}

std::string StatsToText(const DatasetStats& stats) {
  std::string out = fmt::format("world {}: {} static objects, {} pedestrians\n", stats.world, stats.static_objects,
                                stats.dynamic_objects);
  for (const auto& [cls, n] : stats.class_counts) out += fmt::format("  {:<18} {}\n", cls, n);
  for (const SessionStats& s : stats.sessions) {
    out += fmt::format(
        "{}: {} frames, {:.1f} s, {:.1f} m (net dx {:.1f}, dy {:.1f}), {:.2f} detections/frame "
        "(landmark {}, person {}, false {}, occluded {}, class confused {}), recall ≤8 m {:.3f} >8 m {:.3f}, "
        "score true {:.3f} false {:.3f}, |heading error| mean {:.2f}° max {:.2f}°, odometry {} frames, "
        "landmarks observed {} revisited {} seen in >= m frames {}\n",
        s.name, s.frames, s.duration_s, s.path_m, s.net_dx_m, s.net_dy_m,
        s.frames ? static_cast<double>(s.detections) / s.frames : 0.0, s.true_landmark, s.true_person,
        s.false_detections, s.occluded, s.confused, s.recall_near(), s.recall_far(), s.mean_score_true,
        s.mean_score_false, s.mean_abs_heading_error_deg, s.max_abs_heading_error_deg, s.frames_with_odometry,
        s.landmarks_observed, s.landmarks_revisited, s.landmarks_promotable);
  }
  return out;
}

std::string StatsToMarkdown(const DatasetStats& stats) {
  std::string out = fmt::format("World `{}`: {} static objects (all sessions, moved copies and additions included), "
                                "{} pedestrians.\n\n| class |",
                                stats.world, stats.static_objects, stats.dynamic_objects);
  std::string sep = "|---|", row = "| count |";
  for (const auto& [cls, n] : stats.class_counts) {
    out += fmt::format(" {} |", cls);
    sep += "---|";
    row += fmt::format(" {} |", n);
  }
  out += "\n" + sep + "\n" + row + "\n\n";
  out += "| session | frames | s | m | det/frame | landmark | person | false | recall ≤8 m | recall >8 m | "
         "score true | score false | class confused | occluded | mean/max heading err (°) | odometry | "
         "landmarks seen | seen ≥ m | revisited |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const SessionStats& s : stats.sessions) {
    out += fmt::format("| {} | {} | {:.0f} | {:.0f} | {:.2f} | {} | {} | {} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | {} | "
                       "{} | {:.2f} / {:.2f} | {} | {} | {} | {} |\n",
                       s.name, s.frames, s.duration_s, s.path_m,
                       s.frames ? static_cast<double>(s.detections) / s.frames : 0.0, s.true_landmark, s.true_person,
                       s.false_detections, s.recall_near(), s.recall_far(), s.mean_score_true, s.mean_score_false,
                       s.confused, s.occluded, s.mean_abs_heading_error_deg, s.max_abs_heading_error_deg,
                       s.frames_with_odometry > 0 ? "yes" : "no", s.landmarks_observed, s.landmarks_promotable,
                       s.landmarks_revisited);
  }
  return out;
}

}  // namespace oltsm::dataset
