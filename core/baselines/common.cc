#include "core/baselines/common.h"

#include <Eigen/Dense>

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
