#include "clients/dataset/generator.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <unordered_map>

#include "clients/dataset/dataset_io.h"
#include "clients/dataset/random.h"
#include "clients/dataset/sensor_model.h"
#include "clients/dataset/wire_json.h"
#include "core/frame.h"
#include "core/map_settings.h"

namespace oltsm::dataset {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;

// ---------------------------------------------------------------- sessions

SessionSpec Base(const std::string& name, const std::string& description) {
  SessionSpec s;
  s.name = name;
  s.description = description;
  return s;
}

std::vector<SessionSpec> FiveSessions(const std::string& p) {
  std::vector<SessionSpec> t;
  SessionSpec s0 = Base(p + "0", "base: forward, lane 0.75 m right of centre, odometry");
  s0.long_term_changes = false;
  t.push_back(s0);
  SessionSpec s1 = Base(p + "1", "viewpoint: reverse direction, lane 1.5 m from the base lane, no odometry");
  s1.reverse = true;
  s1.odometry = false;
  s1.day = 7;
  t.push_back(s1);
  SessionSpec s2 = Base(p + "2", "time of day: recall −5 %, score −0.05, chairs moved p 0.3, new pedestrians");
  s2.recall_scale = 0.95;
  s2.score_offset = -0.05;
  s2.chair_move_p = 0.3;
  s2.pedestrian_density = 0.05;
  s2.day = 14;
  s2.start_hour = 18.0;
  t.push_back(s2);
  SessionSpec s3 = Base(p + "3", "illumination: recall −30 % beyond 8 m, score −0.15, 10 % sign/billboard confusion");
  s3.far_recall_scale = 0.7;
  s3.score_offset = -0.15;
  s3.confusion_p = 0.1;
  s3.colour_error_p = 0.15;
  s3.odometry = false;
  s3.day = 21;
  s3.start_hour = 21.0;
  t.push_back(s3);
  SessionSpec s4 = Base(p + "4", "pedestrians 0.3 per m², 20 % of detections occluded");
  s4.pedestrian_density = 0.3;
  s4.occluded_fraction = 0.2;
  s4.day = 28;
  s4.start_hour = 12.0;
  t.push_back(s4);
  return t;
}

// ---------------------------------------------------------------- geometry

// Segments p–q and a–b cross (proper intersection, or touching).
bool SegmentsCross(const Vector2d& p, const Vector2d& q, const Vector2d& a, const Vector2d& b) {
  auto orient = [](const Vector2d& o, const Vector2d& u, const Vector2d& v) {
    return (u.x() - o.x()) * (v.y() - o.y()) - (u.y() - o.y()) * (v.x() - o.x());
  };
  const double d1 = orient(a, b, p), d2 = orient(a, b, q), d3 = orient(p, q, a), d4 = orient(p, q, b);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0)) && d1 != 0 && d2 != 0 && d3 != 0 && d4 != 0;
}

// Uniform grid over (level, x, y) cells for objects and walls.
class Grid {
 public:
  static constexpr double kCell = 8.0;
  static std::int64_t Key(int level, int cx, int cy) {
    return (static_cast<std::int64_t>(level) << 40) ^ (static_cast<std::int64_t>(cx + 100000) << 20) ^
           static_cast<std::int64_t>(cy + 100000);
  }
  static int Cell(double v) { return static_cast<int>(std::floor(v / kCell)); }
  void Insert(int level, const Vector2d& lo, const Vector2d& hi, int index) {
    for (int cx = Cell(lo.x()); cx <= Cell(hi.x()); ++cx) {
      for (int cy = Cell(lo.y()); cy <= Cell(hi.y()); ++cy) cells_[Key(level, cx, cy)].push_back(index);
    }
  }
  // Indices in the cells overlapping [lo, hi]; may repeat.
  void Query(int level, const Vector2d& lo, const Vector2d& hi, std::vector<int>* out) const {
    out->clear();
    for (int cx = Cell(lo.x()); cx <= Cell(hi.x()); ++cx) {
      for (int cy = Cell(lo.y()); cy <= Cell(hi.y()); ++cy) {
        const auto it = cells_.find(Key(level, cx, cy));
        if (it != cells_.end()) out->insert(out->end(), it->second.begin(), it->second.end());
      }
    }
  }

 private:
  std::unordered_map<std::int64_t, std::vector<int>> cells_;
};

class LineOfSight {
 public:
  explicit LineOfSight(const std::vector<Wall>& walls) : walls_(walls), mark_(walls.size(), 0) {
    for (std::size_t i = 0; i < walls.size(); ++i) {
      const Wall& w = walls[i];
      grid_.Insert(w.level, w.a.cwiseMin(w.b), w.a.cwiseMax(w.b), static_cast<int>(i));
    }
  }
  bool Clear(int level, const Vector2d& from, const Vector2d& to) {
    grid_.Query(level, from.cwiseMin(to), from.cwiseMax(to), &scratch_);
    ++stamp_;
    for (const int i : scratch_) {
      if (mark_[static_cast<std::size_t>(i)] == stamp_) continue;
      mark_[static_cast<std::size_t>(i)] = stamp_;
      const Wall& w = walls_[static_cast<std::size_t>(i)];
      if (SegmentsCross(from, to, w.a, w.b)) return false;
    }
    return true;
  }

 private:
  const std::vector<Wall>& walls_;
  Grid grid_;
  std::vector<int> scratch_;
  std::vector<std::uint32_t> mark_;
  std::uint32_t stamp_ = 0;
};


// ---------------------------------------------------------------- changes

struct SessionObjects {
  std::vector<int> present;  // indices into the dataset's object list (static)
};

// Applies one session's long-term changes to the base objects; new objects
// (moved copies, additions) are appended to `objects`.
SessionObjects ApplyChanges(const World& world, const SessionSpec& spec, std::uint64_t seed, int session_index,
                            std::size_t base_count, std::vector<WorldObject>* objects, LineOfSight* los) {
  SessionObjects out;
  Rng rng(MixSeed(seed, 100 + static_cast<std::uint64_t>(session_index)));
  for (std::size_t i = 0; i < base_count; ++i) {
    const WorldObject& o = (*objects)[i];
    if (!spec.long_term_changes || !o.movable) {
      out.present.push_back(static_cast<int>(i));
      continue;
    }
    const double u = rng.Uniform();
    bool move = u >= spec.remove_p && u < spec.remove_p + spec.move_p;
    if (u < spec.remove_p) continue;  // removed
    if (!move && o.cls == "chair" && rng.Bernoulli(spec.chair_move_p)) move = true;
    if (!move) {
      out.present.push_back(static_cast<int>(i));
      continue;
    }
    // Moved 0.5–2 m: along its wall when wall-mounted, else any direction
    // that does not cross a wall. Kept in place after 8 failed tries.
    WorldObject moved = o;
    bool placed = false;
    for (int attempt = 0; attempt < 8 && !placed; ++attempt) {
      const double dist = rng.Uniform(0.5, 2.0);
      Vector2d dir;
      if (o.wall_mounted) {
        dir = Vector2d(-o.normal.y(), o.normal.x()) * (rng.Bernoulli(0.5) ? 1.0 : -1.0);
      } else {
        const double a = rng.Uniform(0.0, 2.0 * std::numbers::pi);
        dir = Vector2d(std::cos(a), std::sin(a));
      }
      const Vector2d from = o.position.head<2>();
      const Vector2d to = from + dist * dir;
      if (los->Clear(o.level, from, to) && los->Clear(o.level, from, to + 0.3 * dir)) {
        moved.position.head<2>() = to;
        placed = true;
      }
    }
    if (!placed) {
      out.present.push_back(static_cast<int>(i));
      continue;
    }
    moved.id = static_cast<int>(objects->size()) + 1;
    moved.moved_from = o.id;
    moved.sessions.clear();
    objects->push_back(moved);
    out.present.push_back(moved.id - 1);
  }
  if (spec.long_term_changes && !world.walk_areas.empty()) {
    // Additions: new movable objects on free floor, Poisson(add_p · N).
    static const char* const kNew[] = {"chair", "trash_can", "plant", "table"};
    const int n_add = rng.Poisson(spec.add_p * static_cast<double>(base_count));
    for (int k = 0; k < n_add; ++k) {
      const WalkArea& a = world.walk_areas[rng.UniformInt(world.walk_areas.size())];
      WorldObject n;
      n.cls = kNew[rng.UniformInt(4)];
      n.level = a.level;
      // Against the area's long edge, where furniture stands.
      const bool along_x = (a.hi.x() - a.lo.x()) >= (a.hi.y() - a.lo.y());
      Vector2d p(rng.Uniform(a.lo.x(), a.hi.x()), rng.Uniform(a.lo.y(), a.hi.y()));
      if (along_x) p.y() = rng.Bernoulli(0.5) ? a.lo.y() + 0.2 : a.hi.y() - 0.2;
      if (!along_x) p.x() = rng.Bernoulli(0.5) ? a.lo.x() + 0.2 : a.hi.x() - 0.2;
      const Vector3d base_z = ClassSize(n.cls);
      n.position = Vector3d(p.x(), p.y(), kLevelHeightM * a.level + 0.5 * base_z.z());
      n.size = base_z;
      const std::vector<std::string>& colours = ClassColours(n.cls);
      n.colour = colours[rng.UniformInt(colours.size())];
      n.movable = true;
      n.id = static_cast<int>(objects->size()) + 1;
      objects->push_back(n);
      out.present.push_back(n.id - 1);
    }
  }
  return out;
}

std::vector<int> MakePedestrians(const World& world, const SessionSpec& spec, std::uint64_t seed, int session_index,
                                 std::vector<WorldObject>* objects) {
  std::vector<int> out;
  Rng rng(MixSeed(seed, 300 + static_cast<std::uint64_t>(session_index)));
  for (const WalkArea& a : world.walk_areas) {
    const Vector2d ext = a.hi - a.lo;
    const int n = rng.Poisson(spec.pedestrian_density * ext.x() * ext.y());
    const bool along_x = ext.x() >= ext.y();
    for (int k = 0; k < n; ++k) {
      WorldObject p;
      p.cls = "person";
      p.dynamic = true;
      p.level = a.level;
      p.size = ClassSize("person");
      const std::vector<std::string>& colours = ClassColours("person");
      p.colour = colours[rng.UniformInt(colours.size())];
      if (along_x) {
        const double y = rng.Uniform(a.lo.y(), a.hi.y());
        p.walk_a = {a.lo.x(), y};
        p.walk_b = {a.hi.x(), y};
      } else {
        const double x = rng.Uniform(a.lo.x(), a.hi.x());
        p.walk_a = {x, a.lo.y()};
        p.walk_b = {x, a.hi.y()};
      }
      p.speed_mps = rng.Uniform(sensor::kPedestrianSpeedMin, sensor::kPedestrianSpeedMax);
      p.phase_s = rng.Uniform(0.0, 2.0 * (p.walk_b - p.walk_a).norm() / p.speed_mps);
      p.position = Vector3d(p.walk_a.x(), p.walk_a.y(), kLevelHeightM * a.level + 0.88);
      p.id = static_cast<int>(objects->size()) + 1;
      objects->push_back(p);
      out.push_back(p.id - 1);
    }
  }
  return out;
}

// ---------------------------------------------------------------- motion

struct Pose {
  Vector2d p = Vector2d::Zero();
  double yaw = 0.0;  // ENU, radians
  int level = 0;
  bool in_elevator = false;
};

struct Segment {
  enum Kind { kMove, kTurn, kWait } kind = kMove;
  Pose start;
  Vector2d end_p = Vector2d::Zero();
  double end_yaw = 0.0;
  double duration = 0.0;
};

std::vector<Waypoint> LaneRoute(std::vector<Waypoint> route, const SessionSpec& spec) {
  if (spec.reverse) {
    std::reverse(route.begin(), route.end());
    // Pauses belong to the waypoint *before* a ride: shift them.
    for (std::size_t i = 0; i + 1 < route.size(); ++i) {
      if (route[i].level != route[i + 1].level || route[i].pause_s > 0 || route[i + 1].pause_s > 0) {
        if (route[i + 1].pause_s > 0 && route[i].pause_s == 0) std::swap(route[i].pause_s, route[i + 1].pause_s);
      }
    }
  }
  std::vector<Waypoint> out = route;
  const std::size_t n = route.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (!route[i].lane) continue;
    // Previous / next distinct points in the plane.
    Vector2d d_in = Vector2d::Zero(), d_out = Vector2d::Zero();
    for (std::size_t j = i; j > 0; --j) {
      const Vector2d d = route[i].p - route[j - 1].p;
      if (d.norm() > 1e-6) {
        d_in = d.normalized();
        break;
      }
    }
    for (std::size_t j = i + 1; j < n; ++j) {
      const Vector2d d = route[j].p - route[i].p;
      if (d.norm() > 1e-6) {
        d_out = d.normalized();
        break;
      }
    }
    if (d_in.isZero()) d_in = d_out;
    if (d_out.isZero()) d_out = d_in;
    // Right normals; miter join: offset = lane · (n1 + n2) / (1 + n1·n2).
    const Vector2d n1(d_in.y(), -d_in.x()), n2(d_out.y(), -d_out.x());
    const double denom = 1.0 + n1.dot(n2);
    if (denom < 1e-3) continue;  // U-turn: no offset
    out[i].p = route[i].p + spec.lane_m * (n1 + n2) / denom;
  }
  return out;
}

std::vector<Segment> PlanMotion(const std::vector<Waypoint>& route, const SessionSpec& spec) {
  std::vector<Segment> plan;
  if (route.empty()) return plan;
  Pose pose;
  pose.p = route[0].p;
  pose.level = route[0].level;
  for (std::size_t j = 1; j < route.size(); ++j) {
    const Vector2d d = route[j].p - route[0].p;
    if (d.norm() > 1e-6) {
      pose.yaw = std::atan2(d.y(), d.x());
      break;
    }
  }
  const double omega = sensor::kTurnRateDegPerS * kDeg;
  for (std::size_t i = 0; i + 1 < route.size(); ++i) {
    const bool ride = route[i].level != route[i + 1].level;
    if (route[i].pause_s > 0) {
      Segment s;
      s.kind = Segment::kWait;
      s.start = pose;
      s.start.in_elevator = ride;
      s.end_p = pose.p;
      s.end_yaw = pose.yaw;
      s.duration = route[i].pause_s;
      plan.push_back(s);
    }
    if (ride) {
      pose.level = route[i + 1].level;
      continue;
    }
    const Vector2d seg = route[i + 1].p - pose.p;
    const double len = seg.norm();
    if (len < 1e-6) continue;
    const double target = std::atan2(seg.y(), seg.x());
    const double turn = std::remainder(target - pose.yaw, 2.0 * std::numbers::pi);
    if (std::abs(turn) > 1e-6) {
      Segment s;
      s.kind = Segment::kTurn;
      s.start = pose;
      s.end_p = pose.p;
      s.end_yaw = pose.yaw + turn;
      s.duration = std::abs(turn) / omega;
      plan.push_back(s);
      pose.yaw += turn;
    }
    Segment s;
    s.kind = Segment::kMove;
    s.start = pose;
    s.end_p = route[i + 1].p;
    s.end_yaw = pose.yaw;
    s.duration = len / spec.speed_mps;
    plan.push_back(s);
    pose.p = route[i + 1].p;
  }
  return plan;
}

Pose PoseAt(const Segment& s, double t_in) {
  const double f = s.duration > 0 ? std::clamp(t_in / s.duration, 0.0, 1.0) : 1.0;
  Pose p = s.start;
  p.p = s.start.p + f * (s.end_p - s.start.p);
  p.yaw = s.start.yaw + f * (s.end_yaw - s.start.yaw);
  return p;
}

// ---------------------------------------------------------------- output

std::string Vec3Json(const Vector3d& v) {
  return fmt::format(R"({{"x":{},"y":{},"z":{}}})", Fixed(v.x(), 4), Fixed(v.y(), 4), Fixed(v.z(), 4));
}

double Wrap360(double deg) {
  double d = std::fmod(deg, 360.0);
  if (d < 0) d += 360.0;
  return d;
}

const std::vector<std::string>& Palette() {
  static const std::vector<std::string> kPalette = {"black", "blue", "brown", "green", "grey",
                                                    "red",   "white", "yellow"};
  return kPalette;
}


// Heading bias field fixed to the world (degrees).
double BiasField(const World& world, const Vector2d& p, int level) {
  // bias = 2°·sin(x/11)·cos(y/7) + Σ A_k exp(−|p − c_k|² / 2 s_k²)
  double b = sensor::kBackgroundBiasDeg * std::sin(p.x() / 11.0) * std::cos(p.y() / 7.0);
  for (const SteelZone& z : world.steel_zones) {
    if (z.level != level) continue;
    const double d2 = (p - z.centre).squaredNorm();
    if (d2 > 25.0 * z.sigma_m * z.sigma_m) continue;
    b += z.amplitude_deg * std::exp(-d2 / (2.0 * z.sigma_m * z.sigma_m));
  }
  return b;
}

struct FovCheck {
  bool inside = false;
  bool edge = false;
  double range = 0.0;
};

FovCheck CheckFov(const Vector3d& cam_p) {
  FovCheck c;
  c.range = cam_p.norm();
  if (cam_p.z() <= 0.0 || c.range < sensor::kMinRangeM || c.range > sensor::kMaxRangeM) return c;
  const double az = std::atan2(cam_p.x(), cam_p.z()) / kDeg;
  const double el = std::atan2(cam_p.y(), cam_p.z()) / kDeg;
  const double ha = 0.5 * sensor::kHfovDeg, va = 0.5 * sensor::kVfovDeg;
  if (std::abs(az) > ha || std::abs(el) > va) return c;
  c.inside = true;
  c.edge = std::abs(az) > ha - sensor::kTruncationMarginDeg || std::abs(el) > va - sensor::kTruncationMarginDeg;
  return c;
}

core::Status GenerateSession(const World& world, const std::vector<WorldObject>& objects,
                             const std::vector<int>& statics, const std::vector<int>& people,
                             const SessionSpec& spec, int session_index, const GenerateOptions& options,
                             bool with_covariance, LineOfSight* los) {
  Rng rng(MixSeed(options.seed, 200 + static_cast<std::uint64_t>(session_index)));
  // Static objects of this session, by grid cell; pedestrians by level.
  Grid grid;
  for (const int i : statics) {
    const WorldObject& o = objects[static_cast<std::size_t>(i)];
    grid.Insert(o.level, o.position.head<2>(), o.position.head<2>(), i);
  }
  std::map<int, std::vector<int>> people_by_level;
  for (const int i : people) people_by_level[objects[static_cast<std::size_t>(i)].level].push_back(i);

  const std::vector<Segment> plan = PlanMotion(LaneRoute(world.route, spec), spec);
  double total = 0.0;
  for (const Segment& s : plan) total += s.duration;
  if (options.max_duration_s > 0) total = std::min(total, options.max_duration_s);

  const core::Extrinsics extrinsics = GeneratorExtrinsics();
  const Eigen::Isometry3d cam_T_body = extrinsics.body_T_cam.inverse();
  const std::string lower = [&] {
    std::string s = spec.name;
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
  }();
  const std::string robot_id = world.name + "-" + lower;
  const std::string boot_id = fmt::format("{}-{}-seed{}", world.name, lower, options.seed);
  const std::int64_t period_ns = static_cast<std::int64_t>(std::llround(1e9 / spec.rate_hz));
  const std::int64_t start_sec = 1700000000LL + 86400LL * spec.day +
                                 static_cast<std::int64_t>(std::llround(spec.start_hour * 3600.0));
  // Heading drift and odometry state.
  const double drift0 = rng.Uniform(-sensor::kSessionOffsetMaxDeg, sensor::kSessionOffsetMaxDeg);
  double drift_walk = 0.0;
  const double odom_scale = 1.0 + rng.Normal(0.0, sensor::kOdomScaleSigma);
  const double odom_yaw_scale = 1.0 + rng.Normal(0.0, sensor::kOdomYawScaleSigma);
  const double gyro_bias = rng.Normal(0.0, sensor::kOdomGyroBiasDegPerMin) * kDeg / 60.0;
  Vector2d odom_p = Vector2d::Zero();
  double odom_yaw = 0.0;
  Pose prev_pose;
  bool have_prev = false;

  const std::string frames_path = options.out_dir + "/" + spec.name + ".frames.jsonl";
  const std::string truth_path = options.out_dir + "/" + spec.name + ".truth.jsonl";
  std::ofstream frames_out(frames_path, std::ios::binary | std::ios::trunc);
  std::ofstream truth_out(truth_path, std::ios::binary | std::ios::trunc);
  if (!frames_out || !truth_out) return core::Internal("cannot write " + frames_path);
  std::vector<int> candidates;
  std::size_t seg_index = 0;
  double seg_start = 0.0;
  const double dt = 1.0 / spec.rate_hz;
  const auto frame_count = static_cast<std::int64_t>(std::floor(total * spec.rate_hz + 1e-9)) + 1;
  for (std::int64_t k = 0; k < frame_count; ++k) {
    const double t = static_cast<double>(k) * dt;
    while (seg_index + 1 < plan.size() && t > seg_start + plan[seg_index].duration) {
      seg_start += plan[seg_index].duration;
      ++seg_index;
    }
    const Pose pose = plan.empty() ? Pose{} : PoseAt(plan[seg_index], t - seg_start);
    const Vector3d body_world(pose.p.x(), pose.p.y(), kLevelHeightM * pose.level);
    const double heading_true = core::CompassDegFromYawEnu(pose.yaw);
    if (k > 0) drift_walk += rng.Normal(0.0, sensor::kDriftWalkDegPerSqrtS * std::sqrt(dt));
    const double heading_error = BiasField(world, pose.p, pose.level) + drift0 + drift_walk +
                                 rng.Normal(0.0, sensor::kHeadingWhiteSigmaDeg);
    const double heading_meas = Wrap360(heading_true + heading_error);

    core::Frame frame;
    frame.robot_id = robot_id;
    frame.boot_id = boot_id;
    frame.seq = k + 1;
    const std::int64_t ns = k * period_ns;
    frame.stamp = core::Stamp{start_sec + ns / 1000000000LL, static_cast<std::uint32_t>(ns % 1000000000LL)};
    frame.detections_frame = core::SensorFrame::kCamera;
    frame.attitude.compass_heading_deg = heading_meas;
    frame.extrinsics = extrinsics;
    if (spec.odometry) {
      if (have_prev) {
        // Body-frame increment of the true motion, corrupted:
        //   ds' = ds·(1 + ε_s) + n_s,  dψ' = dψ·(1 + ε_ψ) + b_g·Δt + n_ψ
        const Vector2d dw = pose.p - prev_pose.p;
        const double c = std::cos(prev_pose.yaw), s = std::sin(prev_pose.yaw);
        const Vector2d db(c * dw.x() + s * dw.y(), -s * dw.x() + c * dw.y());
        const double dyaw = std::remainder(pose.yaw - prev_pose.yaw, 2.0 * std::numbers::pi);
        const Vector2d db_m = db * odom_scale + Vector2d(rng.Normal(0.0, sensor::kOdomStepSigmaM),
                                                         rng.Normal(0.0, sensor::kOdomStepSigmaM));
        const double dyaw_m =
            dyaw * odom_yaw_scale + gyro_bias * dt + rng.Normal(0.0, sensor::kOdomStepSigmaDeg * kDeg);
        const double oc = std::cos(odom_yaw), os = std::sin(odom_yaw);
        odom_p += Vector2d(oc * db_m.x() - os * db_m.y(), os * db_m.x() + oc * db_m.y());
        odom_yaw += dyaw_m;
      }
      Eigen::Isometry3d odom_T_body = Eigen::Isometry3d::Identity();
      odom_T_body.translation() = Vector3d(odom_p.x(), odom_p.y(), 0.0);
      odom_T_body.linear() = Eigen::AngleAxisd(odom_yaw, Vector3d::UnitZ()).toRotationMatrix();
      frame.odom_T_body = odom_T_body;
    }
    prev_pose = pose;
    have_prev = true;

    // world → camera with the TRUE heading, through core/frames.h so that the
    // server's heading_p = heading_R_body · body_T_cam · cam_p inverts it.
    core::Attitude truth_attitude;
    truth_attitude.compass_heading_deg = heading_true;
    const Eigen::Matrix3d heading_R_body = core::HeadingRotationFromBody(truth_attitude);
    const Vector3d cam_world = body_world + heading_R_body * extrinsics.body_T_cam.translation();
    auto to_cam = [&](const Vector3d& world_p) {
      return Vector3d(cam_T_body * (heading_R_body.transpose() * (world_p - body_world)));
    };

    struct TruthDet {
      int object_id = 0;  // 0 = false detection
      std::string cls;
      double range = 0.0;
      bool occluded = false;
      bool edge = false;
    };
    std::vector<core::Detection> dets;
    std::vector<TruthDet> truths;
    std::vector<std::pair<int, double>> visible;
    int n_true = 0;
    auto observe = [&](const WorldObject& o, const Vector3d& world_p) {
      const Vector3d cam_p = to_cam(world_p);
      const FovCheck fov = CheckFov(cam_p);
      if (!fov.inside) return;
      if (o.wall_mounted && o.normal.dot(cam_world.head<2>() - world_p.head<2>()) <= 0.0) return;
      if (!los->Clear(o.level, cam_world.head<2>(), world_p.head<2>())) return;
      visible.emplace_back(o.id, fov.range);
      const bool occluded = rng.Bernoulli(spec.occluded_fraction);
      double p = sensor::Recall(fov.range) * spec.recall_scale;
      if (fov.range > spec.far_from_m) p *= spec.far_recall_scale;
      if (fov.edge) p *= sensor::kKittiRecallTruncated1 / sensor::kKittiRecallTruncated0;
      if (occluded) p *= sensor::kKittiRecallOccluded2 / sensor::kKittiRecallOccluded0;
      if (!rng.Bernoulli(p)) return;
      const double noise_scale = occluded ? sensor::kOccludedNoiseScale : 1.0;
      const double sigma_z = sensor::DepthSigma(cam_p.z()) * noise_scale;
      const double sigma_lat = sensor::LateralSigma(fov.range) * noise_scale;
      // Stereo: depth error along the ray, p' = p · z'/z; lateral error in x, y.
      const double z_meas = std::max(0.1, cam_p.z() + rng.Normal(0.0, sigma_z));
      const double lat_x = rng.Normal(0.0, sigma_lat);
      const double lat_y = rng.Normal(0.0, sigma_lat);
      core::Detection d;
      d.centre = cam_p * (z_meas / cam_p.z()) + Vector3d(lat_x, lat_y, 0.0);
      d.class_name = o.cls;
      if ((o.cls == "sign" || o.cls == "billboard") && rng.Bernoulli(spec.confusion_p)) {
        d.class_name = o.cls == "sign" ? "billboard" : "sign";
      }
      const double score = rng.Normal(sensor::kTpScoreMean - sensor::kTpScorePerM * fov.range,
                                      sensor::kTpScoreSigma) +
                           spec.score_offset - (occluded ? sensor::kOccludedScoreDrop : 0.0);
      d.score = std::clamp(score, 0.01, 0.99);
      d.colour = rng.Bernoulli(spec.colour_error_p) ? Palette()[rng.UniformInt(Palette().size())] : o.colour;
      Vector3d size = o.size;
      for (int a = 0; a < 3; ++a) size[a] *= std::max(0.5, 1.0 + rng.Normal(0.0, 0.05));
      d.size = size;
      if (with_covariance) {
        // Σ = σ_lat² diag(1, 1, 0) + σ_z² u uᵀ,  u = p / z (∂p'/∂z').
        const Vector3d u = cam_p / cam_p.z();
        Eigen::Matrix3d cov = sigma_z * sigma_z * (u * u.transpose());
        cov(0, 0) += sigma_lat * sigma_lat;
        cov(1, 1) += sigma_lat * sigma_lat;
        d.covariance = cov;
      }
      dets.push_back(d);
      truths.push_back({o.id, o.cls, fov.range, occluded, fov.edge});
      ++n_true;
    };
    if (!pose.in_elevator) {
      const Vector2d r(sensor::kMaxRangeM, sensor::kMaxRangeM);
      grid.Query(pose.level, cam_world.head<2>() - r, cam_world.head<2>() + r, &candidates);
      std::sort(candidates.begin(), candidates.end());
      candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
      for (const int i : candidates) {
        const WorldObject& o = objects[static_cast<std::size_t>(i)];
        if ((o.position.head<2>() - cam_world.head<2>()).squaredNorm() > sensor::kMaxRangeM * sensor::kMaxRangeM + 4) {
          continue;
        }
        observe(o, o.position);
      }
      const auto pit = people_by_level.find(pose.level);
      if (pit != people_by_level.end()) {
        for (const int i : pit->second) {
          const WorldObject& o = objects[static_cast<std::size_t>(i)];
          const Vector2d pp = PedestrianPosition(o, t);
          if ((pp - cam_world.head<2>()).squaredNorm() > sensor::kMaxRangeM * sensor::kMaxRangeM) continue;
          observe(o, Vector3d(pp.x(), pp.y(), o.position.z()));
        }
      }
      // False detections ~ Poisson(fp_per_tp · n_true + floor), anywhere in
      // the field of view at range U(0.5, 15) m.
      const int n_fp = rng.Poisson(sensor::kKittiFpPerTp * n_true + sensor::kFpFloorPerFrame);
      const std::vector<std::string> classes = core::DefaultLandmarkClasses();
      for (int f = 0; f < n_fp; ++f) {
        const double az = rng.Uniform(-0.5, 0.5) * sensor::kHfovDeg * kDeg;
        const double el = rng.Uniform(-0.5, 0.5) * sensor::kVfovDeg * kDeg;
        const double range = rng.Uniform(sensor::kFpMinRangeM, sensor::kFpMaxRangeM);
        core::Detection d;
        d.centre = range * Vector3d(std::tan(az), std::tan(el), 1.0).normalized();
        d.class_name = classes[rng.UniformInt(classes.size())];
        d.score = std::clamp(rng.Normal(sensor::kFpScoreMean, sensor::kFpScoreSigma) + spec.score_offset, 0.01, 0.99);
        const std::vector<std::string>& colours = ClassColours(d.class_name);
        d.colour = colours[rng.UniformInt(colours.size())];
        d.size = ClassSize(d.class_name);
        if (with_covariance) {
          const double sz = sensor::DepthSigma(d.centre.z()), sl = sensor::LateralSigma(range);
          const Vector3d u = d.centre / d.centre.z();
          Eigen::Matrix3d cov = sz * sz * (u * u.transpose());
          cov(0, 0) += sl * sl;
          cov(1, 1) += sl * sl;
          d.covariance = cov;
        }
        dets.push_back(d);
        truths.push_back({0, "", range, false, false});
      }
      // A detector's output order carries no meaning: Fisher–Yates shuffle.
      for (std::size_t i = dets.size(); i > 1; --i) {
        const std::size_t j = rng.UniformInt(i);
        std::swap(dets[i - 1], dets[j]);
        std::swap(truths[i - 1], truths[j]);
      }
    }
    frame.detections = std::move(dets);
    frames_out << EncodeFrame(frame) << '\n';

    std::string truth = fmt::format(
        R"({{"seq":{},"stamp":{{"sec":{},"nanosec":{}}},"t":{},"pose":{{"x":{},"y":{},"z":{},"yaw_enu_deg":{},"heading_deg":{}}},"level":{},"in_elevator":{},"heading_measured_deg":{},"heading_error_deg":{},"detections":[)",
        frame.seq, frame.stamp.sec, frame.stamp.nanosec, Fixed(t, 3), Fixed(body_world.x(), 4),
        Fixed(body_world.y(), 4), Fixed(body_world.z(), 4), Fixed(pose.yaw / kDeg, 4), Fixed(heading_true, 4),
        pose.level, pose.in_elevator ? "true" : "false", Fixed(heading_meas, 4), Fixed(heading_error, 4));
    for (std::size_t i = 0; i < truths.size(); ++i) {
      const TruthDet& td = truths[i];
      if (i > 0) truth += ',';
      if (td.object_id == 0) {
        truth += fmt::format(R"({{"object_id":null,"class":null,"range_m":{}}})", Fixed(td.range, 3));
      } else {
        truth += fmt::format(R"({{"object_id":{},"class":{},"range_m":{},"occluded":{},"fov_edge":{}}})",
                             td.object_id, JsonString(td.cls), Fixed(td.range, 3), td.occluded ? "true" : "false",
                             td.edge ? "true" : "false");
      }
    }
    truth += R"(],"visible_ids":[)";
    for (std::size_t i = 0; i < visible.size(); ++i) truth += fmt::format("{}{}", i ? "," : "", visible[i].first);
    truth += R"(],"visible_range_m":[)";
    for (std::size_t i = 0; i < visible.size(); ++i) {
      truth += fmt::format("{}{}", i ? "," : "", Fixed(visible[i].second, 3));
    }
    truth += "]}\n";
    truth_out << truth;
  }
  frames_out.close();
  truth_out.close();
  if (!frames_out || !truth_out) return core::Internal("write failed: " + frames_path);
  return core::Status::Ok();
}

std::string WorldJson(const World& world, const std::vector<WorldObject>& objects,
                      const std::vector<SessionSpec>& sessions, const GenerateOptions& options, bool covariance) {
  std::string out = "{\n";
  out += fmt::format("  \"format\": \"oltsm-dataset/1\",\n  \"world\": {},\n  \"seed\": {},\n",
                     JsonString(world.name), options.seed);
  out += "  \"frame\": \"ENU, metres; level L at z = 4 L\",\n  \"north_reference\": \"magnetic\",\n";
  out += fmt::format("  \"bounds\": {{\"min\": {{\"x\":{},\"y\":{}}}, \"max\": {{\"x\":{},\"y\":{}}}, \"levels\": {}}},\n",
                     Fixed(world.bounds_lo.x(), 4), Fixed(world.bounds_lo.y(), 4), Fixed(world.bounds_hi.x(), 4),
                     Fixed(world.bounds_hi.y(), 4), world.levels);
  std::string classes;
  for (const std::string& c : core::DefaultLandmarkClasses()) {
    if (!classes.empty()) classes += ',';
    classes += JsonString(c);
  }
  out += fmt::format("  \"landmark_classes\": [{}],\n  \"dynamic_classes\": [\"person\"],\n", classes);
  out += fmt::format("  \"covariance\": {},\n", covariance ? "true" : "false");
  out += "  \"sessions\": [\n";
  for (std::size_t i = 0; i < sessions.size(); ++i) {
    const SessionSpec& s = sessions[i];
    out += fmt::format(
        "    {{\"name\": {}, \"description\": {}, \"reverse\": {}, \"lane_m\": {}, \"rate_hz\": {}, "
        "\"speed_mps\": {}, \"odometry\": {}, \"long_term_changes\": {}, \"pedestrian_density\": {}}}{}\n",
        JsonString(s.name), JsonString(s.description), s.reverse ? "true" : "false", Fixed(s.lane_m, 2),
        Fixed(s.rate_hz, 1), Fixed(s.speed_mps, 2), s.odometry ? "true" : "false",
        s.long_term_changes ? "true" : "false", Fixed(s.pedestrian_density, 3), i + 1 < sessions.size() ? "," : "");
  }
  out += "  ],\n  \"objects\": [\n";
  bool first = true;
  for (const WorldObject& o : objects) {
    if (o.dynamic && o.sessions.empty()) continue;
    if (!first) out += ",\n";
    first = false;
    std::string sess;
    for (const std::string& s : o.sessions) {
      if (!sess.empty()) sess += ',';
      sess += JsonString(s);
    }
    out += fmt::format(R"(    {{"id":{},"class":{},"position":{},"size":{},"colour":{},"level":{},"dynamic":{},"sessions":[{}])",
                       o.id, JsonString(o.cls), Vec3Json(o.position), Vec3Json(o.size), JsonString(o.colour), o.level,
                       o.dynamic ? "true" : "false", sess);
    if (o.moved_from > 0) out += fmt::format(R"(,"moved_from":{})", o.moved_from);
    if (o.wall_mounted) out += fmt::format(R"(,"normal":{{"x":{},"y":{}}})", Fixed(o.normal.x(), 4), Fixed(o.normal.y(), 4));
    if (o.dynamic) {
      out += fmt::format(R"(,"walk":{{"a":{{"x":{},"y":{}}},"b":{{"x":{},"y":{}}},"speed_mps":{},"phase_s":{}}})",
                         Fixed(o.walk_a.x(), 4), Fixed(o.walk_a.y(), 4), Fixed(o.walk_b.x(), 4),
                         Fixed(o.walk_b.y(), 4), Fixed(o.speed_mps, 4), Fixed(o.phase_s, 4));
    }
    out += '}';
  }
  out += "\n  ],\n  \"walls\": [\n";
  for (std::size_t i = 0; i < world.walls.size(); ++i) {
    const Wall& wl = world.walls[i];
    out += fmt::format(R"(    {{"a":{{"x":{},"y":{}}},"b":{{"x":{},"y":{}}},"level":{}}}{})", Fixed(wl.a.x(), 4),
                       Fixed(wl.a.y(), 4), Fixed(wl.b.x(), 4), Fixed(wl.b.y(), 4), wl.level,
                       i + 1 < world.walls.size() ? ",\n" : "\n");
  }
  out += "  ]\n}\n";
  return out;
}

}  // namespace

std::vector<SessionSpec> SessionTable(const std::string& world) {
  if (world == "hallway") return FiveSessions("LH");
  if (world == "hospital") return FiveSessions("H");
  if (world == "campus") {
    std::vector<SessionSpec> all = FiveSessions("C");
    std::vector<SessionSpec> t = {all[0], all[1], all[2]};
    for (SessionSpec& s : t) s.rate_hz = 5.0;
    return t;
  }
  return {};
}

core::Extrinsics GeneratorExtrinsics() {
  // Optical → body: x_b = z_c, y_b = −x_c, z_b = −y_c; then pitched down
  // about the body's y axis (positive pitch turns x toward −z).
  Eigen::Matrix3d optical;
  optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  core::Extrinsics e;
  e.body_T_cam.linear() = Eigen::AngleAxisd(sensor::kCamPitchDownDeg * kDeg, Vector3d::UnitY()).toRotationMatrix() * optical;
  e.body_T_cam.translation() = Vector3d(sensor::kCamForwardM, 0.0, sensor::kCamUpM);
  return e;
}

Eigen::Vector2d PedestrianPosition(const WorldObject& pedestrian, double t) {
  const double len = (pedestrian.walk_b - pedestrian.walk_a).norm();
  if (len < 1e-9 || pedestrian.speed_mps <= 0) return pedestrian.walk_a;
  // Triangle wave: s ∈ [0, len], period 2·len / v.
  const double period = 2.0 * len / pedestrian.speed_mps;
  const double u = std::fmod(t + pedestrian.phase_s, period) / period;  // [0, 1)
  const double f = u < 0.5 ? 2.0 * u : 2.0 - 2.0 * u;
  return pedestrian.walk_a + f * (pedestrian.walk_b - pedestrian.walk_a);
}

core::Status GenerateDataset(const GenerateOptions& options) {
  core::Result<World> world = BuildWorld(options.world, options.seed);
  if (!world.ok()) return world.status();
  std::vector<SessionSpec> table = SessionTable(options.world);
  if (options.rate_hz > 0) {
    if (!(options.rate_hz <= 1000.0)) return core::InvalidArgument("rate must be in (0, 1000] Hz", "--rate-hz");
    for (SessionSpec& s : table) s.rate_hz = options.rate_hz;
  }
  std::vector<bool> wanted(table.size(), options.sessions.empty());
  for (const std::string& name : options.sessions) {
    bool found = false;
    for (std::size_t i = 0; i < table.size(); ++i) {
      if (table[i].name == name) wanted[i] = found = true;
    }
    if (!found) return core::InvalidArgument("unknown session '" + name + "' for world " + options.world, "--sessions");
  }
  OLTSM_RETURN_IF_ERROR(MakeDirs(options.out_dir));
  const bool covariance = options.covariance == CovarianceMode::kOn ||
                          (options.covariance == CovarianceMode::kAuto && options.world != "campus");
  LineOfSight los(world->walls);
  // Every session of the table is applied (ids stay the same whichever
  // sessions are written); only the wanted ones are generated.
  std::vector<WorldObject> objects = world->objects;
  const std::size_t base_count = objects.size();
  std::vector<SessionObjects> statics;
  for (std::size_t i = 0; i < table.size(); ++i) {
    statics.push_back(ApplyChanges(*world, table[i], options.seed, static_cast<int>(i), base_count, &objects, &los));
  }
  std::vector<std::vector<int>> people;
  for (std::size_t i = 0; i < table.size(); ++i) {
    people.push_back(MakePedestrians(*world, table[i], options.seed, static_cast<int>(i), &objects));
  }
  std::vector<SessionSpec> written;
  for (std::size_t i = 0; i < table.size(); ++i) {
    if (!wanted[i]) continue;
    written.push_back(table[i]);
    for (const int k : statics[i].present) objects[static_cast<std::size_t>(k)].sessions.push_back(table[i].name);
    for (const int k : people[i]) objects[static_cast<std::size_t>(k)].sessions.push_back(table[i].name);
  }
  for (std::size_t i = 0; i < table.size(); ++i) {
    if (!wanted[i]) continue;
    OLTSM_RETURN_IF_ERROR(GenerateSession(*world, objects, statics[i].present, people[i], table[i],
                                          static_cast<int>(i), options, covariance, &los));
  }
  return WriteFile(options.out_dir + "/world.json", WorldJson(*world, objects, written, options, covariance));
}

core::Result<std::uint64_t> DatasetChecksum(const std::string& dir) {
  if (!PathExists(dir + "/world.json")) return core::NotFound("no world.json in " + dir);
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.is_regular_file()) names.push_back(entry.path().filename().string());
  }
  if (ec) return core::Internal("cannot list " + dir + ": " + ec.message());
  std::sort(names.begin(), names.end());
  std::uint64_t h = kFnvOffset;
  for (const std::string& name : names) {
    core::Result<std::string> bytes = ReadFile(dir + "/" + name);
    if (!bytes.ok()) return bytes.status();
    h = Fnv1a64(name, h);
    h = Fnv1a64(*bytes, h);
  }
  return h;
}

}  // namespace oltsm::dataset
