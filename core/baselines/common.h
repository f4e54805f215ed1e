#pragma once
// What both baselines share: the rigid fit they verify with and the component
// labels of the map they index. Written once here.

#include <Eigen/Core>
#include <unordered_map>
#include <vector>

#include "core/graph.h"
#include "core/ids.h"

namespace oltsm::core::baselines {

// Rigid transform by SVD (Kabsch) with p_i ≈ R q_i + t:
//   H = Σ (q_i − q̄)(p_i − p̄)ᵀ = U S Vᵀ,  R = V diag(1, 1, det(V Uᵀ)) Uᵀ,  t = p̄ − R q̄.
// q and p have the same size, ≥ 1.
void Kabsch(const std::vector<Eigen::Vector3d>& q, const std::vector<Eigen::Vector3d>& p, Eigen::Matrix3d* R,
            Eigen::Vector3d* t);

// Component of every live node (its smallest reachable id), by one sweep.
std::unordered_map<NodeId, ComponentId> ComponentLabels(const Graph& graph);

}  // namespace oltsm::core::baselines
