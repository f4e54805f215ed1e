#pragma once
// Association (DESIGN §3.2–3.4): heading is known, so a frame and the map
// differ by a translation t = the robot's position in the session frame W.
//
//   hypothesis from a same-class pair (obs o, node n):   t = x_n − o.p
//   kept if |t − t_pred| ≤ R_motion + S^D(r_o)          (motion gate)
//   inliers: observations o' with a same-class node n' (one-to-one, nearest)
//            and |o'.p + t − x_n'| ≤ S^D(r_o')           (Euclidean gate);
//            an observation with a second same-class node in its gate
//            whose nearest is not clearly nearer (d_1 > 0.6 · d_2) is
//            ambiguous and left unassociated
//   best = most inliers, then least cost
//            Σ (res/S^D)² + |t − t_pred|² / R_motion²
//   then, with ≥ 3 inliers, the frame's yaw error by weighted 2D Procrustes.
//   accepted with ≥ 2 inliers, or 1 when the gate leaves a single hypothesis
//   and the gate radius is ≤ 1.5 m (a lone detection never moves the robot far).
//
// A corridor of identical doors cannot shift the answer by a door spacing: a
// shifted hypothesis lies outside the motion gate (R_motion ≪ spacing), and
// when a wide gate admits it, the near doors (small S^D) are not its inliers.

#include <Eigen/Core>
#include <cstddef>
#include <utility>
#include <vector>

#include "core/detection_model.h"
#include "core/ids.h"

namespace oltsm::core {

// A map node predicted in W (from the WG's local layout).
struct AssociationCandidate {
  NodeId node;
  ClassId class_id;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

// Where the robot is expected: t_pred in W and the motion gate radius.
struct MotionPrior {
  Eigen::Vector3d robot_p = Eigen::Vector3d::Zero();
  double radius_m = 0.5;
};

struct AssociationResult {
  bool accepted = false;
  Eigen::Vector3d robot_p = Eigen::Vector3d::Zero();  // refined t (valid if accepted)
  // Estimated heading error of the frame (radians, ENU counter-clockwise):
  // the observations fit the map after heading_p' = Rz(yaw_correction) ·
  // heading_p. 0 unless ≥ 3 well-spread inliers gave one within ±10°.
  double yaw_correction_rad = 0.0;
  // Whether the frame measured its yaw error, and the measurement's variance
  // (rad²) from the inliers' levers about their centroid and their sensor
  // noise across the lever (association.cc, YawVariance).
  bool yaw_measured = false;
  double yaw_variance_rad2 = 0.0;
  // (index into the observations, node); one-to-one.
  std::vector<std::pair<std::size_t, NodeId>> pairs;
  std::size_t hypotheses = 0;  // hypotheses inside the motion gate
};

// Motion gate radius: with odometry, `base_m` plus 10 % of the odometry
// delta's length; without, v_max·Δt plus `base_m`.
double MotionGateRadius(bool has_odometry, double odom_delta_m, double v_max_mps, double dt_s, double base_m);

// Associates `observations` (M_t) with `candidates` (W) under `prior`.
AssociationResult Associate(const std::vector<Observation>& observations,
                            const std::vector<AssociationCandidate>& candidates, const MotionPrior& prior);

}  // namespace oltsm::core
