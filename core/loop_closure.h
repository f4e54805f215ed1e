#pragma once
// Loop closure and merging (DESIGN §3.6). Every N frames and on each
// promotion, a session matches its STG against the long-term graph outside
// its WG through a PlaceMatcher (the localization engine of DESIGN §5, or a
// test double). A LOCALIZED answer in another component merges the two; one
// more than 3 hops away in its own component fuses the duplicates. A merge
// is one step of one frame (one transaction for storage); no node is lost
// (every merged-away id becomes an alias of its survivor).

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "core/component_layout.h"
#include "core/graph.h"
#include "core/graph_delta.h"
#include "core/ids.h"
#include "core/status.h"

namespace oltsm::core {

// One object of a place query, in the query's heading-aligned frame Q (ENU
// axes; for a session, its frame W).
struct PlaceQueryItem {
  ClassId class_id;
  std::string colour;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  NodeId source;  // the map node this item already is (STG), or NodeId{}
};

struct PlaceQuery {
  std::vector<PlaceQueryItem> items;
  std::vector<NodeId> excluded;  // map nodes never matched (the session's WG)
  Eigen::Vector3d robot_p = Eigen::Vector3d::Zero();  // the robot in Q
  double robot_yaw_enu_rad = 0.0;
};

enum class PlaceOutcome { kLocalized, kAmbiguous, kNotLocalized };

struct PlaceMatch {
  PlaceOutcome outcome = PlaceOutcome::kNotLocalized;
  ComponentId component;
  // Verified correspondences (query item index, map node), ≥ 3 when localized.
  std::vector<std::pair<std::size_t, NodeId>> pairs;
  // Q → component frame: p_component = p_Q + q_to_component.
  Eigen::Vector3d q_to_component = Eigen::Vector3d::Zero();
  double score = 0.0;
  // The best inlier and the robot's offset from it (ENU): what places the
  // answer in a component frame (FrameMatch), however the frame moved since.
  NodeId anchor;
  Eigen::Vector3d anchor_p_robot = Eigen::Vector3d::Zero();
};

// Puts an answer made without a frame (component and q_to_component unset)
// into `layouts`' frames: component = the anchor's, q_to_component = anchor
// position + anchor_p_robot − query.robot_p. An anchor merged away since is
// resolved; one gone or unplaced makes the answer kNotLocalized.
PlaceMatch FrameMatch(const Graph& graph, const ComponentLayouts& layouts, const PlaceQuery& query, PlaceMatch match);

// A global place matcher over the live long-term graph. Not thread-safe:
// called on the map's writer.
class PlaceMatcher {
 public:
  virtual ~PlaceMatcher() = default;
  // Matches `query`; an unmatched query is kNotLocalized, not an error.
  virtual Result<PlaceMatch> Match(const Graph& graph, const ComponentLayouts& layouts,
                                   const PlaceQuery& query) = 0;
  // Told after each frame what changed, so an index can follow the graph.
  virtual void OnGraphChanged(const Graph& graph, const GraphDelta& delta) {
    (void)graph;
    (void)delta;
  }
};

// Place queries answered off the map's writer (the server's loop closure and
// relocalization, DESIGN §4: the writer must not wait for a localizer
// query). The mapper hands over a query with the graph it was made on and
// applies the answer at a later frame of the same session, against the
// graph as it is then (ids resolved, pairs re-checked by ApplyLoopClosure,
// the frame from FrameMatch). Submit and Finished are called on the writer;
// the answering happens elsewhere.
class AsyncPlaceMatcher {
 public:
  virtual ~AsyncPlaceMatcher() = default;
  // Queues `query` (answered against `graph`, a copy-on-write copy the
  // matcher keeps). False when the queue is full: nothing is kept, the
  // mapper asks again at a later frame.
  virtual bool Submit(std::uint64_t ticket, const Graph& graph, PlaceQuery query) = 0;
  // The answers finished since the last call (unframed: FrameMatch them).
  virtual std::vector<std::pair<std::uint64_t, Result<PlaceMatch>>> Finished() = 0;
};

struct LoopClosureOutcome {
  std::vector<std::pair<NodeId, NodeId>> merged;  // (merged-away, survivor)
  bool components_merged = false;
};

// Applies a LOCALIZED `match` of a query whose items carry their `source`
// nodes: each pair (item with source s, map node m) is one object seen twice.
// Another component: the components merge (older frame kept) and every pair
// fuses. Same component: a pair fuses only if m is more than `min_hops` hops
// from s. Survivor = the older (smaller) id; the merged-away id becomes an
// alias. Pairs whose classes differ are skipped. Records the changes.
Result<LoopClosureOutcome> ApplyLoopClosure(Graph& graph, ComponentLayouts& layouts, const PlaceQuery& query,
                                            const PlaceMatch& match, DeltaRecorder& recorder, int min_hops = 3);

// After a merge, the two sides of one place overlap: fuses every pair of
// active same-class `nodes` whose `positions` (one local layout) are within
// `radius_m` and that share no edge (co-observed objects are distinct). Older
// id survives. Returns the (merged-away, survivor) pairs, recorded.
Result<std::vector<std::pair<NodeId, NodeId>>> FuseOverlappingDuplicates(
    Graph& graph, ComponentLayouts& layouts, const std::vector<NodeId>& nodes,
    const std::unordered_map<NodeId, Eigen::Vector3d>& positions, double radius_m, DeltaRecorder& recorder);

// What the other component says about merging with it, from the session's
// whole working graph — negative evidence like the localizer's
// contradictions (core/localizer.h step 4), over more objects than the
// query's five. Each active WG node not already in `target`, posed there:
//
//   p_target = p_W + q_to_target
//
// is *supported* if a node of its class of `target` lies within `radius_m`
// (in the plane), *contradicted* if only nodes of other classes do (the
// target is mapped there, and says something else is), *unmapped* if none.
// A repeating corridor gives a false match whose query objects all agree,
// but the wider WG then lands on objects of other classes.
struct MergeEvidence {
  int support = 0;
  int contradictions = 0;
  int unmapped = 0;
};
MergeEvidence MergeAgreement(const Graph& graph, const ComponentLayouts& layouts, ComponentId target,
                             const Eigen::Vector3d& q_to_target,
                             const std::unordered_map<NodeId, Eigen::Vector3d>& wg_positions, double radius_m);

// True if b is within `hops` edges of a (BFS bounded by `hops`).
bool WithinHops(const Graph& graph, NodeId a, NodeId b, int hops);

// The length (metres, Σ |d| of the edges) of the shortest path from a to b
// through the graph, if it is at most `max_m` and found within `max_nodes`
// settled nodes (Dijkstra); otherwise nullopt (farther, unreachable, or a
// search too large to tell).
std::optional<double> PathLengthWithin(const Graph& graph, NodeId a, NodeId b, double max_m, int max_nodes);

// Whether a loop closure inside one component is a plausible drift
// correction: the pair's layout distance d (where the map now puts the two
// nodes said to be one object) must be the drift accumulated along the path
// between their sightings, d ≤ max(min_m, per_metre · L) with L the shortest
// graph path between them. A repeating place matched one period away in a
// layout accurate to centimetres asks for d of metres over a short L.
bool PlausibleDrift(const Graph& graph, NodeId a, NodeId b, double d_m, double min_m, double per_metre);

}  // namespace oltsm::core
