#include "tests/core/sim_world.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <unordered_set>

#include "core/frames.h"

namespace oltsm::sim {
namespace {
constexpr double kDeg = std::numbers::pi / 180.0;
}

int World::Add(const std::string& cls, const Eigen::Vector3d& p) {
  SimObject o;
  o.id = static_cast<int>(objects.size());
  o.cls = cls;
  o.p = p;
  objects.push_back(o);
  return o.id;
}

SensorModel RealisticSensor() {
  SensorModel s;
  s.disparity_sigma_px = 0.1;
  s.lateral_sigma_m = 0.03;
  s.heading_sigma_deg = 3.0;
  s.miss_rate = 0.10;
  s.false_rate = 0.05 * 4;  // 5 % of ~4 detections per frame
  return s;
}

std::vector<SimPose> Polyline(const std::vector<Eigen::Vector2d>& points, double speed_mps, double rate_hz,
                              double t0_s) {
  std::vector<SimPose> out;
  const double step = speed_mps / rate_hz;
  double t = t0_s;
  for (std::size_t k = 0; k + 1 < points.size(); ++k) {
    const Eigen::Vector2d a = points[k], b = points[k + 1];
    const double len = (b - a).norm();
    const Eigen::Vector2d dir = (b - a) / len;
    const double heading = core::CompassDegFromYawEnu(std::atan2(dir.y(), dir.x()));
    for (double s = 0; s < len; s += step) {
      const Eigen::Vector2d p = a + dir * s;
      out.push_back(SimPose{Eigen::Vector3d(p.x(), p.y(), 0.0), heading, t});
      t += 1.0 / rate_hz;
    }
  }
  return out;
}

core::Extrinsics Renderer::CameraExtrinsics() {
  // Camera looking forward: cam z = body x, cam x = −body y, cam y = −body z;
  // 0.2 m forward, 0.5 m up.
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  core::Extrinsics e;
  e.body_T_cam = Eigen::Isometry3d::Identity();
  e.body_T_cam.linear() = R;
  e.body_T_cam.translation() = Eigen::Vector3d(0.2, 0.0, 0.5);
  return e;
}

SimFrame Renderer::Render(const SimPose& pose, const std::string& robot, const std::string& boot,
                          std::int64_t seq, int session, const std::set<int>& occluded) {
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  SimFrame out;
  core::Frame& f = out.frame;
  f.robot_id = robot;
  f.boot_id = boot;
  f.seq = seq;
  f.stamp = core::Stamp::FromSeconds(pose.t_s);
  f.detections_frame = core::SensorFrame::kCamera;
  f.extrinsics = CameraExtrinsics();
  double bias = 0.0;
  for (const SensorModel::BiasZone& z : sensor_.bias_zones) {
    bias += z.amplitude_deg * std::exp(-(pose.p.head<2>() - z.centre).squaredNorm() / (2.0 * z.sigma_m * z.sigma_m));
  }
  const double reported = pose.heading_deg + bias + sensor_.heading_sigma_deg * n01(rng_);
  f.attitude.compass_heading_deg = reported;
  const Eigen::Matrix3d R_true =
      Eigen::AngleAxisd(core::YawEnuFromCompassDeg(pose.heading_deg), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  if (sensor_.odometry) {
    if (has_last_) {
      // Odometry in the body frame of the last pose, with noise.
      Eigen::Vector3d step = pose.p - last_.p;
      step += sensor_.odom_sigma_m * Eigen::Vector3d(n01(rng_), n01(rng_), 0.0);
      odom_p_ += step;
    }
    Eigen::Isometry3d odom = Eigen::Isometry3d::Identity();
    odom.linear() = R_true;
    odom.translation() = odom_p_;
    f.odom_T_body = odom;
  }
  has_last_ = true;
  last_ = pose;
  const Eigen::Isometry3d cam_T_body = f.extrinsics.body_T_cam.inverse();
  auto in_view = [&](const Eigen::Vector3d& cam_p) {
    const double r = cam_p.norm();
    if (cam_p.z() <= 0 || r < sensor_.min_range_m || r > sensor_.max_range_m) return false;
    return std::abs(std::atan2(cam_p.x(), cam_p.z())) <= sensor_.hfov_deg / 2 * kDeg &&
           std::abs(std::atan2(cam_p.y(), cam_p.z())) <= sensor_.vfov_deg / 2 * kDeg;
  };
  for (const SimObject& o : world_.objects) {
    if (o.absent_in.count(session) || occluded.count(o.id)) continue;
    if (!sensor_.classes.empty() && !sensor_.classes.count(o.cls)) continue;
    const Eigen::Vector3d body_p = R_true.transpose() * (o.p - pose.p);
    Eigen::Vector3d cam_p = cam_T_body * body_p;
    if (!in_view(cam_p)) continue;
    if (u01(rng_) < sensor_.miss_rate) continue;
    const double r = cam_p.norm();
    const double sz = r * r * sensor_.disparity_sigma_px / (sensor_.focal_px * sensor_.baseline_m);
    cam_p = cam_p.normalized() * (r + sz * n01(rng_));
    cam_p += sensor_.lateral_sigma_m * Eigen::Vector3d(n01(rng_), n01(rng_), n01(rng_));
    core::Detection d;
    d.class_name = o.cls;
    d.score = std::clamp(0.8 + 0.08 * n01(rng_), 0.55, 1.0);
    d.centre = cam_p;
    f.detections.push_back(d);
    out.truth.push_back(o.id);
  }
  // False detections: Poisson-ish, at random places in view.
  const std::vector<std::string> classes = core::DefaultLandmarkClasses();
  int n_false = 0;
  for (double left = sensor_.false_rate; left > 0; left -= 1.0) {
    if (u01(rng_) < std::min(1.0, left)) ++n_false;
  }
  for (int k = 0; k < n_false; ++k) {
    const double z = 1.0 + 10.0 * u01(rng_);
    core::Detection d;
    d.class_name = classes[static_cast<std::size_t>(u01(rng_) * classes.size()) % classes.size()];
    d.score = std::clamp(0.7 + 0.1 * n01(rng_), 0.5, 1.0);
    d.centre = Eigen::Vector3d((u01(rng_) - 0.5) * z, (u01(rng_) - 0.5) * 0.5 * z, z);
    f.detections.push_back(d);
    out.truth.push_back(-1);
  }
  return out;
}

core::MapSettings TestSettings() {
  core::MapSettings s;
  s.name = "test";
  s.landmark_classes = core::DefaultLandmarkClasses();
  s.dynamic_classes = {"person"};
  return s;
}

void Scorer::Record(const SimFrame& f, const core::MappingResult& r) {
  const double t = f.frame.stamp.seconds();
  for (int id : f.truth) {
    if (id < 0) continue;
    Seen& s = seen_[id];
    if (s.frames == 0) s.first = t;
    ++s.frames;
    s.last = t;
  }
  for (auto [det, node] : r.associations) votes_.emplace_back(node, f.truth[det]);
}

int Scorer::ObjectOf(const core::Graph& graph, core::NodeId node) const {
  node = graph.Resolve(node);
  std::map<int, int> count;
  for (auto [n, truth] : votes_)
    if (graph.Resolve(n) == node) ++count[truth];
  int best = -2, best_n = 0;
  for (auto [obj, n] : count)
    if (n > best_n) best = obj, best_n = n;
  return best;
}

int Scorer::WrongAssociations(const core::Graph& graph) const {
  std::map<core::NodeId, std::map<int, int>> by_node;
  for (auto [n, truth] : votes_) ++by_node[graph.Resolve(n)][truth];
  int wrong = 0;
  for (const auto& [node, counts] : by_node) {
    int total = 0, best = 0;
    for (auto [obj, n] : counts) {
      total += n;
      best = std::max(best, n);
    }
    wrong += total - best;
  }
  return wrong;
}

MapScore Scorer::Score(const core::Graph& graph) const {
  MapScore s;
  std::map<core::NodeId, std::map<int, int>> by_node;
  for (auto [n, truth] : votes_) ++by_node[graph.Resolve(n)][truth];
  std::map<int, int> nodes_of_object;
  for (core::NodeId id : graph.NodeIds()) {
    if (graph.FindNode(id)->state != core::NodeState::kActive) continue;
    ++s.nodes;
    int best = -2, best_n = 0;
    for (auto [obj, n] : by_node[id])
      if (n > best_n) best = obj, best_n = n;
    if (best >= 0) {
      ++s.true_nodes;
      ++nodes_of_object[best];
    }
  }
  for (const auto& [obj, seen] : seen_) {
    if (seen.frames >= 3 && seen.last - seen.first >= 0.3 - 1e-6) {
      ++s.qualifying;
      if (nodes_of_object.count(obj)) ++s.covered;
    }
  }
  for (auto [obj, n] : nodes_of_object) s.duplicates += n - 1;
  return s;
}

core::Result<core::PlaceMatch> LayoutPlaceMatcher::Match(const core::Graph& graph,
                                                         const core::ComponentLayouts& layouts,
                                                         const core::PlaceQuery& query) {
  ++calls;
  core::PlaceMatch out;
  const std::unordered_set<core::NodeId> excluded(query.excluded.begin(), query.excluded.end());
  struct MapNode {
    core::NodeId id;
    core::ComponentId c;
    Eigen::Vector3d p;
  };
  std::map<std::int32_t, std::vector<MapNode>> by_class;
  for (core::NodeId id : graph.NodeIds()) {
    const core::Node* n = graph.FindNode(id);
    if (n->state != core::NodeState::kActive || excluded.count(id)) continue;
    const auto p = layouts.Position(id);
    if (!p) continue;
    by_class[n->class_id.value].push_back(MapNode{id, layouts.ComponentOf(id), *p});
  }
  struct Hyp {
    core::ComponentId c;
    Eigen::Vector3d t;
    std::vector<std::pair<std::size_t, core::NodeId>> pairs;
    double cost = 0;
  };
  std::vector<Hyp> hyps;
  const auto& items = query.items;
  // ≥ 3 inliers, and all but one of the query's objects.
  const std::size_t min_inliers = std::max<std::size_t>(3, items.size() > 0 ? items.size() - 1 : 0);
  for (std::size_t i = 0; i < items.size(); ++i) {
    for (const MapNode& m : by_class[items[i].class_id.value]) {
      Hyp h;
      h.c = m.c;
      h.t = m.p - items[i].position;
      std::set<core::NodeId> used;
      for (std::size_t j = 0; j < items.size(); ++j) {
        const double tol = 0.4 + 0.03 * (items[j].position - items[i].position).norm();
        const MapNode* best = nullptr;
        double best_d = tol;
        for (const MapNode& m2 : by_class[items[j].class_id.value]) {
          if (m2.c != m.c || used.count(m2.id)) continue;
          const double d = (m2.p - (items[j].position + h.t)).norm();
          if (d <= best_d) best_d = d, best = &m2;
        }
        if (best) {
          used.insert(best->id);
          h.pairs.emplace_back(j, best->id);
          h.cost += best_d;
        }
      }
      if (h.pairs.size() >= 3) hyps.push_back(std::move(h));
    }
  }
  if (hyps.empty()) return out;
  std::sort(hyps.begin(), hyps.end(), [](const Hyp& a, const Hyp& b) {
    return a.pairs.size() != b.pairs.size() ? a.pairs.size() > b.pairs.size() : a.cost < b.cost;
  });
  const Hyp& best = hyps.front();
  if (best.pairs.size() < min_inliers) return out;
  for (std::size_t k = 1; k < hyps.size(); ++k) {
    const Hyp& h = hyps[k];
    // Margin: a runner-up at another place within one inlier is ambiguous.
    if (h.pairs.size() + 1 < best.pairs.size()) break;
    if (h.c != best.c || (h.t - best.t).norm() > 2.0) {
      out.outcome = core::PlaceOutcome::kAmbiguous;
      return out;
    }
  }
  out.outcome = core::PlaceOutcome::kLocalized;
  out.component = best.c;
  out.pairs = best.pairs;
  out.q_to_component = best.t;
  out.score = double(best.pairs.size()) / double(items.size());
  return out;
}

void Drive(core::Mapper& mapper, const std::vector<SimFrame>& frames, Scorer* scorer,
           std::vector<core::MappingResult>* results) {
  for (const SimFrame& f : frames) {
    core::Result<core::MappingResult> r = mapper.ProcessFrame(f.frame);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    if (scorer) scorer->Record(f, *r);
    if (results) results->push_back(std::move(r).value());
  }
}

}  // namespace oltsm::sim
