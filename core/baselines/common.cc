#include "core/baselines/common.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace oltsm::core::baselines {

void Kabsch(const std::vector<Eigen::Vector3d>& q, const std::vector<Eigen::Vector3d>& p, Eigen::Matrix3d* R,
            Eigen::Vector3d* t) {
  Eigen::Vector3d qm = Eigen::Vector3d::Zero(), pm = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < q.size(); ++i) {
    qm += q[i];
    pm += p[i];
  }
  qm /= static_cast<double>(q.size());
  pm /= static_cast<double>(q.size());
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < q.size(); ++i) H += (q[i] - qm) * (p[i] - pm).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;
  *R = svd.matrixV() * D * svd.matrixU().transpose();
  *t = pm - *R * qm;
}

void FillLocalized(const std::vector<VerifiedPair>& pairs, int query_items, const LocalizeOptions& options,
                   LocalizationResult& result) {
  std::vector<Eigen::Vector3d> q, p;
  for (const VerifiedPair& v : pairs) {
    q.push_back(v.query_p);
    p.push_back(v.map_p);
  }
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  Kabsch(q, p, &R, &t);
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  result.status = LocalizationStatus::kLocalized;
  result.score = std::min(1.0, static_cast<double>(pairs.size()) / query_items);
  result.position = t;
  result.yaw_enu_rad = options.query_yaw_enu_rad + yaw;
  result.yaw_correction_deg = -yaw * 180.0 / 3.14159265358979323846;
  result.component = pairs.front().component;
  result.anchor = pairs.front().node;
  result.anchor_p_robot = t - pairs.front().map_p;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    MatchedPair m;
    m.query_index = pairs[k].query_index;
    m.node = pairs[k].node;
    m.residual_m = (p[k] - (R * q[k] + t)).norm();
    m.similarity = pairs[k].similarity;
    result.pairs.push_back(m);
  }
}

std::unordered_map<NodeId, ComponentId> ComponentLabels(const Graph& graph) {
  std::unordered_map<NodeId, ComponentId> out;
  for (NodeId s : graph.NodeIds()) {  // ascending: the first seen is the oldest
    if (out.count(s)) continue;
    std::vector<NodeId> stack{s};
    out[s] = ComponentId{s.value};
    while (!stack.empty()) {
      const NodeId v = stack.back();
      stack.pop_back();
      for (NodeId k : graph.Neighbours(v)) {
        if (out.emplace(k, ComponentId{s.value}).second) stack.push_back(k);
      }
    }
  }
  return out;
}

}  // namespace oltsm::core::baselines
