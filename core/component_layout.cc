#include "core/component_layout.h"

#include <algorithm>
#include <deque>
#include <unordered_set>

#include "core/layout.h"

namespace oltsm::core {

Status ComponentLayouts::Rebuild(const Graph& graph) {
  component_of_.clear();
  position_.clear();
  components_.clear();
  // NodeIds() is in id order, so each BFS starts at its component's oldest node.
  for (NodeId start : graph.NodeIds()) {
    if (component_of_.count(start)) continue;
    const ComponentId c{start.value};
    Component& comp = components_[c.value];
    std::deque<NodeId> queue{start};
    component_of_[start] = c;
    while (!queue.empty()) {
      const NodeId n = queue.front();
      queue.pop_front();
      comp.members.push_back(n);
      for (NodeId k : graph.Neighbours(n)) {
        if (component_of_.emplace(k, c).second) queue.push_back(k);
      }
    }
    OLTSM_RETURN_IF_ERROR(Solve(graph, c));
    comp.version = 1;
  }
  return Status::Ok();
}

void ComponentLayouts::AddNode(NodeId id, std::optional<ComponentId> component, const Eigen::Vector3d& position) {
  if (component && components_.count(component->value)) {
    component_of_[id] = *component;
    position_[id] = position;
    components_[component->value].members.push_back(id);
    return;
  }
  const ComponentId c{id.value};
  component_of_[id] = c;
  position_[id] = Eigen::Vector3d::Zero();
  components_[c.value].members.push_back(id);
}

void ComponentLayouts::RemoveNode(NodeId id) {
  auto it = component_of_.find(id);
  if (it == component_of_.end()) return;
  auto& members = components_[it->second.value].members;
  members.erase(std::remove(members.begin(), members.end(), id), members.end());
  position_.erase(id);
  component_of_.erase(it);
}

ComponentId ComponentLayouts::Merge(ComponentId a, ComponentId b, const Eigen::Vector3d& b_to_a) {
  if (a == b || !components_.count(a.value) || !components_.count(b.value)) return a;
  // Keep the older frame: if b is older, express a in b's frame instead.
  ComponentId keep = a, drop = b;
  Eigen::Vector3d drop_to_keep = b_to_a;
  if (b < a) {
    keep = b;
    drop = a;
    drop_to_keep = -b_to_a;
  }
  Component dropped = std::move(components_[drop.value]);
  components_.erase(drop.value);
  Component& kept = components_[keep.value];
  for (NodeId n : dropped.members) {
    component_of_[n] = keep;
    if (auto it = position_.find(n); it != position_.end()) it->second += drop_to_keep;
    kept.members.push_back(n);
  }
  ++kept.version;
  return keep;
}

Status ComponentLayouts::Solve(const Graph& graph, ComponentId c) {
  auto it = components_.find(c.value);
  if (it == components_.end()) return NotFound("component " + std::to_string(c.value) + " not found");
  Component& comp = it->second;
  // The oldest live member is pinned at the origin (the component's name).
  std::vector<NodeId> live;
  for (NodeId n : comp.members)
    if (graph.FindNode(n)) live.push_back(n);
  if (live.empty()) return Status::Ok();
  const NodeId oldest = *std::min_element(live.begin(), live.end());
  Result<Positions> solved = SolveLayout(graph, live, {LayoutAnchor{oldest, Eigen::Vector3d::Zero()}});
  if (!solved.ok()) return solved.status();
  for (const auto& [n, p] : *solved) position_[n] = p;
  ++comp.version;
  return Status::Ok();
}

ComponentId ComponentLayouts::ComponentOf(NodeId id) const {
  auto it = component_of_.find(id);
  return it == component_of_.end() ? ComponentId{} : it->second;
}

std::optional<Eigen::Vector3d> ComponentLayouts::Position(NodeId id) const {
  auto it = position_.find(id);
  if (it == position_.end()) return std::nullopt;
  return it->second;
}

std::int64_t ComponentLayouts::Version(ComponentId c) const {
  auto it = components_.find(c.value);
  return it == components_.end() ? 0 : it->second.version;
}

const std::vector<NodeId>& ComponentLayouts::Members(ComponentId c) const {
  static const std::vector<NodeId> kEmpty;
  auto it = components_.find(c.value);
  return it == components_.end() ? kEmpty : it->second.members;
}

std::vector<ComponentId> ComponentLayouts::Components() const {
  std::vector<ComponentId> out;
  for (const auto& [k, _] : components_) out.push_back(ComponentId{k});
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace oltsm::core
