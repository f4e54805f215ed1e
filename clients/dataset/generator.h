#pragma once
// The synthetic dataset generator (DESIGN §7, docs/DATASETS.md): builds a
// world, applies each session's changes, drives the robot along the
// session's route and writes world.json, <S>.frames.jsonl and
// <S>.truth.jsonl. Deterministic: same world, seed and sessions → same bytes.

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "core/frames.h"
#include "core/status.h"
#include "clients/dataset/world.h"

namespace oltsm::dataset {

// One row of the fixed session table (docs/DATASETS.md "Sessions").
struct SessionSpec {
  std::string name;
  std::string description;
  bool reverse = false;              // route travelled backwards
  double lane_m = 0.75;              // lateral offset, right of travel
  double recall_scale = 1.0;         // × recall everywhere
  double far_recall_scale = 1.0;     // × recall beyond far_from_m
  double far_from_m = 8.0;
  double score_offset = 0.0;
  double confusion_p = 0.0;          // sign ↔ billboard swapped
  double colour_error_p = 0.05;
  double chair_move_p = 0.0;         // extra moves of chairs (time of day)
  double pedestrian_density = 0.02;  // per m² of walkable floor
  double occluded_fraction = 0.0;    // detections occluded by pedestrians
  bool odometry = true;
  bool long_term_changes = true;     // objects moved / removed / added vs the base
  double remove_p = 0.05;
  double move_p = 0.05;
  double add_p = 0.02;
  int day = 0;                       // days after the base session
  double start_hour = 10.0;          // local time of day
  double rate_hz = 10.0;
  double speed_mps = 1.0;
};

// The fixed session table of a world (hallway LH0–LH4, hospital H0–H4,
// campus C0–C2); empty for an unknown world.
std::vector<SessionSpec> SessionTable(const std::string& world);

enum class CovarianceMode { kAuto, kOn, kOff };

struct GenerateOptions {
  std::string world = "hallway";
  std::uint64_t seed = 1;
  std::string out_dir;
  std::vector<std::string> sessions;  // empty = all of the table
  CovarianceMode covariance = CovarianceMode::kAuto;  // auto: off for the campus
  double max_duration_s = 0.0;        // > 0: stop each session after this long (tests)
  double rate_hz = 0.0;               // > 0: frames at this rate instead of the table's (the
                                      // same world and route; a 30 frames/s robot's stamps)
};

// Generates the dataset into options.out_dir (created). InvalidArgument for
// an unknown world or session; Internal if a file cannot be written.
[[nodiscard]] core::Status GenerateDataset(const GenerateOptions& options);

// The camera's pose in the body used by every generated frame:
// 0.3 m forward, 1.2 m up, optical axes, pitched 5° down.
core::Extrinsics GeneratorExtrinsics();

// A pedestrian's floor position at session time t (seconds): back and forth
// between walk_a and walk_b at speed_mps, starting phase_s into its cycle.
Eigen::Vector2d PedestrianPosition(const WorldObject& pedestrian, double t);

// FNV-1a over the dataset's files in name order (each file's name, then its
// bytes); NotFound if `dir` has no world.json.
[[nodiscard]] core::Result<std::uint64_t> DatasetChecksum(const std::string& dir);

}  // namespace oltsm::dataset
