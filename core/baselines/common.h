#pragma once
// What both baselines share: the rigid fit they verify with, the answer they
// build from the correspondences it kept, and the component labels of the
// map they index. Written once here.

#include <Eigen/Core>
#include <unordered_map>
#include <vector>

#include "core/graph.h"
#include "core/ids.h"
#include "core/place_recognizer.h"

namespace oltsm::core::baselines {

// Rigid transform by SVD (Kabsch) with p_i ≈ R q_i + t:
//   H = Σ (q_i − q̄)(p_i − p̄)ᵀ = U S Vᵀ,  R = V diag(1, 1, det(V Uᵀ)) Uᵀ,  t = p̄ − R q̄.
// q and p have the same size, ≥ 1.
void Kabsch(const std::vector<Eigen::Vector3d>& q, const std::vector<Eigen::Vector3d>& p, Eigen::Matrix3d* R,
            Eigen::Vector3d* t);

// A query item matched to a map node and kept by verification: the item's
// position (query frame), the node's (its component frame), its score.
struct VerifiedPair {
  int query_index = 0;
  NodeId node;
  ComponentId component;
  Eigen::Vector3d query_p = Eigen::Vector3d::Zero();
  Eigen::Vector3d map_p = Eigen::Vector3d::Zero();
  double similarity = 0.0;
};

// The LOCALIZED answer from the verified pairs (≥ 1, all of one component;
// the first is the anchor): the rigid fit on them, p ≈ R q + t, puts the
// query origin (the robot) at t with yaw ψ = atan2(R₁₀, R₀₀) added to the
// query's; score = pairs / query items (at most 1). Sets status, score,
// position, yaw, component, anchor and pairs (with their residuals
// ‖p − (R q + t)‖) of `result`, nothing else.
void FillLocalized(const std::vector<VerifiedPair>& pairs, int query_items, const LocalizeOptions& options,
                   LocalizationResult& result);

// Component of every live node (its smallest reachable id), by one sweep.
std::unordered_map<NodeId, ComponentId> ComponentLabels(const Graph& graph);

}  // namespace oltsm::core::baselines
