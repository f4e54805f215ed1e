#pragma once
// A map's settings: what it maps and how (DESIGN §3.1, §6). Fixed at creation
// except where noted; the class table only grows (class codes depend on it).

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/ids.h"
#include "core/status.h"

namespace oltsm::core {

enum class NorthReference { kMagnetic, kTrue };

// One node of the map fixed to the Earth, for GeoJSON export.
struct GeoAnchor {
  NodeId node;
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double declination_deg = 0.0;  // true north = magnetic north + declination
};

struct MappingThresholds {
  double min_score = 0.5;           // detections below are dropped
  double min_range_m = 0.3;         // sensor's valid band
  double max_range_m = 20.0;
  int promote_frames = 3;           // m: frames a tentative needs
  double promote_span_s = 0.3;      // ... spanning at least this long
  int knn = 6;                      // edge rule K
  double edge_max_range_m = 8.0;    // edge rule r_max
  double v_max_mps = 2.0;           // motion bound without odometry
  int lost_after_frames = 10;       // frames with landmarks but no association
  double lost_after_s = 5.0;        // seconds without landmarks or odometry
  int loop_closure_every = 30;      // frames between STG-vs-LTG checks
  double retire_belief = 0.2;       // existence belief below which a node retires
};

struct MapSettings {
  std::string name;                          // [a-z0-9][a-z0-9_-]{0,62}
  std::vector<std::string> landmark_classes; // index = ClassId, append-only
  std::map<std::string, std::string> aliases;  // detector name → landmark class
  std::vector<std::string> dynamic_classes;  // reported, never mapped
  MappingThresholds thresholds;
  NorthReference north_reference = NorthReference::kMagnetic;
  std::optional<GeoAnchor> geo_anchor;

  // The class id a detector's class name maps to (aliases applied);
  // ClassId{} (invalid) if it is dynamic or unknown.
  ClassId Classify(const std::string& detector_class) const;
  bool IsDynamic(const std::string& detector_class) const;
};

// InvalidArgument naming the field if the settings are not acceptable
// (bad name, no classes, duplicate class, alias to an unknown class,
// a class both landmark and dynamic, thresholds out of range).
Status ValidateMapSettings(const MapSettings& settings);

// True if `name` is a valid map name: [a-z0-9][a-z0-9_-]{0,62}.
bool IsValidMapName(const std::string& name);

// The paper's ten long-term static classes, used when a map is created
// without an explicit class list.
std::vector<std::string> DefaultLandmarkClasses();

}  // namespace oltsm::core
