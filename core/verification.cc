#include "core/verification.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace oltsm::core {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Vector3d RotateZ(double yaw, const Eigen::Vector3d& v) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return Eigen::Vector3d(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
}

// Keeps one pair per query node and per map node, lowest residual first.
// (`scored` is sorted in place.)
std::vector<int> Unique(const std::vector<Correspondence>& pairs, std::vector<std::pair<double, int>>& scored) {
  std::sort(scored.begin(), scored.end());
  std::vector<int> out;
  std::vector<int> used_q;
  std::vector<NodeId> used_n;
  for (const auto& [r, i] : scored) {
    const Correspondence& c = pairs[static_cast<std::size_t>(i)];
    if (std::find(used_q.begin(), used_q.end(), c.query_index) != used_q.end()) continue;
    if (std::find(used_n.begin(), used_n.end(), c.node) != used_n.end()) continue;
    used_q.push_back(c.query_index);
    used_n.push_back(c.node);
    out.push_back(i);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Exact maximum clique over ≤ 64 vertices: branch and bound on bitsets,
// pruning when |R| + |P| cannot beat the best.
class CliqueSearch {
 public:
  explicit CliqueSearch(std::vector<std::uint64_t> adj) : adj_(std::move(adj)) {}
  std::uint64_t Run() {
    const int n = static_cast<int>(adj_.size());
    const std::uint64_t all = n == 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << n) - 1);
    Expand(0, all, 0);
    return best_;
  }

 private:
  void Expand(std::uint64_t r, std::uint64_t p, int size) {
    if (p == 0) {
      if (size > best_size_) {
        best_size_ = size;
        best_ = r;
      }
      return;
    }
    while (p != 0) {
      if (size + std::popcount(p) <= best_size_) return;
      const int v = std::countr_zero(p);
      const std::uint64_t bit = std::uint64_t{1} << v;
      Expand(r | bit, p & adj_[static_cast<std::size_t>(v)], size + 1);
      p &= ~bit;
    }
  }
  std::vector<std::uint64_t> adj_;
  std::uint64_t best_ = 0;
  int best_size_ = 0;
};

}  // namespace

std::vector<double> YawHypotheses(const VerificationOptions& options) {
  std::vector<double> out;
  const double step = std::max(options.yaw_step_deg, 0.1);
  if (options.yaw_window_deg >= 180.0) {
    for (double y = -180.0; y < 180.0 - 1e-9; y += step) out.push_back(y * kDeg);
  } else {
    out.push_back(0.0);
    for (double y = step; y <= options.yaw_window_deg + 1e-9; y += step) {
      out.push_back(y * kDeg);
      out.push_back(-y * kDeg);
    }
  }
  return out;
}

double ConsistencyTolerance(double distance_m, const VerificationOptions& options) {
  // τ(d) = τ_0 + k_τ · d
  return options.tol0_m + options.tol_per_m * distance_m;
}

bool PairsConsistent(const Correspondence& x, const Correspondence& y, double yaw_rad,
                     const VerificationOptions& options) {
  if (x.component != y.component) return false;  // never across components
  if (x.query_index == y.query_index || x.node == y.node) return false;
  // |Rz(ψ)(q_a′ − q_a) − (p_b′ − p_b)| ≤ τ(|p_b′ − p_b|)
  const Eigen::Vector3d dm = y.map_p - x.map_p;
  const Eigen::Vector3d dq = RotateZ(yaw_rad, y.query_p - x.query_p);
  return (dq - dm).norm() <= ConsistencyTolerance(dm.norm(), options);
}

std::vector<int> MaxConsistentSet(const std::vector<Correspondence>& pairs, double yaw_rad,
                                  const VerificationOptions& options) {
  const int n = static_cast<int>(pairs.size());
  std::vector<int> out;
  if (n == 0) return out;
  std::vector<std::vector<bool>> adj(static_cast<std::size_t>(n), std::vector<bool>(static_cast<std::size_t>(n), false));
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const bool c = PairsConsistent(pairs[static_cast<std::size_t>(i)], pairs[static_cast<std::size_t>(j)], yaw_rad, options);
      adj[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] = adj[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)] = c;
    }
  if (n <= std::min(options.exact_clique_max, 64)) {
    std::vector<std::uint64_t> bits(static_cast<std::size_t>(n), 0);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        if (adj[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)]) bits[static_cast<std::size_t>(i)] |= std::uint64_t{1} << j;
    const std::uint64_t best = CliqueSearch(std::move(bits)).Run();
    for (int i = 0; i < n; ++i)
      if (best & (std::uint64_t{1} << i)) out.push_back(i);
    return out;
  }
  // Greedy beyond: from every seed, add the candidate with most neighbours
  // among the remaining candidates; keep the largest clique.
  for (int seed = 0; seed < n; ++seed) {
    std::vector<int> clique{seed};
    std::vector<int> cand;
    for (int j = 0; j < n; ++j)
      if (adj[static_cast<std::size_t>(seed)][static_cast<std::size_t>(j)]) cand.push_back(j);
    if (static_cast<int>(cand.size()) + 1 <= static_cast<int>(out.size())) continue;
    while (!cand.empty()) {
      int best = -1, best_deg = -1;
      for (int c : cand) {
        int deg = 0;
        for (int d : cand) deg += adj[static_cast<std::size_t>(c)][static_cast<std::size_t>(d)] ? 1 : 0;
        if (deg > best_deg) {
          best_deg = deg;
          best = c;
        }
      }
      clique.push_back(best);
      std::vector<int> next;
      for (int c : cand)
        if (c != best && adj[static_cast<std::size_t>(best)][static_cast<std::size_t>(c)]) next.push_back(c);
      cand = std::move(next);
    }
    if (clique.size() > out.size()) out = clique;
  }
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

// The yaw-independent half of the RANSAC tests: τ(|p_j − p_i|) for every two
// pairs of one component, row-major, −1 (never met: a distance is ≥ 0)
// across components. Verify tries every yaw hypothesis on the same pairs,
// so the matrix is computed once per Verify, not once per yaw; its entries
// are the values the tests computed inline, so the inliers are the same.
std::vector<double> PairTolerances(const std::vector<Correspondence>& pairs, const VerificationOptions& options) {
  const std::size_t n = pairs.size();
  std::vector<double> tol(n * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      tol[i * n + j] = pairs[j].component != pairs[i].component
                           ? -1.0
                           : ConsistencyTolerance((pairs[j].map_p - pairs[i].map_p).norm(), options);
    }
  return tol;
}

// |v| ≤ limit (≥ 0) without the square root where |v|² decides it: |v| is
// sqrt(|v|²) correctly rounded, so |v|² below limit²·(1 − 1e-9) means
// |v| < limit and above limit²·(1 + 1e-9) means |v| > limit (the margin is
// far above the rounding of |v|² and limit²); only in between is |v| itself
// compared, so the answer is always that of |v| ≤ limit.
bool NormWithin(const Eigen::Vector3d& v, double limit) {
  const double n2 = v.squaredNorm();
  const double l2 = limit * limit;
  if (n2 < l2 * (1.0 - 1e-9)) return true;
  if (n2 > l2 * (1.0 + 1e-9)) return false;
  return v.norm() <= limit;
}

// RansacTranslation with the tolerances of PairTolerances(pairs).
std::vector<int> Ransac(const std::vector<Correspondence>& pairs, const std::vector<double>& tol,
                        double yaw_rad) {
  std::vector<int> best;
  double best_weight = -1;
  const std::size_t n = pairs.size();
  // p_b − Rz(ψ) q_a: each pair's translation (cos ψ, sin ψ once).
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  std::vector<Eigen::Vector3d> shifted(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& q = pairs[i].query_p;
    shifted[i] = pairs[i].map_p - Eigen::Vector3d(c * q.x() - s * q.y(), s * q.x() + c * q.y(), q.z());
  }
  std::vector<std::pair<double, int>> scored;
  for (std::size_t i = 0; i < n; ++i) {
    // Hypothesis t = p_i − Rz(ψ) q_i; its support is every pair consistent
    // with it; t is then re-estimated as the support's mean and the inliers
    // re-collected within τ/2 of it.
    const double* row = &tol[i * n];
    Eigen::Vector3d sum = shifted[i];
    int count = 1;
    for (std::size_t j = 0; j < n; ++j) {
      if (j == i || row[j] < 0) continue;
      if (NormWithin(shifted[j] - shifted[i], row[j])) {
        sum += shifted[j];
        ++count;
      }
    }
    const Eigen::Vector3d t = sum / count;
    scored.clear();
    for (std::size_t j = 0; j < n; ++j) {
      if (row[j] < 0) continue;
      const Eigen::Vector3d d = shifted[j] - t;
      if (NormWithin(d, 0.5 * row[j])) scored.emplace_back(d.norm(), static_cast<int>(j));
    }
    // Unique keeps at most |scored| pairs: fewer than the best cannot win.
    if (scored.size() < best.size()) continue;
    std::vector<int> inliers = Unique(pairs, scored);
    double weight = 0;
    for (int k : inliers) weight += pairs[static_cast<std::size_t>(k)].weight;
    if (inliers.size() > best.size() || (inliers.size() == best.size() && weight > best_weight)) {
      best = std::move(inliers);
      best_weight = weight;
    }
  }
  return best;
}

}  // namespace

std::vector<int> RansacTranslation(const std::vector<Correspondence>& pairs, double yaw_rad,
                                   const VerificationOptions& options) {
  return Ransac(pairs, PairTolerances(pairs, options), yaw_rad);
}

VerificationResult FitYawTranslation(const std::vector<Correspondence>& pairs,
                                     const std::vector<int>& inliers,
                                     const VerificationOptions& options) {
  VerificationResult out;
  out.inliers = inliers;
  if (inliers.empty()) return out;
  const double n = static_cast<double>(inliers.size());
  Eigen::Vector3d qm = Eigen::Vector3d::Zero(), pm = Eigen::Vector3d::Zero();
  for (int i : inliers) {
    qm += pairs[static_cast<std::size_t>(i)].query_p;
    pm += pairs[static_cast<std::size_t>(i)].map_p;
  }
  qm /= n;
  pm /= n;
  // ψ = atan2(Σ q′ × p′, Σ q′ · p′) over centred xy (2D Procrustes);
  // t = p̄ − Rz(ψ) q̄.
  double cross = 0, dot = 0, spread = 0;
  for (int i : inliers) {
    const Eigen::Vector3d q = pairs[static_cast<std::size_t>(i)].query_p - qm;
    const Eigen::Vector3d p = pairs[static_cast<std::size_t>(i)].map_p - pm;
    cross += q.x() * p.y() - q.y() * p.x();
    dot += q.x() * p.x() + q.y() * p.y();
    spread += q.x() * q.x() + q.y() * q.y();
  }
  double psi = (cross == 0 && dot == 0) ? 0.0 : std::atan2(cross, dot);
  if (options.yaw_window_deg < 180.0) {
    psi = std::clamp(psi, -options.yaw_window_deg * kDeg, options.yaw_window_deg * kDeg);
  }
  out.yaw_rad = psi;
  out.t = pm - RotateZ(psi, qm);
  double sse = 0;
  for (int i : inliers) {
    const auto& c = pairs[static_cast<std::size_t>(i)];
    const double r = (c.map_p - RotateZ(psi, c.query_p) - out.t).norm();
    out.residuals_m.push_back(r);
    sse += r * r;
  }
  out.rms_m = std::sqrt(sse / n);
  // Covariance: σ² = max(rms², 5 cm²) per axis; var ψ = σ² / Σ|q′|²;
  // t = p̄ − R q̄ ⇒ ∂t/∂ψ = −R′ q̄ (lever arm of the centroid).
  const double sigma2 = std::max(sse / std::max(1.0, 3.0 * (n - 1.0)), 0.05 * 0.05);
  const double var_psi = spread > 1e-9 ? sigma2 / spread : 1e6;
  const double c = std::cos(psi), s = std::sin(psi);
  const Eigen::Vector3d J(-(-s * qm.x() - c * qm.y()), -(c * qm.x() - s * qm.y()), 0.0);
  out.covariance.setZero();
  out.covariance.topLeftCorner<3, 3>() = Eigen::Matrix3d::Identity() * (sigma2 / n) + J * J.transpose() * var_psi;
  out.covariance.block<3, 1>(0, 3) = J * var_psi;
  out.covariance.block<1, 3>(3, 0) = (J * var_psi).transpose();
  out.covariance(3, 3) = var_psi;
  out.ok = static_cast<int>(inliers.size()) >= options.min_inliers;
  return out;
}

VerificationResult Verify(const std::vector<Correspondence>& pairs,
                          const VerificationOptions& options, bool use_max_clique) {
  VerificationResult none;
  if (static_cast<int>(pairs.size()) < options.min_inliers) return none;
  std::vector<int> best;
  double best_weight = -1;
  const std::vector<double> tol = use_max_clique ? std::vector<double>{} : PairTolerances(pairs, options);
  for (double yaw : YawHypotheses(options)) {
    std::vector<int> set = use_max_clique ? MaxConsistentSet(pairs, yaw, options) : Ransac(pairs, tol, yaw);
    double weight = 0;
    for (int k : set) weight += pairs[static_cast<std::size_t>(k)].weight;
    if (set.size() > best.size() || (set.size() == best.size() && weight > best_weight)) {
      best = std::move(set);
      best_weight = weight;
    }
  }
  if (static_cast<int>(best.size()) < options.min_inliers) return none;
  VerificationResult fit = FitYawTranslation(pairs, best, options);
  // Re-collect inliers under the refined pose, then refit once.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (int i : best) centre += pairs[static_cast<std::size_t>(i)].map_p;
  centre /= static_cast<double>(best.size());
  const ComponentId component = pairs[static_cast<std::size_t>(best.front())].component;
  std::vector<std::pair<double, int>> scored;
  for (std::size_t j = 0; j < pairs.size(); ++j) {
    if (pairs[j].component != component) continue;
    const double r = (pairs[j].map_p - RotateZ(fit.yaw_rad, pairs[j].query_p) - fit.t).norm();
    if (r <= 0.5 * ConsistencyTolerance((pairs[j].map_p - centre).norm(), options)) {
      scored.emplace_back(r, static_cast<int>(j));
    }
  }
  std::vector<int> refined = Unique(pairs, scored);
  if (refined.size() < best.size()) refined = best;
  return FitYawTranslation(pairs, refined, options);
}

}  // namespace oltsm::core
