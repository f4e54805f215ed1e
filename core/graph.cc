#include "core/graph.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <deque>
#include <numbers>
#include <unordered_set>

namespace oltsm::core {

Eigen::Vector3d OrientedVector(const Edge& edge, NodeId from) {
  return from == edge.i ? edge.d : Eigen::Vector3d(-edge.d);
}

double CompassBearingDeg(const Eigen::Vector3d& d) {
  // yaw = atan2(east, north): 0° north, 90° east (clockwise from north).
  double deg = std::atan2(d.x(), d.y()) * 180.0 / std::numbers::pi;
  if (deg < 0) deg += 360.0;
  if (deg >= 360.0) deg -= 360.0;
  return deg;
}

NodeId Graph::AddNode(Node node) {
  node.id = NodeId{static_cast<std::int64_t>(slots_.size()) + 1};
  Slot slot;
  slot.node = std::move(node);
  slot.live = true;
  const NodeId id = slot.node.id;
  slots_.push_back(std::move(slot));
  ++live_nodes_;
  return id;
}

Status Graph::InsertNode(Node node) {
  if (!node.id.valid()) return InvalidArgument("node id must be > 0", "id");
  const auto k = static_cast<std::size_t>(node.id.value - 1);
  while (slots_.size() <= k) slots_.push_back(Slot{});
  const Slot& existing = slots_[k];
  if (existing.live || existing.alias_of.valid()) {
    return AlreadyExists("node " + std::to_string(node.id.value) + " already exists");
  }
  Slot& slot = slots_.Mutable(k);
  slot.node = std::move(node);
  slot.live = true;
  ++live_nodes_;
  return Status::Ok();
}

Status Graph::InsertAlias(NodeId alias, NodeId survivor) {
  if (!alias.valid() || !survivor.valid() || alias == survivor) {
    return InvalidArgument("alias and survivor must be distinct ids > 0");
  }
  const auto k = static_cast<std::size_t>(alias.value - 1);
  while (slots_.size() <= k) slots_.push_back(Slot{});
  if (slots_[k].live || slots_[k].alias_of.valid()) {
    return AlreadyExists("node " + std::to_string(alias.value) + " already exists");
  }
  slots_.Mutable(k).alias_of = survivor;
  ++aliases_;
  return Status::Ok();
}

const Graph::Slot* Graph::SlotOf(NodeId id) const {
  const NodeId r = Resolve(id);
  if (!r.valid()) return nullptr;
  const Slot& s = slots_[static_cast<std::size_t>(r.value - 1)];
  return s.live ? &s : nullptr;
}

NodeId Graph::Resolve(NodeId id) const {
  // Alias chains are short (each merge adds one link); bound the walk anyway.
  for (int hops = 0; hops < 64; ++hops) {
    if (!id.valid() || static_cast<std::size_t>(id.value) > slots_.size()) return NodeId{};
    const Slot& s = slots_[static_cast<std::size_t>(id.value - 1)];
    if (s.live) return id;
    if (!s.alias_of.valid()) return NodeId{};
    id = s.alias_of;
  }
  return NodeId{};
}

bool Graph::IsAlias(NodeId id) const {
  if (!id.valid() || static_cast<std::size_t>(id.value) > slots_.size()) return false;
  return slots_[static_cast<std::size_t>(id.value - 1)].alias_of.valid();
}

const Node* Graph::FindNode(NodeId id) const {
  const Slot* s = SlotOf(id);
  return s ? &s->node : nullptr;
}

Result<Node> Graph::GetNode(NodeId id) const {
  const Node* n = FindNode(id);
  if (!n) return NotFound("node " + std::to_string(id.value) + " not found");
  return *n;
}

Node* Graph::MutableNode(NodeId id) {
  const NodeId r = Resolve(id);
  if (!r.valid()) return nullptr;
  return &slots_.Mutable(static_cast<std::size_t>(r.value - 1)).node;
}

std::optional<std::uint32_t> Graph::EdgeIndex(NodeId a, NodeId b) const {
  const Slot* sa = SlotOf(a);
  if (!sa) return std::nullopt;
  for (std::uint32_t e : sa->edges) {
    const Edge& edge = edges_[e].edge;
    if ((edge.i == a && edge.j == b) || (edge.i == b && edge.j == a)) return e;
  }
  return std::nullopt;
}

Status Graph::SetEdge(Edge e) {
  e.i = Resolve(e.i);
  e.j = Resolve(e.j);
  if (!e.i.valid() || !e.j.valid()) return NotFound("edge endpoint not found");
  if (e.i == e.j) return InvalidArgument("an edge cannot join a node to itself");
  if (e.j < e.i) {
    std::swap(e.i, e.j);
    e.d = -e.d;
  }
  if (auto idx = EdgeIndex(e.i, e.j)) {
    edges_.Mutable(*idx).edge = std::move(e);
    return Status::Ok();
  }
  std::uint32_t idx;
  if (!free_edges_.empty()) {
    idx = free_edges_.back();
    free_edges_.pop_back();
    edges_.Mutable(idx) = EdgeSlot{e, true};
  } else {
    idx = static_cast<std::uint32_t>(edges_.size());
    edges_.push_back(EdgeSlot{e, true});
  }
  slots_.Mutable(static_cast<std::size_t>(e.i.value - 1)).edges.push_back(idx);
  slots_.Mutable(static_cast<std::size_t>(e.j.value - 1)).edges.push_back(idx);
  ++live_edges_;
  return Status::Ok();
}

Status Graph::RemoveEdge(NodeId a, NodeId b) {
  a = Resolve(a);
  b = Resolve(b);
  auto idx = EdgeIndex(a, b);
  if (!idx) return NotFound("no edge between the nodes");
  for (NodeId end : {a, b}) {
    auto& list = slots_.Mutable(static_cast<std::size_t>(end.value - 1)).edges;
    list.erase(std::remove(list.begin(), list.end(), *idx), list.end());
  }
  edges_.Mutable(*idx).live = false;
  free_edges_.push_back(*idx);
  --live_edges_;
  return Status::Ok();
}

const Edge* Graph::FindEdge(NodeId a, NodeId b) const {
  auto idx = EdgeIndex(Resolve(a), Resolve(b));
  return idx ? &edges_[*idx].edge : nullptr;
}

std::optional<Eigen::Vector3d> Graph::Vector(NodeId a, NodeId b) const {
  a = Resolve(a);
  const Edge* e = FindEdge(a, b);
  if (!e) return std::nullopt;
  return OrientedVector(*e, a);
}

std::vector<NodeId> Graph::Neighbours(NodeId id) const {
  std::vector<NodeId> out;
  const NodeId r = Resolve(id);
  const Slot* s = SlotOf(r);
  if (!s) return out;
  out.reserve(s->edges.size());
  for (std::uint32_t e : s->edges) {
    const Edge& edge = edges_[e].edge;
    out.push_back(edge.i == r ? edge.j : edge.i);
  }
  return out;
}

std::size_t Graph::Degree(NodeId id) const {
  const Slot* s = SlotOf(id);
  return s ? s->edges.size() : 0;
}

namespace {

// Inverse-variance fusion of two measurements of one vector:
//   Σ = (Σ_a⁻¹ + Σ_b⁻¹)⁻¹,  d = Σ (Σ_a⁻¹ d_a + Σ_b⁻¹ d_b).
Edge FuseEdges(const Edge& a, const Edge& b) {
  const Eigen::Matrix3d ia = a.cov.inverse();
  const Eigen::Matrix3d ib = b.cov.inverse();
  Edge out = a;
  out.cov = (ia + ib).inverse();
  out.d = out.cov * (ia * a.d + ib * b.d);
  out.n_obs = a.n_obs + b.n_obs;
  out.rejected = a.rejected + b.rejected;
  return out;
}

}  // namespace

Status Graph::MergeNodes(NodeId survivor, NodeId merged, const Eigen::Vector3d& offset) {
  survivor = Resolve(survivor);
  merged = Resolve(merged);
  if (!survivor.valid() || !merged.valid()) return NotFound("merge endpoint not found");
  if (survivor == merged) return InvalidArgument("cannot merge a node into itself");

  // Move edges: p_k − p_s = (p_k − p_m) − (p_s − p_m) = d_mk − offset.
  const std::vector<NodeId> neighbours = Neighbours(merged);
  for (NodeId k : neighbours) {
    const Edge old = *FindEdge(merged, k);
    OLTSM_RETURN_IF_ERROR(RemoveEdge(merged, k));
    if (k == survivor) continue;
    Edge moved = old;
    moved.i = survivor;
    moved.j = k;
    moved.d = OrientedVector(old, merged) - offset;
    if (const Edge* existing = FindEdge(survivor, k)) {
      Edge oriented = *existing;
      oriented.d = OrientedVector(*existing, survivor);
      oriented.i = survivor;
      oriented.j = k;
      moved = FuseEdges(oriented, moved);
    }
    OLTSM_RETURN_IF_ERROR(SetEdge(moved));
  }

  const Node m = *FindNode(merged);
  Node& s = slots_.Mutable(static_cast<std::size_t>(survivor.value - 1)).node;
  const double total = static_cast<double>(s.observations + m.observations);
  if (total > 0) {
    s.mean_score = (s.mean_score * static_cast<double>(s.observations) +
                    m.mean_score * static_cast<double>(m.observations)) /
                   total;
  }
  s.observations += m.observations;
  if (m.first_seen < s.first_seen) {
    s.first_seen = m.first_seen;
    s.first_robot = m.first_robot;
  }
  if (s.last_seen < m.last_seen) {
    s.last_seen = m.last_seen;
    s.last_robot = m.last_robot;
  }
  if (s.colour.empty()) s.colour = m.colour;
  s.existence_belief = std::max(s.existence_belief, m.existence_belief);
  if (m.state == NodeState::kActive) s.state = NodeState::kActive;

  Slot& ms = slots_.Mutable(static_cast<std::size_t>(merged.value - 1));
  ms.live = false;
  ms.alias_of = survivor;
  ms.edges.clear();
  --live_nodes_;
  ++aliases_;
  return Status::Ok();
}

std::vector<NodeId> Graph::NodeIds() const {
  std::vector<NodeId> out;
  out.reserve(live_nodes_);
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    if (slots_[k].live) out.push_back(NodeId{static_cast<std::int64_t>(k) + 1});
  }
  return out;
}

std::vector<Edge> Graph::Edges() const {
  std::vector<Edge> out;
  out.reserve(live_edges_);
  for (std::size_t k = 0; k < edges_.size(); ++k) {
    if (edges_[k].live) out.push_back(edges_[k].edge);
  }
  std::sort(out.begin(), out.end(), [](const Edge& a, const Edge& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  });
  return out;
}

std::size_t Graph::ApproxBytes() const {
  std::size_t bytes = slots_.ApproxBytes() + edges_.ApproxBytes();
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    const Slot& s = slots_[k];
    bytes += s.edges.capacity() * sizeof(std::uint32_t) + s.node.extra_json.capacity() +
             s.node.colour.capacity() + s.node.first_robot.capacity() + s.node.last_robot.capacity();
  }
  return bytes;
}

ComponentId Graph::ComponentOf(NodeId id) const {
  const NodeId start = Resolve(id);
  if (!start.valid()) return ComponentId{};
  std::unordered_set<std::int64_t> seen{start.value};
  std::deque<NodeId> queue{start};
  std::int64_t smallest = start.value;
  while (!queue.empty()) {
    const NodeId n = queue.front();
    queue.pop_front();
    for (NodeId k : Neighbours(n)) {
      if (seen.insert(k.value).second) {
        smallest = std::min(smallest, k.value);
        queue.push_back(k);
      }
    }
  }
  return ComponentId{smallest};
}

}  // namespace oltsm::core
