#pragma once
// The edge rule (DESIGN §1): one function for mapping, import and query
// graphs, so the same objects give the same edges from any viewpoint.
//
//   E = { (i, j) : j ∈ KNN_K(i) ∨ i ∈ KNN_K(j) },
//   KNN_K(i) = the K nearest active points j ≠ i with |p_j − p_i| ≤ r_max
//              whose relative vector is measured (the `measured` predicate).
//
// Ties in distance are broken by the smaller index, so the result depends
// only on the points, never on their order of arrival.

#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <utility>
#include <vector>

namespace oltsm::core {

struct EdgeRule {
  int k = 6;             // K nearest (DESIGN §1 default)
  double r_max_m = 8.0;  // only within this range
};

struct EdgeRulePoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  bool active = true;  // inactive points neither get nor give edges
};

// True when the vector between points a and b has been measured
// (co-observed, or chained through at most 2 measured edges). An empty
// predicate means every pair is measured.
using MeasuredPredicate = std::function<bool(std::size_t a, std::size_t b)>;

// All edges of `points` under `rule`, each once as (a, b) with a < b, sorted.
// Runs on a uniform grid of cell r_max: O(n · points per cell neighbourhood).
std::vector<std::pair<std::size_t, std::size_t>> ConnectByEdgeRule(
    const std::vector<EdgeRulePoint>& points, const EdgeRule& rule,
    const MeasuredPredicate& measured = {});

// The neighbours of point `index` under the symmetric rule above: its own K
// nearest plus every point that counts it among its K nearest. Sorted
// indices. For adding one node to a map without recomputing all edges.
// O(n) per call (no spatial index); callers with many points use
// ConnectByEdgeRule.
std::vector<std::size_t> EdgeRuleNeighbours(const std::vector<EdgeRulePoint>& points,
                                            std::size_t index, const EdgeRule& rule,
                                            const MeasuredPredicate& measured = {});

}  // namespace oltsm::core
