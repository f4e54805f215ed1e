#pragma once
// A small world simulator for the mapping tests: ground-truth objects, a
// robot trajectory, a ZED2-like sensor with the noise of DESIGN §7 (stereo
// depth σ_z = z²σ_d/(fB), heading noise, misses, false detections), frames in
// the shape the mapper takes, a scorer, and a brute-force PlaceMatcher test
// double (translation RANSAC over the component layouts) standing in for the
// localization engine until it exists.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "core/frame.h"
#include "core/loop_closure.h"
#include "core/mapper.h"

namespace oltsm::sim {

struct SimObject {
  int id = 0;
  std::string cls;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  std::set<int> absent_in;  // session numbers in which it is gone
};

struct World {
  std::vector<SimObject> objects;
  int Add(const std::string& cls, const Eigen::Vector3d& p);
};

struct SensorModel {
  double hfov_deg = 100.0;
  double vfov_deg = 60.0;
  double min_range_m = 0.5;
  double max_range_m = 15.0;
  double disparity_sigma_px = 0.0;  // 0 = noise-free depth
  double focal_px = 700.0;
  double baseline_m = 0.12;
  double lateral_sigma_m = 0.0;
  double heading_sigma_deg = 0.0;
  // Compass bias fixed to the world (steel): A · exp(−|p − c|² / 2 s²) each.
  struct BiasZone {
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    double sigma_m = 2.5;
    double amplitude_deg = 0.0;
  };
  std::vector<BiasZone> bias_zones;
  double miss_rate = 0.0;
  double false_rate = 0.0;  // expected false detections per frame
  std::set<std::string> classes;  // empty = reports every class
  bool odometry = false;
  double odom_sigma_m = 0.0;  // per-frame odometry translation noise
};

// Realistic noise of issue 3: depth σ ∝ range², 3° heading, 10 % misses, 5 % false.
SensorModel RealisticSensor();

struct SimPose {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  double heading_deg = 0.0;  // true compass heading
  double t_s = 0.0;
};

// Poses along a polyline at `speed_mps`, `rate_hz`, heading along the path.
std::vector<SimPose> Polyline(const std::vector<Eigen::Vector2d>& points, double speed_mps, double rate_hz,
                              double t0_s = 0.0);

struct SimFrame {
  core::Frame frame;
  std::vector<int> truth;  // per detection: object id, or -1 for a false detection
};

// Renders one frame. `session` selects absent objects; `occluded` objects are
// not detected in this frame.
class Renderer {
 public:
  Renderer(const World& world, SensorModel sensor, std::uint32_t seed) : world_(world), sensor_(std::move(sensor)), rng_(seed) {}
  SimFrame Render(const SimPose& pose, const std::string& robot, const std::string& boot, std::int64_t seq,
                  int session, const std::set<int>& occluded = {});
  static core::Extrinsics CameraExtrinsics();

 private:
  const World& world_;
  SensorModel sensor_;
  std::mt19937 rng_;
  Eigen::Vector3d odom_p_ = Eigen::Vector3d::Zero();
  bool has_last_ = false;
  SimPose last_;
};

// Map settings with the default ten classes.
core::MapSettings TestSettings();

// Votes detection truth per node; scores a map against the world.
struct MapScore {
  int qualifying = 0;   // objects seen in ≥ m frames spanning ≥ 0.3 s
  int covered = 0;      // qualifying objects with ≥ 1 node
  int nodes = 0;        // live active nodes
  int true_nodes = 0;   // nodes whose majority vote is a real object
  int duplicates = 0;   // true nodes beyond the first per object
  double recall() const { return qualifying ? double(covered) / qualifying : 1.0; }
  double precision() const { return nodes ? double(true_nodes) / nodes : 1.0; }
  double duplicate_rate() const { return covered ? double(duplicates) / covered : 0.0; }
};

class Scorer {
 public:
  void Record(const SimFrame& f, const core::MappingResult& r);
  MapScore Score(const core::Graph& graph) const;
  // The majority object of a node (aliases resolved); -2 if it has no votes.
  int ObjectOf(const core::Graph& graph, core::NodeId node) const;
  // Associations whose detection truth differs from the node's majority.
  int WrongAssociations(const core::Graph& graph) const;
  // Associations of real objects recorded so far.
  int Associations() const { return static_cast<int>(votes_.size()); }

 private:
  struct Seen {
    int frames = 0;
    double first = 0, last = 0;
  };
  std::map<int, Seen> seen_;
  std::vector<std::pair<core::NodeId, int>> votes_;  // (node as reported, truth)
};

// Brute-force place matcher (test double for the localization engine):
// translation hypotheses from same-class pairs against the component
// layouts, ≥ max(3, n − 1) of n query objects within 0.4 m + 3 % of distance; AMBIGUOUS when the
// runner-up at a different place has at least best − 1 inliers.
class LayoutPlaceMatcher : public core::PlaceMatcher {
 public:
  core::Result<core::PlaceMatch> Match(const core::Graph& graph, const core::ComponentLayouts& layouts,
                                       const core::PlaceQuery& query) override;
  int calls = 0;
};

// Feeds frames to `mapper`, recording them in `scorer`; fails the test on an error.
void Drive(core::Mapper& mapper, const std::vector<SimFrame>& frames, Scorer* scorer,
           std::vector<core::MappingResult>* results = nullptr);

}  // namespace oltsm::sim
