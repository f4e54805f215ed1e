#pragma once
// Synthetic worlds and queries for the localization tests and benchmark:
// random object fields and a repetitive corridor, mapped with the edge rule
// on true positions, and queries = all objects within 8 m of the robot's
// last 3 m of travel, with missing and false objects, position and heading
// noise and heading bias.

#include <Eigen/Core>
#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/edge_rule.h"
#include "core/graph.h"
#include "core/layout.h"
#include "core/query_graph.h"

namespace oltsm::core::testing {

struct WorldObject {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  ClassId class_id;
  std::string colour;
};

struct World {
  std::vector<WorldObject> objects;
  Graph graph;
  std::vector<NodeId> ids;  // node of objects[i]
  Positions layout;         // component frame: oldest node at the origin
  double size_x = 0, size_y = 0;
};

inline Eigen::Vector3d RotZDeg(double deg, const Eigen::Vector3d& v) {
  const double a = deg * std::numbers::pi / 180.0, c = std::cos(a), s = std::sin(a);
  return Eigen::Vector3d(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
}

// Maps the objects: one node each, edges by the edge rule with exact vectors.
inline void MapWorld(World& w) {
  std::vector<EdgeRulePoint> pts;
  for (const WorldObject& o : w.objects) {
    Node n;
    n.class_id = o.class_id;
    n.colour = o.colour;
    n.observations = 3;
    w.ids.push_back(w.graph.AddNode(n));
    pts.push_back(EdgeRulePoint{o.p, true});
  }
  for (const auto& [a, b] : ConnectByEdgeRule(pts, EdgeRule{})) {
    Edge e;
    e.i = w.ids[a];
    e.j = w.ids[b];
    e.d = w.objects[b].p - w.objects[a].p;
    e.cov = Eigen::Matrix3d::Identity() * 0.01;
    e.n_obs = 3;
    (void)w.graph.SetEdge(e);
  }
  // Component frames: p − p(oldest node of the component).
  std::unordered_map<NodeId, std::size_t> index;
  for (std::size_t i = 0; i < w.ids.size(); ++i) index[w.ids[i]] = i;
  for (std::size_t i = 0; i < w.ids.size(); ++i) {
    if (w.layout.count(w.ids[i])) continue;
    const std::vector<NodeId> comp = NodesWithinHops(w.graph, {w.ids[i]}, 1 << 30, true);
    NodeId oldest = comp.front();
    for (NodeId n : comp) oldest = std::min(oldest, n);
    const Eigen::Vector3d origin = w.objects[index[oldest]].p;
    for (NodeId n : comp) w.layout[n] = w.objects[index[n]].p - origin;
  }
}

// n objects of `classes` classes, uniform over a square at `density` per m².
inline World RandomWorld(int n, std::uint64_t seed, double density = 0.15, int classes = 10) {
  World w;
  std::mt19937_64 rng(seed);
  const double side = std::sqrt(static_cast<double>(n) / density);
  w.size_x = w.size_y = side;
  std::uniform_real_distribution<double> u(0, side), z(0.0, 2.0);
  std::uniform_int_distribution<int> cls(0, classes - 1);
  for (int i = 0; i < n; ++i) {
    w.objects.push_back(WorldObject{Eigen::Vector3d(u(rng), u(rng), z(rng)), ClassId{cls(rng)}, ""});
  }
  MapWorld(w);
  return w;
}

// A 70 m hallway: doors every 3 m on both walls, a fire hydrant and a sign
// repeating every 12 m, few unique objects: places repeat.
inline World CorridorWorld(std::uint64_t seed) {
  World w;
  std::mt19937_64 rng(seed);
  w.size_x = 70;
  w.size_y = 4;
  std::normal_distribution<double> jitter(0, 0.05);
  for (double x = 0; x <= 70; x += 3) {
    w.objects.push_back(WorldObject{Eigen::Vector3d(x + jitter(rng), 0.0, 1.0), ClassId{0}, ""});
    w.objects.push_back(WorldObject{Eigen::Vector3d(x + 1.5 + jitter(rng), 4.0, 1.0), ClassId{0}, ""});
  }
  for (double x = 1; x <= 70; x += 12) {
    w.objects.push_back(WorldObject{Eigen::Vector3d(x, 0.2, 0.5), ClassId{1}, ""});
    w.objects.push_back(WorldObject{Eigen::Vector3d(x + 6, 3.8, 2.0), ClassId{2}, ""});
  }
  MapWorld(w);
  return w;
}

struct QueryNoise {
  double missing = 0.0;     // fraction of true objects removed
  double false_rate = 0.0;  // false objects per kept true object
  double position_sigma_m = 0.0;
  double heading_sigma_deg = 0.0;
  double heading_bias_deg = 0.0;  // reported heading = true + bias
  bool withhold_heading = false;  // query frame rotated by a random yaw
  int classes = 10;
};

struct QuerySample {
  QueryGraph query;
  Eigen::Vector3d robot = Eigen::Vector3d::Zero();  // true position, world frame
  std::vector<int> truth;                           // object index per query node, −1 = false
  int root = 0;                                     // query node nearest the robot
  double rotation_deg = 0.0;                        // q = Rz(−rotation)(p − robot)
};

inline double SegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector2d ab = (b - a).head<2>(), ap = (p - a).head<2>();
  const double t = std::clamp(ap.dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
  return (ap - t * ab).norm();
}

// A query: objects within 8 m of the robot's last 3 m of travel (≥ 8 true
// objects before removal), then noise. The robot ends at `robot`.
inline QuerySample MakeQuery(const World& w, std::mt19937_64& rng, const QueryNoise& noise, bool corridor = false) {
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> gauss(0, 1);
  for (int attempt = 0; attempt < 1000; ++attempt) {
    QuerySample s;
    Eigen::Vector3d end, start;
    if (corridor) {
      end = Eigen::Vector3d(3 + u01(rng) * 64, 2.0, 0);
      start = end - Eigen::Vector3d(u01(rng) < 0.5 ? 3 : -3, 0, 0);
    } else {
      end = Eigen::Vector3d(10 + u01(rng) * (w.size_x - 20), 10 + u01(rng) * (w.size_y - 20), 0);
      const double a = u01(rng) * 2 * std::numbers::pi;
      start = end - 3.0 * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
    }
    std::vector<int> seen;
    for (std::size_t i = 0; i < w.objects.size(); ++i)
      if (SegmentDistance(w.objects[i].p, start, end) <= 8.0) seen.push_back(static_cast<int>(i));
    if (seen.size() < 8) continue;
    std::vector<int> kept;
    for (int i : seen)
      if (u01(rng) >= noise.missing) kept.push_back(i);
    const double rotation = noise.withhold_heading ? u01(rng) * 360.0 - 180.0
                                                   : noise.heading_bias_deg + noise.heading_sigma_deg * gauss(rng);
    s.rotation_deg = rotation;
    s.robot = end;
    std::vector<QueryNode> nodes;
    auto add = [&](const Eigen::Vector3d& p, ClassId c, const std::string& colour, int truth) {
      Eigen::Vector3d noisy = p + noise.position_sigma_m * Eigen::Vector3d(gauss(rng), gauss(rng), 0.25 * gauss(rng));
      nodes.push_back(QueryNode{c, colour, RotZDeg(-rotation, noisy - end), NodeId{}});
      s.truth.push_back(truth);
    };
    for (int i : kept) add(w.objects[static_cast<std::size_t>(i)].p, w.objects[static_cast<std::size_t>(i)].class_id, w.objects[static_cast<std::size_t>(i)].colour, i);
    const int n_false = static_cast<int>(std::lround(noise.false_rate * static_cast<double>(kept.size())));
    std::uniform_int_distribution<int> cls(0, noise.classes - 1);
    for (int f = 0; f < n_false; ++f) {
      const double a = u01(rng) * 2 * std::numbers::pi, r = 8.0 * std::sqrt(u01(rng));
      const Eigen::Vector3d p = end + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 2.0 * u01(rng));
      add(p, ClassId{cls(rng)}, "", -1);
    }
    if (nodes.size() < 3) continue;
    double best = 1e300;
    for (std::size_t k = 0; k < nodes.size(); ++k) {
      if (s.truth[k] < 0) continue;
      const double d = nodes[k].position.head<2>().norm();
      if (d < best) {
        best = d;
        s.root = static_cast<int>(k);
      }
    }
    Result<QueryGraph> q = QueryGraph::Build(std::move(nodes));
    if (!q.ok()) continue;
    s.query = std::move(*q);
    return s;
  }
  return QuerySample{};
}

// The true robot position relative to `node` (robot − the node's object):
// what an answer's anchor_p_robot should be, in any frame.
inline Eigen::Vector3d TruthRelativeTo(const World& w, const QuerySample& s, NodeId node) {
  for (std::size_t i = 0; i < w.ids.size(); ++i)
    if (w.ids[i] == node) return s.robot - w.objects[i].p;
  return Eigen::Vector3d::Constant(1e9);
}
// The robot's true position in the component frame of `node`'s component.
inline Eigen::Vector3d TruthInLayout(const World& w, const QuerySample& s, NodeId node) {
  auto p = w.layout.find(node);
  if (p == w.layout.end()) return Eigen::Vector3d::Constant(1e9);
  return p->second + TruthRelativeTo(w, s, node);
}

}  // namespace oltsm::core::testing
