#include "clients/dataset/world.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "clients/dataset/random.h"

namespace oltsm::dataset {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

double ClassHeight(const std::string& cls) {
  // Height of the object's centre above its floor (m).
  static const std::map<std::string, double> kZ = {
      {"door", 1.0},      {"fire_hydrant", 0.6}, {"sign", 1.8},     {"billboard", 1.5},
      {"pillar", 1.5},    {"chair", 0.45},       {"table", 0.4},    {"trash_can", 0.35},
      {"fire_extinguisher", 0.8}, {"plant", 0.6}, {"person", 0.88}};
  const auto it = kZ.find(cls);
  return it == kZ.end() ? 1.0 : it->second;
}

class Builder {
 public:
  Builder(World* world, Rng* rng) : world_(world), rng_(rng) {}

  // Adds a static object at floor position (x, y) of `level`.
  void Object(const std::string& cls, Vector2d p, int level, Vector2d normal = Vector2d::Zero()) {
    WorldObject o;
    o.id = static_cast<int>(world_->objects.size()) + 1;
    o.cls = cls;
    o.level = level;
    o.position = Vector3d(p.x(), p.y(), kLevelHeightM * level + ClassHeight(cls));
    o.size = ClassSize(cls);
    const std::vector<std::string>& colours = ClassColours(cls);
    // 70 % the class's common colour, else uniform over its palette.
    o.colour = rng_->Bernoulli(0.7) ? colours[0] : colours[rng_->UniformInt(colours.size())];
    o.movable = IsMovableClass(cls);
    o.wall_mounted = normal.squaredNorm() > 0;
    o.normal = normal;
    world_->objects.push_back(o);
  }
  // A wall-mounted object 5 cm off the wall at `on_wall`, facing `normal`.
  void OnWall(const std::string& cls, Vector2d on_wall, Vector2d normal, int level) {
    Object(cls, on_wall + 0.05 * normal, level, normal);
  }
  void Wall(Vector2d a, Vector2d b, int level) { world_->walls.push_back({a, b, level}); }

  // A room [lo, hi] with a 1.0 m doorway on side N/S/E/W at `t` metres from
  // the side's lower corner; a door object in the doorway; a number sign
  // beside it with probability `sign_p`; furniture when `furnish`.
  void Room(Vector2d lo, Vector2d hi, char side, double t, int level, double sign_p, bool furnish) {
    const Vector2d c00 = lo, c10(hi.x(), lo.y()), c11 = hi, c01(lo.x(), hi.y());
    struct Side {
      char name;
      Vector2d a, b, normal;
    };
    const Side sides[4] = {{'S', c00, c10, {0, -1}}, {'E', c10, c11, {1, 0}},
                           {'N', c01, c11, {0, 1}},  {'W', c00, c01, {-1, 0}}};
    for (const Side& s : sides) {
      if (s.name != side) {
        Wall(s.a, s.b, level);
        continue;
      }
      const Vector2d dir = (s.b - s.a).normalized();
      const double len = (s.b - s.a).norm();
      const double g0 = std::max(0.0, t - 0.5), g1 = std::min(len, t + 0.5);
      Wall(s.a, s.a + g0 * dir, level);
      Wall(s.a + g1 * dir, s.b, level);
      Object("door", s.a + t * dir + 0.05 * s.normal, level);
      if (t + 1.0 < len - 0.2 && rng_->Bernoulli(sign_p)) OnWall("sign", s.a + (t + 1.0) * dir, s.normal, level);
    }
    if (!furnish) return;
    const Vector2d m(0.6, 0.6);
    auto inside = [&]() {
      return Vector2d(rng_->Uniform(lo.x() + m.x(), hi.x() - m.x()), rng_->Uniform(lo.y() + m.y(), hi.y() - m.y()));
    };
    const int chairs = 1 + static_cast<int>(rng_->UniformInt(2));
    for (int i = 0; i < chairs; ++i) Object("chair", inside(), level);
    if (rng_->Bernoulli(0.6)) Object("table", inside(), level);
    if (rng_->Bernoulli(0.3)) Object("plant", inside(), level);
    if (rng_->Bernoulli(0.5)) Object("trash_can", inside(), level);
  }
  void Walk(Vector2d lo, Vector2d hi, int level) { world_->walk_areas.push_back({lo, hi, level}); }
  void Steel(Vector2d c, int level, double sigma, double amplitude) {
    world_->steel_zones.push_back({c, level, sigma, amplitude});
  }
  void Route(Vector2d p, int level, bool lane = true, double pause = 0.0) {
    world_->route.push_back({p, level, lane, pause});
  }
  Rng& rng() { return *rng_; }

 private:
  World* world_;
  Rng* rng_;
};

// The 70 m hallway: a 3.6 m corridor along x with 4 m rooms on both sides
// (doors every 2 m, alternating sides), few other objects (weak texture).
void BuildHallway(Builder& b, World& w) {
  for (int k = 0; k < 18; ++k) {
    const double x = 4.0 * k;
    const double x1 = std::min(70.0, x + 4.0);
    if (x1 - x < 3.0) continue;
    b.Room({x, -6.8}, {x1, -1.8}, 'N', 2.8, 0, 0.0, false);
    b.Room({x, 1.8}, {x1, 6.8}, 'S', 0.8, 0, 0.0, false);
  }
  b.Wall({0, -1.8}, {0, 1.8}, 0);
  b.Wall({70, -1.8}, {70, 1.8}, 0);
  const Vector2d north_wall_n(0, -1), south_wall_n(0, 1);  // facing into the corridor
  for (int k : {1, 4, 7, 10, 14, 16}) b.OnWall("sign", {4.0 * k + 2.5, 1.8}, north_wall_n, 0);
  for (int k : {5, 12}) b.OnWall("fire_hydrant", {4.0 * k + 2.5, 1.8}, north_wall_n, 0);
  for (int k : {2, 9}) b.OnWall("billboard", {4.0 * k + 2.8, 1.8}, north_wall_n, 0);
  for (int k : {2, 7, 12, 17}) b.OnWall("fire_extinguisher", {4.0 * k + 1.0, -1.8}, south_wall_n, 0);
  for (double x : {12.8, 40.8, 60.8}) b.Object("trash_can", {x, -1.5}, 0);
  for (double x : {17.4, 52.4}) {
    b.Object("pillar", {x, -1.6}, 0);
    b.Object("pillar", {x, 1.6}, 0);
  }
  b.Object("chair", {35.7, -1.45}, 0);
  b.Object("table", {36.5, -1.45}, 0);
  b.Object("chair", {37.3, -1.45}, 0);
  b.Object("plant", {1.0, 1.3}, 0);
  b.Object("plant", {69.0, -1.3}, 0);
  b.Walk({0.3, -1.5}, {69.7, 1.5}, 0);
  b.Steel({20, 0}, 0, 2.5, 12.0);
  b.Steel({52, 1}, 0, 3.0, -15.0);
  b.Route({1.0, 0.0}, 0);
  b.Route({69.0, 0.0}, 0);
  w.bounds_lo = {0, -6.8};
  w.bounds_hi = {70, 6.8};
}

// One hospital floor (60 m × 30 m = 1800 m²) at `o`: corridors A (south) and
// B (north) joined by two connectors into a ring, 36 rooms, a 12 m × 30 m
// lobby on the east with a street entrance in its south wall.
void BuildHospitalFloor(Builder& b, Vector2d o, int level, bool entrance) {
  const double sign_p = 0.7;
  for (int k = 0; k < 10; ++k) {
    const double x = 4.8 * k;
    b.Room(o + Vector2d(x, 0), o + Vector2d(x + 4.8, 6), 'N', 1.2, level, sign_p, true);
    b.Room(o + Vector2d(x, 24), o + Vector2d(x + 4.8, 30), 'S', 1.2, level, sign_p, true);
  }
  for (int j = 0; j < 8; ++j) {
    const double x = 3.6 + 5.1 * j;
    b.Room(o + Vector2d(x, 9.6), o + Vector2d(x + 5.1, 15), 'S', 3.6, level, sign_p, true);
    b.Room(o + Vector2d(x, 15), o + Vector2d(x + 5.1, 20.4), 'N', 3.6, level, sign_p, true);
  }
  // Outline: west end of the corridors, the lobby's walls.
  b.Wall(o + Vector2d(0, 6), o + Vector2d(0, 24), level);
  b.Wall(o + Vector2d(60, 0), o + Vector2d(60, 30), level);
  b.Wall(o + Vector2d(48, 30), o + Vector2d(60, 30), level);
  if (entrance) {
    b.Wall(o + Vector2d(48, 0), o + Vector2d(53, 0), level);
    b.Wall(o + Vector2d(55, 0), o + Vector2d(60, 0), level);
  } else {
    b.Wall(o + Vector2d(48, 0), o + Vector2d(60, 0), level);
  }
  const Vector2d up(0, 1), down(0, -1), left(-1, 0);
  // Corridor A (y 6–9.6) and B (y 20.4–24).
  for (int k : {1, 4, 7}) {
    b.OnWall("fire_extinguisher", o + Vector2d(4.8 * k + 3.6, 6), up, level);
    b.OnWall("fire_extinguisher", o + Vector2d(4.8 * k + 3.6, 24), down, level);
  }
  b.OnWall("fire_hydrant", o + Vector2d(4.8 * 2 + 3.6, 6), up, level);
  b.OnWall("fire_hydrant", o + Vector2d(4.8 * 6 + 3.6, 24), down, level);
  for (int j : {1, 5}) {
    b.OnWall("billboard", o + Vector2d(3.6 + 5.1 * j + 1.5, 9.6), down, level);
    b.OnWall("billboard", o + Vector2d(3.6 + 5.1 * (j + 1) + 1.5, 20.4), up, level);
  }
  b.Object("trash_can", o + Vector2d(3.6 + 5.1 * 3 + 1.5, 9.25), level);
  for (int j : {2, 6}) b.Object("trash_can", o + Vector2d(3.6 + 5.1 * j + 1.5, 20.75), level);
  b.Object("chair", o + Vector2d(3.6 + 5.1 * 4 + 1.0, 20.75), level);
  b.Object("chair", o + Vector2d(3.6 + 5.1 * 4 + 1.8, 20.75), level);
  // Connectors.
  b.Object("plant", o + Vector2d(0.4, 15), level);
  b.OnWall("fire_extinguisher", o + Vector2d(3.6, 12), left, level);
  b.OnWall("sign", o + Vector2d(44.4, 18), {1, 0}, level);
  b.Object("pillar", o + Vector2d(0.3, 6.3), level);
  b.Object("pillar", o + Vector2d(0.3, 23.7), level);
  // Lobby (x 48–60).
  for (double x : {51.0, 57.0}) {
    for (double y : {6.0, 12.0, 18.0, 24.0}) b.Object("pillar", o + Vector2d(x, y), level);
  }
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 3; ++c) b.Object("chair", o + Vector2d(55.5 + 0.7 * c, 9.0 + 1.2 * r), level);
  }
  b.Object("table", o + Vector2d(56.2, 14.5), level);
  b.Object("table", o + Vector2d(49.5, 27.5), level);
  for (const Vector2d& p : {Vector2d(48.5, 0.6), Vector2d(59.4, 0.6), Vector2d(59.4, 29.4), Vector2d(48.6, 29.4)}) {
    b.Object("plant", o + p, level);
  }
  b.OnWall("billboard", o + Vector2d(60, 15), left, level);
  b.OnWall("sign", o + Vector2d(60, 8), left, level);
  b.OnWall("sign", o + Vector2d(60, 22), left, level);
  b.OnWall("fire_extinguisher", o + Vector2d(60, 26), left, level);
  b.OnWall("fire_hydrant", o + Vector2d(50, 0), up, level);
  b.Object("trash_can", o + Vector2d(52.5, 0.5), level);
  b.Object("trash_can", o + Vector2d(59.5, 18.0), level);
  // Walkable floor.
  b.Walk(o + Vector2d(0.3, 6.3), o + Vector2d(47.7, 9.3), level);
  b.Walk(o + Vector2d(0.3, 20.7), o + Vector2d(47.7, 23.7), level);
  b.Walk(o + Vector2d(0.3, 9.6), o + Vector2d(3.3, 20.4), level);
  b.Walk(o + Vector2d(44.7, 9.6), o + Vector2d(47.7, 20.4), level);
  b.Walk(o + Vector2d(48.5, 0.5), o + Vector2d(59.5, 29.5), level);
  const double sign = level % 2 == 0 ? 1.0 : -1.0;
  b.Steel(o + Vector2d(10, 7.8), level, 2.5, 10.0 * sign);
  b.Steel(o + Vector2d(30, 22.2), level, 3.0, -15.0 * sign);
  b.Steel(o + Vector2d(57, 27), level, 2.5, 12.0 * sign);   // elevator shaft
  b.Steel(o + Vector2d(1.8, 15), level, 2.0, -8.0 * sign);
}

void BuildHospital(Builder& b, World& w) {
  BuildHospitalFloor(b, {0, 0}, 0, false);
  b.Route({54, 3}, 0, false);
  b.Route({54, 7.8}, 0);
  b.Route({1.8, 7.8}, 0);
  b.Route({1.8, 22.2}, 0);
  b.Route({54, 22.2}, 0);
  b.Route({54, 15}, 0);
  b.Route({46.2, 15}, 0);
  b.Route({46.2, 7.8}, 0);
  b.Route({25, 7.8}, 0);
  w.bounds_lo = {0, 0};
  w.bounds_hi = {60, 30};
}

// The campus: 9 hospital-like buildings × 10 floors, 80 m apart along x,
// joined by an outdoor path at y = −4 with street furniture. Sized for the
// 10k-node scale runs (DESIGN §8): the base route detects ≈ 127 distinct
// static objects per floor in ≥ 3 frames, so 90 floors give > 10k (the
// earlier 6 × 8 gave 6.2k; docs/DATASETS.md "Worlds").
constexpr int kCampusBuildings = 9;
constexpr int kCampusFloors = 10;

void BuildCampus(Builder& b, World& w) {
  for (int bi = 0; bi < kCampusBuildings; ++bi) {
    for (int L = 0; L < kCampusFloors; ++L) BuildHospitalFloor(b, {80.0 * bi, 0}, L, L == 0);
  }
  // Outdoor path y −6 … −2, x −10 … 80·B.
  const double x_end = 80.0 * kCampusBuildings;
  const char* const kStreet[] = {"sign", "trash_can", "plant", "fire_hydrant", "billboard", "pillar", "chair"};
  int i = 0;
  for (double x = -6.0; x < x_end; x += 7.0, ++i) {
    const double y = (i % 2 == 0) ? -1.2 : -6.8;
    b.Object(kStreet[i % 7], {x, y}, 0);
    if (i % 5 == 2) b.Object("table", {x + 1.0, y}, 0);
  }
  b.Walk({-10, -6}, {x_end, -2}, 0);
  b.Route({-5, -4}, 0);
  for (int bi = 0; bi < kCampusBuildings; ++bi) {
    const Vector2d o(80.0 * bi, 0);
    const Vector2d lift = o + Vector2d(57, 27);
    b.Route(o + Vector2d(54, -4), 0);
    b.Route(o + Vector2d(54, 3), 0, false);
    for (int L = 0; L < kCampusFloors; ++L) {
      if (L == 0) b.Route(o + Vector2d(54, 7.8), L);
      b.Route(o + Vector2d(54, 22.2), L);
      b.Route(o + Vector2d(1.8, 22.2), L);
      b.Route(o + Vector2d(1.8, 7.8), L);
      b.Route(o + Vector2d(54, 7.8), L);
      b.Route(o + Vector2d(54, 22.2), L);
      // Ride to the next floor (or back down from the top).
      const bool top = L + 1 == kCampusFloors;
      b.Route(lift, L, false, top ? 4.0 * (kCampusFloors - 1) : 8.0);
      if (!top) b.Route(lift, L + 1, false);
    }
    b.Route(lift, 0, false);
    b.Route(o + Vector2d(54, 7.8), 0);
    b.Route(o + Vector2d(54, 3), 0, false);
    b.Route(o + Vector2d(54, -4), 0);
  }
  b.Route({x_end - 10, -4}, 0);
  w.levels = kCampusFloors;
  w.bounds_lo = {-10, -8};
  w.bounds_hi = {x_end, 30};
}

}  // namespace

const std::vector<std::string>& ClassColours(const std::string& cls) {
  static const std::map<std::string, std::vector<std::string>> kColours = {
      {"door", {"brown", "white", "grey"}},   {"fire_hydrant", {"red"}},
      {"sign", {"green", "white", "blue"}},   {"billboard", {"white", "blue", "yellow"}},
      {"pillar", {"grey", "white"}},          {"chair", {"blue", "red", "black"}},
      {"table", {"brown", "white"}},          {"trash_can", {"grey", "green", "black"}},
      {"fire_extinguisher", {"red"}},         {"plant", {"green"}},
      {"person", {"black", "blue", "white", "red"}}};
  static const std::vector<std::string> kNone = {"grey"};
  const auto it = kColours.find(cls);
  return it == kColours.end() ? kNone : it->second;
}

Eigen::Vector3d ClassSize(const std::string& cls) {
  static const std::map<std::string, Eigen::Vector3d> kSize = {
      {"door", {0.9, 0.05, 2.0}},      {"fire_hydrant", {0.6, 0.2, 0.8}}, {"sign", {0.4, 0.02, 0.3}},
      {"billboard", {1.2, 0.03, 0.9}}, {"pillar", {0.4, 0.4, 3.0}},      {"chair", {0.5, 0.5, 0.9}},
      {"table", {1.2, 0.8, 0.75}},     {"trash_can", {0.4, 0.4, 0.7}},   {"fire_extinguisher", {0.2, 0.2, 0.5}},
      {"plant", {0.5, 0.5, 1.2}},      {"person", {0.5, 0.5, 1.75}}};
  const auto it = kSize.find(cls);
  return it == kSize.end() ? Eigen::Vector3d(0.5, 0.5, 0.5) : it->second;
}

bool IsMovableClass(const std::string& cls) {
  return cls == "chair" || cls == "table" || cls == "trash_can" || cls == "plant" || cls == "sign" ||
         cls == "billboard";
}

core::Result<World> BuildWorld(const std::string& name, std::uint64_t seed) {
  World world;
  world.name = name;
  Rng rng(MixSeed(seed, 1));
  Builder builder(&world, &rng);
  if (name == "hallway") {
    BuildHallway(builder, world);
  } else if (name == "hospital") {
    BuildHospital(builder, world);
  } else if (name == "campus") {
    BuildCampus(builder, world);
  } else {
    return core::InvalidArgument("unknown world '" + name + "' (hallway, hospital, campus)", "--world");
  }
  return world;
}

}  // namespace oltsm::dataset
