#pragma once
// Reads a dataset folder (docs/DATASETS.md §1) for the evaluation: the world's
// ground truth (scoring only) and each session's frames and truth lines.
// Sessions are read through a SessionSource so that a test can prove which
// sessions a step of the evaluation touched.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/map_settings.h"
#include "core/status.h"

namespace oltsm::eval {

struct TrueObject {
  std::int64_t id = 0;
  std::string cls;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // ENU, metres
  bool dynamic = false;
};

struct WorldTruth {
  std::string world;
  std::int64_t seed = 0;
  std::vector<std::string> landmark_classes;
  std::vector<std::string> dynamic_classes;
  std::vector<std::string> sessions;  // session names in world.json order
  std::vector<TrueObject> objects;
  // Floor-plan bounds when the world declares them (the generator does).
  std::optional<Eigen::Vector2d> bounds_min, bounds_max;
  // The static object with `id`; nullptr if none.
  const TrueObject* FindStatic(std::int64_t id) const;
};

// One frame's ground truth.
struct TruthFrame {
  std::int64_t seq = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // body, ENU
  double heading_deg = 0.0;                            // true
  // Per detection of the frame, in order: the true object id, or 0 for a
  // false detection.
  std::vector<std::int64_t> detection_objects;
};

struct SessionData {
  std::string name;
  std::vector<std::string> frame_lines;  // the wire shape, one per frame
  std::vector<TruthFrame> truth;         // same order and length
};

// Reads `dir`/world.json. NotFound / InvalidArgument naming the file.
[[nodiscard]] core::Result<WorldTruth> LoadWorld(const std::string& dir);

// The map settings the evaluation maps with: the world's landmark and
// dynamic classes, the default thresholds.
core::MapSettings SettingsFor(const WorldTruth& world);

class SessionSource {
 public:
  virtual ~SessionSource() = default;
  // The session's frames and truth; NotFound if the dataset has none.
  virtual core::Result<SessionData> Load(const std::string& name) = 0;
};

// Sessions from the files `dir`/<S>.frames.jsonl and `dir`/<S>.truth.jsonl.
class DirectorySessionSource : public SessionSource {
 public:
  explicit DirectorySessionSource(std::string dir) : dir_(std::move(dir)) {}
  core::Result<SessionData> Load(const std::string& name) override;

 private:
  std::string dir_;
};

}  // namespace oltsm::eval
