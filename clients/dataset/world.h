#pragma once
// The generator's worlds (docs/DATASETS.md "Worlds"): floor plans made of
// rooms, corridors and a lobby, the paper's ten classes placed where they
// are found in real buildings, wall segments that block the line of sight,
// heading-bias steel zones, and the base route a robot follows.
// Coordinates: ENU metres (x east, y north, z up); level L sits at z = 4·L.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace oltsm::dataset {

inline constexpr double kLevelHeightM = 4.0;

struct WorldObject {
  int id = 0;                 // 1-based, unique in the dataset
  std::string cls;            // one of core::DefaultLandmarkClasses(), or "person"
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  std::string colour;
  int level = 0;
  bool dynamic = false;
  bool movable = false;       // may be moved/removed between sessions
  // Wall-mounted objects are seen only from the side their normal points to.
  bool wall_mounted = false;
  Eigen::Vector2d normal = Eigen::Vector2d::Zero();
  int moved_from = 0;         // id of the object it was before a move, 0 = none
  std::vector<std::string> sessions;  // sessions in which it is present
  // Pedestrians: walk back and forth between a and b.
  Eigen::Vector2d walk_a = Eigen::Vector2d::Zero();
  Eigen::Vector2d walk_b = Eigen::Vector2d::Zero();
  double speed_mps = 0.0;
  double phase_s = 0.0;
};

struct Wall {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  int level = 0;
};

// Free floor where pedestrians walk (corridors, lobby, outdoor paths).
struct WalkArea {
  Eigen::Vector2d lo = Eigen::Vector2d::Zero();
  Eigen::Vector2d hi = Eigen::Vector2d::Zero();
  int level = 0;
};

struct SteelZone {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  int level = 0;
  double sigma_m = 3.0;
  double amplitude_deg = 0.0;
};

struct Waypoint {
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  int level = 0;
  // Corridor waypoints follow the session's lane offset; doorways and
  // elevator stops do not.
  bool lane = true;
  // Seconds spent here before going on (an elevator ride when the next
  // waypoint is on another level: no detections meanwhile).
  double pause_s = 0.0;
};

struct World {
  std::string name;            // hallway | hospital | campus
  std::vector<WorldObject> objects;  // static objects of the base session
  std::vector<Wall> walls;
  std::vector<WalkArea> walk_areas;
  std::vector<SteelZone> steel_zones;
  std::vector<Waypoint> route;       // base route (session 0 direction)
  Eigen::Vector2d bounds_lo = Eigen::Vector2d::Zero();
  Eigen::Vector2d bounds_hi = Eigen::Vector2d::Zero();
  int levels = 1;
};

// Builds the named world from `seed`; InvalidArgument for an unknown name.
[[nodiscard]] core::Result<World> BuildWorld(const std::string& name, std::uint64_t seed);

// Colour palette names per class (the first is the most common).
const std::vector<std::string>& ClassColours(const std::string& cls);
// Nominal bounding-box size (x, y, z metres) of a class.
Eigen::Vector3d ClassSize(const std::string& cls);
// Classes that may move or disappear between sessions.
bool IsMovableClass(const std::string& cls);

}  // namespace oltsm::dataset
