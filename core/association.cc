#include "core/association.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace oltsm::core {
namespace {

constexpr double kSingleInlierMaxGateM = 1.5;
constexpr double kAmbiguityRatio = 0.6;
constexpr double kMaxYawCorrectionRad = 10.0 * 3.14159265358979323846 / 180.0;
constexpr double kMinYawSpreadM2 = 1.0;

struct Scored {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;  // (obs, candidate index)
  double cost = 0.0;
};

// Inliers of translation t: greedy one-to-one by normalized residual.
Scored Inliers(const std::vector<Observation>& obs, const std::vector<AssociationCandidate>& cands,
               const std::unordered_map<std::int32_t, std::vector<std::size_t>>& by_class,
               const Eigen::Vector3d& t) {
  struct Option {
    double r2;
    std::size_t o, c;
  };
  std::vector<Option> options;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    auto it = by_class.find(obs[i].class_id.value);
    if (it == by_class.end()) continue;
    const Eigen::Vector3d p = obs[i].heading_p + t;
    const double g = obs[i].gate_m;
    const std::size_t first = options.size();
    double d1 = std::numeric_limits<double>::infinity(), d2 = d1;
    for (std::size_t c : it->second) {
      const double d2c = (p - cands[c].position).squaredNorm();
      if (d2c > g * g) continue;
      options.push_back({d2c / (g * g), i, c});
      const double d = std::sqrt(d2c);
      if (d < d1) {
        d2 = d1;
        d1 = d;
      } else if (d < d2) {
        d2 = d;
      }
    }
    // Ambiguous: two same-class nodes inside the gate at similar distances
    // (a far door across the corridor). The observation stays unassociated.
    if (d2 < std::numeric_limits<double>::infinity() && d1 > kAmbiguityRatio * d2) options.resize(first);
  }
  std::sort(options.begin(), options.end(), [](const Option& a, const Option& b) {
    return a.r2 != b.r2 ? a.r2 < b.r2 : (a.o != b.o ? a.o < b.o : a.c < b.c);
  });
  Scored s;
  std::vector<char> used_o(obs.size(), 0), used_c(cands.size(), 0);
  for (const Option& op : options) {
    if (used_o[op.o] || used_c[op.c]) continue;
    used_o[op.o] = used_c[op.c] = 1;
    s.pairs.emplace_back(op.o, op.c);
    s.cost += op.r2;
  }
  return s;
}

// t = Σ w (x_n − o.p) / Σ w,  w = 1 / S^D².
Eigen::Vector3d RefineTranslation(const std::vector<Observation>& obs, const std::vector<AssociationCandidate>& cands,
                                  const Scored& s) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double wsum = 0.0;
  for (auto [o, c] : s.pairs) {
    const double w = 1.0 / (obs[o].gate_m * obs[o].gate_m);
    sum += w * (cands[c].position - obs[o].heading_p);
    wsum += w;
  }
  return sum / wsum;
}

// Variance of the weighted Procrustes angle δ ≈ Σ w |a| e⊥ / Σ w |a|² with
// e⊥ each inlier's error across its lever a (about the centroid):
//   var δ = Σ w² |a|² σ⊥² / (Σ w |a|²)²,  σ⊥² = vᵀ Σ_sensor v + σ_node²
// (v ⊥ a; the sensor part only: the heading error is what δ estimates).
double YawVariance(const std::vector<Observation>& obs, const Scored& s, const Eigen::Vector2d& centroid) {
  constexpr double kNodeSigma2 = 0.1 * 0.1;
  double num = 0.0, den = 0.0;
  for (const auto& pair : s.pairs) {
    const std::size_t o = pair.first;
    const double w = 1.0 / (obs[o].gate_m * obs[o].gate_m);
    const Eigen::Vector2d a = obs[o].heading_p.head<2>() - centroid;
    const double a2 = a.squaredNorm();
    if (a2 <= 0.0) continue;
    const Eigen::Vector2d v = Eigen::Vector2d(-a.y(), a.x()) / std::sqrt(a2);
    const double sigma2 = v.dot(obs[o].sensor_cov.topLeftCorner<2, 2>() * v) + kNodeSigma2;
    num += w * w * a2 * sigma2;
    den += w * a2;
  }
  return den > 0.0 ? num / (den * den) : std::numeric_limits<double>::infinity();
}

}  // namespace

double MotionGateRadius(bool has_odometry, double odom_delta_m, double v_max_mps, double dt_s, double base_m) {
  if (has_odometry) return base_m + 0.1 * odom_delta_m;
  return v_max_mps * std::max(0.0, dt_s) + base_m;
}

AssociationResult Associate(const std::vector<Observation>& observations,
                            const std::vector<AssociationCandidate>& candidates, const MotionPrior& prior) {
  AssociationResult out;
  std::unordered_map<std::int32_t, std::vector<std::size_t>> by_class;
  for (std::size_t c = 0; c < candidates.size(); ++c) by_class[candidates[c].class_id.value].push_back(c);

  // Hypotheses: same-class pairs inside the motion gate.
  std::vector<Eigen::Vector3d> hypotheses;
  for (std::size_t i = 0; i < observations.size(); ++i) {
    auto it = by_class.find(observations[i].class_id.value);
    if (it == by_class.end()) continue;
    const double gate = prior.radius_m + observations[i].gate_m;
    for (std::size_t c : it->second) {
      const Eigen::Vector3d t = candidates[c].position - observations[i].heading_p;
      if ((t - prior.robot_p).squaredNorm() <= gate * gate) hypotheses.push_back(t);
    }
  }
  out.hypotheses = hypotheses.size();
  if (hypotheses.empty()) return out;
  // One inlier is enough only when the gate leaves a single hypothesis and
  // the gate itself is tight: a lone detection never moves the robot far.
  const std::size_t min_inliers = hypotheses.size() == 1 && prior.radius_m <= kSingleInlierMaxGateM ? 1 : 2;

  const double r2 = prior.radius_m * prior.radius_m;
  Scored best;
  Eigen::Vector3d best_t = prior.robot_p;
  double best_score = -std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& t0 : hypotheses) {
    Scored s = Inliers(observations, candidates, by_class, t0);
    if (s.pairs.empty()) continue;
    // One refinement step: re-centre on the inliers and recount.
    const Eigen::Vector3d t1 = RefineTranslation(observations, candidates, s);
    // A re-centred hypothesis that leaves the gate (plus 1 m of noise) is not motion-consistent.
    if ((t1 - prior.robot_p).squaredNorm() > (prior.radius_m + 1.0) * (prior.radius_m + 1.0)) continue;
    Scored s1 = Inliers(observations, candidates, by_class, t1);
    if (s1.pairs.size() >= s.pairs.size()) s = std::move(s1);
    const Eigen::Vector3d t = RefineTranslation(observations, candidates, s);
    // Soft score: each inlier counts 1 − (res/S^D)², so marginal inliers of a
    // shifted hypothesis weigh little; the motion prior breaks ties.
    const double score = static_cast<double>(s.pairs.size()) - s.cost - 0.5 * (t - prior.robot_p).squaredNorm() / r2;
    if (score > best_score) {
      best = std::move(s);
      best_t = t;
      best_score = score;
    }
  }
  if (best.pairs.size() < min_inliers) return out;
  out.accepted = true;
  out.robot_p = best_t;
  // Heading is a prior, not the truth: with ≥ 3 well-spread inliers, the yaw
  // error of this frame is estimated by weighted 2D Procrustes about the
  // inliers' centroids (|δ| ≤ kMaxYawCorrection), and the inliers recounted.
  if (best.pairs.size() >= 3) {
    Eigen::Vector2d mo = Eigen::Vector2d::Zero(), mx = Eigen::Vector2d::Zero();
    double wsum = 0.0;
    for (auto [o, c] : best.pairs) {
      const double wgt = 1.0 / (observations[o].gate_m * observations[o].gate_m);
      mo += wgt * observations[o].heading_p.head<2>();
      mx += wgt * candidates[c].position.head<2>();
      wsum += wgt;
    }
    mo /= wsum;
    mx /= wsum;
    double sin_sum = 0.0, cos_sum = 0.0, spread = 0.0;
    for (auto [o, c] : best.pairs) {
      const double wgt = 1.0 / (observations[o].gate_m * observations[o].gate_m);
      const Eigen::Vector2d a = observations[o].heading_p.head<2>() - mo;
      const Eigen::Vector2d b = candidates[c].position.head<2>() - mx;
      sin_sum += wgt * (a.x() * b.y() - a.y() * b.x());
      cos_sum += wgt * a.dot(b);
      spread += wgt * a.squaredNorm();
    }
    const double delta = std::atan2(sin_sum, cos_sum);
    if (spread / wsum >= kMinYawSpreadM2 && std::abs(delta) <= kMaxYawCorrectionRad) {
      const double variance = YawVariance(observations, best, mo);  // of the set δ came from
      const Eigen::Matrix3d Rz = Eigen::AngleAxisd(delta, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      std::vector<Observation> rotated = observations;
      for (Observation& o : rotated) o.heading_p = Rz * o.heading_p;
      const Scored first = Inliers(rotated, candidates, by_class, best_t);
      if (!first.pairs.empty()) {
        const Eigen::Vector3d t = RefineTranslation(rotated, candidates, first);
        Scored again = Inliers(rotated, candidates, by_class, t);
        if (again.pairs.size() >= best.pairs.size()) {
          best = std::move(again);
          out.robot_p = RefineTranslation(rotated, candidates, best);
          out.yaw_correction_rad = delta;
          out.yaw_measured = true;
          out.yaw_variance_rad2 = variance;
        }
      }
    }
  }
  for (auto [o, c] : best.pairs) out.pairs.emplace_back(o, candidates[c].node);
  std::sort(out.pairs.begin(), out.pairs.end());
  return out;
}

}  // namespace oltsm::core
