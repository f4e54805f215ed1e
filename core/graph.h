#pragma once
// The map model (DESIGN §1): G = {N, E}. There is no global pose; the truth of
// the map is the set of relative vectors d_ij = p_j − p_i between
// neighbouring objects, in a heading-aligned ENU frame (x east, y north, z up).

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/chunked_vector.h"
#include "core/ids.h"
#include "core/status.h"

namespace oltsm::core {

// Never renumber: stored in map files.
enum class NodeState : int { kActive = 0, kRetired = 1 };

// N_i = {id, class, attributes}: a long-term static object.
struct Node {
  NodeId id;
  ClassId class_id;
  std::string colour;          // palette name, "" = unknown (compatible with any)
  double mean_score = 0.0;     // mean detector score over observations
  std::int64_t observations = 0;
  Stamp first_seen;
  Stamp last_seen;
  std::string first_robot;
  std::string last_robot;
  double existence_belief = 1.0;  // in [0, 1] (DESIGN §3.7)
  std::int64_t miss_passes = 0;   // passes in which the node was expected but not seen
  std::int64_t miss_sessions = 0; // distinct sessions that reported a miss
  NodeState state = NodeState::kActive;
  std::string extra_json;         // free-form JSON object text, "" = none
};

// E_ij, stored once with i < j. d = p_j − p_i (metres, ENU).
// |d| (dis_ij) and the compass bearing (yaw_ij) are derived, never stored.
struct Edge {
  NodeId i;
  NodeId j;
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();
  std::int64_t n_obs = 0;
  std::int64_t rejected = 0;  // observations rejected by the 3σ test
};

// The relative vector from `from` to `to` read off an edge that joins them:
// d_ij when from = i, −d_ij when the walk goes j → i.
Eigen::Vector3d OrientedVector(const Edge& edge, NodeId from);

// The long-term graph. Copies share storage (ChunkedVector), so a copy is a
// cheap immutable snapshot once the writer stops touching it.
// Not thread-safe: one writer; readers hold their own copy.
class Graph {
 public:
  // Adds `node` with the next serial id (node.id is ignored) and returns it.
  NodeId AddNode(Node node);
  // Inserts a node with a given id (loading from storage, importing).
  // AlreadyExists if the id is taken; InvalidArgument if the id is not > 0.
  Status InsertNode(Node node);
  // Records that `alias` was merged into `survivor` (loading from storage).
  Status InsertAlias(NodeId alias, NodeId survivor);

  // The node with `id` (aliases resolved); nullptr if the map has none.
  const Node* FindNode(NodeId id) const;
  // The node with `id` (aliases resolved); NotFound if the map has none.
  Result<Node> GetNode(NodeId id) const;
  // Writable node (aliases resolved); nullptr if none.
  Node* MutableNode(NodeId id);
  // Follows the alias chain of a merged-away id; returns `id` itself for a
  // live node and NodeId{} for an unknown one.
  NodeId Resolve(NodeId id) const;
  bool IsAlias(NodeId id) const;

  // Inserts or replaces the edge between e.i and e.j (stored with i < j;
  // a reversed edge is flipped). InvalidArgument for a self-loop,
  // NotFound for a missing endpoint.
  Status SetEdge(Edge e);
  // Removes the edge between a and b; NotFound if there is none.
  Status RemoveEdge(NodeId a, NodeId b);
  // The edge between a and b in either order; nullptr if none.
  const Edge* FindEdge(NodeId a, NodeId b) const;
  // The measured vector a → b if they share an edge.
  std::optional<Eigen::Vector3d> Vector(NodeId a, NodeId b) const;
  // Neighbour ids of `id` (in edge insertion order); empty for unknown ids.
  std::vector<NodeId> Neighbours(NodeId id) const;
  std::size_t Degree(NodeId id) const;
  // Calls f(neighbour, d) for each neighbour of `id` (aliases resolved), d =
  // p_neighbour − p_id, in edge insertion order; no allocation. Nothing for an
  // unknown id.
  template <typename F>
  void ForEachNeighbour(NodeId id, F&& f) const {
    const NodeId r = Resolve(id);
    const Slot* s = SlotOf(r);
    if (!s) return;
    for (std::uint32_t e : s->edges) {
      const Edge& edge = edges_[e].edge;
      if (edge.i == r) f(edge.j, edge.d);
      else f(edge.i, Eigen::Vector3d(-edge.d));
    }
  }

  // Calls f(const Edge&) for each edge of `id` (aliases resolved), in edge
  // insertion order; no allocation. Nothing for an unknown id.
  template <typename F>
  void ForEachIncidentEdge(NodeId id, F&& f) const {
    const Slot* s = SlotOf(Resolve(id));
    if (!s) return;
    for (std::uint32_t e : s->edges) f(edges_[e].edge);
  }

  // Merges `merged` into `survivor`: edges move to the survivor (a shared
  // neighbour's two edges are fused by inverse-variance weighting; the edge
  // between the two is dropped), counts and first/last seen combine, and
  // `merged` becomes an alias. `offset` = p_survivor − p_merged as measured
  // (zero when they are the same object seen twice). No node is lost.
  Status MergeNodes(NodeId survivor, NodeId merged,
                    const Eigen::Vector3d& offset = Eigen::Vector3d::Zero());

  // Live node ids in id order.
  std::vector<NodeId> NodeIds() const;
  // All live edges, each once.
  std::vector<Edge> Edges() const;
  std::size_t node_count() const { return live_nodes_; }
  std::size_t edge_count() const { return live_edges_; }
  std::size_t alias_count() const { return aliases_; }
  // Largest id ever handed out (aliases included).
  NodeId max_id() const { return NodeId{static_cast<std::int64_t>(slots_.size())}; }
  // Approximate heap bytes held (for the DESIGN §4 budget).
  std::size_t ApproxBytes() const;

  // The component of `id`: the smallest live node id reachable from it.
  // O(component); callers that need it often keep their own union-find.
  ComponentId ComponentOf(NodeId id) const;

 private:
  struct Slot {
    Node node;
    std::vector<std::uint32_t> edges;  // indices into edges_
    NodeId alias_of;                   // valid: this id was merged away
    bool live = false;
  };
  struct EdgeSlot {
    Edge edge;
    bool live = false;
  };
  const Slot* SlotOf(NodeId id) const;
  std::optional<std::uint32_t> EdgeIndex(NodeId a, NodeId b) const;

  // Chunks of 16: a frame's first write to a node or an edge after a
  // snapshot copies its chunk, and a Slot copies its edge list, so small
  // chunks keep a frame's copying small (BM_MappingFrameSnapshot; pages of 64
  // chunks keep the snapshot itself small: BM_GraphSnapshot).
  ChunkedVector<Slot, 16> slots_;  // slot k holds node id k + 1
  ChunkedVector<EdgeSlot, 16> edges_;
  std::vector<std::uint32_t> free_edges_;
  std::size_t live_nodes_ = 0;
  std::size_t live_edges_ = 0;
  std::size_t aliases_ = 0;
};

// Compass bearing of a relative vector: degrees clockwise from north in
// [0, 360). yaw_ij = atan2(d_x, d_y) with x east, y north.
double CompassBearingDeg(const Eigen::Vector3d& d);

}  // namespace oltsm::core
