#include "core/edge_rule.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

namespace oltsm::core {
namespace {

using Neighbour = std::pair<double, std::size_t>;  // (squared distance, index)

// K nearest of point i among `others` (active, measured, within r_max),
// ordered by (distance, index).
std::vector<std::size_t> Nearest(const std::vector<EdgeRulePoint>& points, std::size_t i,
                                 const std::vector<std::size_t>& others, const EdgeRule& rule,
                                 const MeasuredPredicate& measured) {
  std::vector<Neighbour> cand;
  const double r2 = rule.r_max_m * rule.r_max_m;
  for (std::size_t j : others) {
    if (j == i || !points[j].active) continue;
    const double d2 = (points[j].position - points[i].position).squaredNorm();
    if (d2 > r2) continue;
    if (measured && !measured(i, j)) continue;
    cand.emplace_back(d2, j);
  }
  const std::size_t k = static_cast<std::size_t>(std::max(rule.k, 0));
  if (cand.size() > k) {
    std::partial_sort(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(k), cand.end());
    cand.resize(k);
  } else {
    std::sort(cand.begin(), cand.end());
  }
  std::vector<std::size_t> out;
  out.reserve(cand.size());
  for (const auto& [d2, j] : cand) out.push_back(j);
  return out;
}

struct CellKey {
  std::int64_t x, y, z;
  bool operator==(const CellKey&) const = default;
};
struct CellHash {
  std::size_t operator()(const CellKey& c) const noexcept {
    return static_cast<std::size_t>(c.x * 73856093 ^ c.y * 19349663 ^ c.z * 83492791);
  }
};

}  // namespace

std::vector<std::pair<std::size_t, std::size_t>> ConnectByEdgeRule(
    const std::vector<EdgeRulePoint>& points, const EdgeRule& rule,
    const MeasuredPredicate& measured) {
  std::vector<std::pair<std::size_t, std::size_t>> edges;
  if (points.empty() || rule.k <= 0 || !(rule.r_max_m > 0)) return edges;
  // Uniform grid of cell r_max: every neighbour within r_max lies in the
  // 27 cells around a point's cell.
  const double cell = rule.r_max_m;
  auto key_of = [&](const Eigen::Vector3d& p) {
    return CellKey{static_cast<std::int64_t>(std::floor(p.x() / cell)),
                   static_cast<std::int64_t>(std::floor(p.y() / cell)),
                   static_cast<std::int64_t>(std::floor(p.z() / cell))};
  };
  std::unordered_map<CellKey, std::vector<std::size_t>, CellHash> grid;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i].active) grid[key_of(points[i].position)].push_back(i);
  }
  std::vector<std::size_t> others;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].active) continue;
    const CellKey c = key_of(points[i].position);
    others.clear();
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dz = -1; dz <= 1; ++dz) {
          auto it = grid.find(CellKey{c.x + dx, c.y + dy, c.z + dz});
          if (it != grid.end()) others.insert(others.end(), it->second.begin(), it->second.end());
        }
    for (std::size_t j : Nearest(points, i, others, rule, measured)) {
      edges.emplace_back(std::min(i, j), std::max(i, j));
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  return edges;
}

std::vector<std::size_t> EdgeRuleNeighbours(const std::vector<EdgeRulePoint>& points,
                                            std::size_t index, const EdgeRule& rule,
                                            const MeasuredPredicate& measured) {
  std::vector<std::size_t> out;
  if (index >= points.size() || !points[index].active) return out;
  std::vector<std::size_t> all(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) all[i] = i;
  out = Nearest(points, index, all, rule, measured);
  const double r2 = rule.r_max_m * rule.r_max_m;
  for (std::size_t j = 0; j < points.size(); ++j) {
    if (j == index || !points[j].active) continue;
    if ((points[j].position - points[index].position).squaredNorm() > r2) continue;
    if (std::find(out.begin(), out.end(), j) != out.end()) continue;
    const std::vector<std::size_t> nj = Nearest(points, j, all, rule, measured);
    if (std::find(nj.begin(), nj.end(), index) != nj.end()) out.push_back(j);
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace oltsm::core
