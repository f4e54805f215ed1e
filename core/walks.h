#pragma once
// Walks (paper Algorithm 2, DESIGN §5). A walk of length R visits R nodes
// (R − 1 edges) along a simple path — the paper's "three-step" descriptor
// L_i–L_j–L_k is R = 3. R = 5 for localization, 3 for the mapping-side
// checks. Enumeration is deterministic (neighbours in id order); past the
// cap (default 256 per node) the walks whose keys hash smallest are kept
// (bottom-k sampling by hash of (L, S^C), then of the bearing sectors), so a
// query and the map keep the same walks of the same place.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <deque>
#include <unordered_map>
#include <vector>

#include "core/class_code.h"
#include "core/graph.h"
#include "core/ids.h"
#include "core/query_graph.h"

namespace oltsm::core {

inline constexpr int kMaxWalkLength = 8;
inline constexpr int kBearingSectors = 8;

struct WalkOptions {
  int length = 5;                         // R, nodes per walk, 2..kMaxWalkLength
  int cap = 256;                          // walks kept per root node
  std::uint64_t radix = kDefaultClassRadix;
};

// Sector of the compass bearing of d rotated by offset_deg (clockwise):
// floor(((yaw(d) + offset) mod 360) / (360 / kBearingSectors)).
int BearingSector(const Eigen::Vector3d& d, double offset_deg = 0.0);
// The same from a compass bearing already computed (CompassBearingDeg(d)),
// for probing one walk under many offsets.
int SectorOfBearing(double bearing_deg, double offset_deg = 0.0);

struct WalkStep {
  int to = -1;                                  // vertex index
  Eigen::Vector3d d = Eigen::Vector3d::Zero();  // vector from → to
  int sector = 0;                               // BearingSector(d), computed once
};

// The graph walks run on: vertices with classes and oriented vectors. Built
// over a query (all vertices up front) or lazily over a map graph (vertices
// interned and expanded on first touch, so a query reads only the map region
// it walks). Retired map nodes are not walked. Not thread-safe (lazy).
class WalkGraph {
 public:
  static WalkGraph FromQuery(const QueryGraph& query);
  // `graph` must outlive the WalkGraph.
  static WalkGraph OverMap(const Graph& graph);

  // Vertex of a live, active map node (aliases resolved); -1 if none.
  int VertexOf(NodeId id);
  NodeId NodeOf(int v) const { return vertices_[static_cast<std::size_t>(v)].node; }
  ClassId ClassOf(int v) const { return vertices_[static_cast<std::size_t>(v)].class_id; }
  // Steps out of v in neighbour order (id order for a map, index for a query).
  const std::vector<WalkStep>& Steps(int v);
  std::size_t size() const { return vertices_.size(); }

 private:
  struct Vertex {
    NodeId node;
    ClassId class_id;
    bool expanded = false;
    std::vector<WalkStep> steps;
  };
  const Graph* graph_ = nullptr;
  std::deque<Vertex> vertices_;  // deque: Steps() references stay valid as vertices are added
  std::unordered_map<NodeId, int> index_;
};

struct Walk {
  std::array<int, kMaxWalkLength> vertices{};  // vertices[0] = root
  std::array<Eigen::Vector3d, kMaxWalkLength - 1> vectors{};  // e: v[e] → v[e+1]
  int length = 0;                // R (nodes)
  ClassCode code;                // S^C, keyed with L
  std::uint64_t code_hash = 0;   // MixHash of (L, S^C): the sampling order
  std::uint64_t sector_hash = 0; // MixHash of the bearing sectors: tie-break
  std::uint32_t sectors = 0;     // BearingSector of each edge, 3 bits, first edge highest
  int edges() const { return length - 1; }
};

// The walks of R nodes rooted at `root`, at most `cap`, sorted by
// (code_hash, sector_hash, enumeration order). Empty for an invalid root.
std::vector<Walk> EnumerateWalks(WalkGraph& graph, int root, const WalkOptions& options);

// The walks of R nodes rooted at `root` whose class code S^C is one of
// `codes` (values for length R, sorted ascending), at most 4 × cap of them
// in the same bottom-k order as EnumerateWalks. The search follows only
// prefixes of those codes, so scoring a map node against a query node's
// walks reads a fraction of the map node's paths. Every walk with a listed
// code that EnumerateWalks keeps is among them (eq. 6 then takes the best
// over a superset): the cap binds on EnumerateWalks' set first.
std::vector<Walk> EnumerateMatchingWalks(WalkGraph& graph, int root, const WalkOptions& options,
                                         const std::vector<std::uint64_t>& codes);

}  // namespace oltsm::core
