#pragma once
// Statistics of a dataset folder, measured from its files (world.json,
// <S>.frames.jsonl, <S>.truth.jsonl) — the numbers of docs/DATASETS.md
// "Statistics" and what the session tests check.

#include <map>
#include <string>
#include <vector>

#include "core/status.h"

namespace oltsm::dataset {

struct SessionStats {
  std::string name;
  int frames = 0;
  double duration_s = 0.0;
  double path_m = 0.0;
  double net_dx_m = 0.0;             // end − start, x (east)
  double net_dy_m = 0.0;
  long detections = 0;
  long true_landmark = 0;            // static objects
  long true_person = 0;
  long false_detections = 0;
  long occluded = 0;
  long confused = 0;                 // reported class ≠ true class
  long visible_near = 0, detected_near = 0;  // static landmarks, range ≤ 8 m
  long visible_far = 0, detected_far = 0;    // range > 8 m
  double mean_score_true = 0.0;
  double mean_score_false = 0.0;
  double mean_abs_heading_error_deg = 0.0;
  double max_abs_heading_error_deg = 0.0;
  int frames_with_odometry = 0;
  int landmarks_observed = 0;        // distinct static objects detected
  int landmarks_revisited = 0;       // of those, detected again after ≥ 30 s unseen
  // Of those, detected in ≥ m frames (m = the mapper's promote_frames) with
  // score ≥ its min_score, spanning ≥ its promote_span_s (core/map_settings.h
  // defaults): the static objects a map built from this session can promote
  // to nodes, an upper bound on its node count before merges.
  int landmarks_promotable = 0;
  double recall_near() const { return visible_near ? double(detected_near) / visible_near : 0.0; }
  double recall_far() const { return visible_far ? double(detected_far) / visible_far : 0.0; }
};

struct DatasetStats {
  std::string world;
  int static_objects = 0;            // distinct static objects in world.json (all sessions)
  int dynamic_objects = 0;
  std::map<std::string, int> class_counts;  // static objects per class
  std::vector<SessionStats> sessions;
};

// Reads the folder. NotFound if world.json or a session's files are missing;
// InvalidArgument naming the file and line on unparsable JSON.
[[nodiscard]] core::Result<DatasetStats> ComputeStats(const std::string& dir);

std::string StatsToText(const DatasetStats& stats);
std::string StatsToMarkdown(const DatasetStats& stats);

}  // namespace oltsm::dataset
