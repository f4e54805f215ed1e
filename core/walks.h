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
  double norm = 0.0;                            // |d|, computed once (eq. 6 reads it per pair)
  int sector = 0;                               // BearingSector(d), computed once
  std::int32_t to_class = 0;                    // ClassOf(to), read once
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
  friend class WalkEnumerator;  // walks.cc: reuses the buffers below
  friend struct WalkOutput;     // walks.cc: reads the payloads below
  // A complete walk during enumeration: its bottom-k order (the heap holds
  // only these keys, so a sift moves 24 bytes, not the whole walk) and the
  // slot of its payload.
  struct Candidate {
    std::uint64_t code_hash;
    std::uint64_t sector_hash;
    std::uint32_t order;
    std::uint32_t slot;  // index into slots_
  };
  struct Payload {
    std::uint64_t code;
    std::uint32_t sectors;
    std::array<const WalkStep*, kMaxWalkLength - 1> steps;
  };
  struct Vertex {
    NodeId node;
    ClassId class_id;
    bool expanded = false;
    std::vector<WalkStep> steps;
  };
  const Graph* graph_ = nullptr;
  std::deque<Vertex> vertices_;  // deque: Steps() references stay valid as vertices are added
  std::unordered_map<NodeId, int> index_;
  std::vector<Candidate> heap_;  // the bottom-k kept so far (a max-heap)
  std::vector<Payload> slots_;   // their payloads; an evicted walk's slot is reused
};

struct Walk {
  // Vectors past edges() are unspecified (not zeroed: enumeration writes
  // hundreds of walks per node, and zeroing them was a measurable cost).
  Walk() {}  // NOLINT(modernize-use-equals-default): = default would zero on value-initialization
  std::array<int, kMaxWalkLength> vertices{};  // vertices[0] = root
  std::array<Eigen::Vector3d, kMaxWalkLength - 1> vectors;  // e: v[e] → v[e+1]
  int length = 0;                // R (nodes)
  ClassCode code;                // S^C, keyed with L
  std::uint64_t code_hash = 0;   // MixHash of (L, S^C): the sampling order
  std::uint64_t sector_hash = 0; // MixHash of the bearing sectors: tie-break
  std::uint32_t sectors = 0;     // BearingSector of each edge, 3 bits, first edge highest
  int edges() const { return length - 1; }
};

// A walk as eq. 6 reads the map side: its key, its sectors and its edges,
// which point into the WalkGraph's steps (valid while that graph lives; a
// vertex's steps never move once expanded) — each with its vector and that
// vector's norm. 80 bytes against a Walk's 248: a query keeps the walks of
// ~250 map nodes, ~300 each.
struct WalkRef {
  std::uint64_t code_hash = 0;  // as Walk::code_hash
  std::uint64_t code = 0;       // S^C (Walk::code.value)
  std::uint32_t sectors = 0;    // as Walk::sectors
  int length = 0;               // R (nodes)
  std::array<const WalkStep*, kMaxWalkLength - 1> steps{};
  int edges() const { return length - 1; }
};

// The walks of R nodes rooted at `root`, at most `cap`, sorted by
// (code_hash, sector_hash, enumeration order). Empty for an invalid root.
std::vector<Walk> EnumerateWalks(WalkGraph& graph, int root, const WalkOptions& options);

// The class codes of one walk length as a trie over their digits (class + 1,
// most significant first): the enumeration of matching walks follows a step
// only where the trie has that class next, so a code filter costs a short
// scan per step instead of a search over all codes.
class CodeTrie {
 public:
  CodeTrie() = default;
  // The trie of `codes` (any order, duplicates allowed), each of `length`
  // digits in `radix`.
  static CodeTrie Build(const std::vector<std::uint64_t>& codes, int length, std::uint64_t radix);
  bool empty() const { return nodes_.size() <= 1; }
  // The child of trie node `at` (0 = the empty prefix) by `digit`; -1 if none.
  int Child(int at, std::uint64_t digit) const {
    const TrieNode& n = nodes_[static_cast<std::size_t>(at)];
    for (std::uint32_t k = n.first; k < n.first + n.count; ++k)
      if (edges_[k].digit == digit) return static_cast<int>(edges_[k].child);
    return -1;
  }
  int length() const { return length_; }
  // The radix the codes were built in (their digits read in it).
  std::uint64_t radix() const { return radix_; }
  // The smallest sampling hash MixHash(S^C ⊕ MixHash(L)) of the codes below
  // trie node `at`: once the bottom-k heap is full and its largest kept hash
  // is smaller, no walk below `at` can enter it, and the enumeration skips
  // the whole subtree (the result is unchanged). At a node `length` digits
  // deep it is the sampling hash of the one code ending there.
  std::uint64_t MinHash(int at) const { return nodes_[static_cast<std::size_t>(at)].min_hash; }

 private:
  struct TrieNode {
    std::uint32_t first = 0, count = 0;  // children: edges_[first, first + count)
    std::uint64_t min_hash = ~std::uint64_t{0};
  };
  struct TrieEdge {
    std::uint64_t digit;
    std::uint32_t child;
  };
  std::vector<TrieNode> nodes_;
  std::vector<TrieEdge> edges_;
  int length_ = 0;
  std::uint64_t radix_ = 0;
};

// The walks of R nodes rooted at `root` whose class code S^C is one of
// `codes` (values for length R, sorted ascending), at most cap of them in
// the same bottom-k order as EnumerateWalks. The search follows only
// prefixes of those codes, so scoring a map node against a query node's
// walks reads a fraction of the map node's paths. Every walk with a listed
// code that EnumerateWalks keeps is among them: the bottom-k of a subset
// holds every member of the whole set's bottom-k that lies in the subset.
// (Until the fourth session 4 × cap were kept; the extra walks were ones
// EnumerateWalks never keeps, and cost half the query time on dense maps.)
std::vector<Walk> EnumerateMatchingWalks(WalkGraph& graph, int root, const WalkOptions& options,
                                         const std::vector<std::uint64_t>& codes);
// The same with the codes as a trie built for options.length (an empty
// result for a trie of another length).
std::vector<Walk> EnumerateMatchingWalks(WalkGraph& graph, int root, const WalkOptions& options,
                                         const CodeTrie& codes);
// The same walks, in the same order, as WalkRefs into `graph`; with
// `max_code_hash`, only the walks whose sampling hash is at most it (the
// node's descriptor bound, WalkIndex::DescriptorBound: then exactly the
// walks of `codes` among the node's bottom-k, boundary code whole), and the
// search skips every prefix whose codes all hash above it.
std::vector<WalkRef> EnumerateMatchingWalkRefs(WalkGraph& graph, int root, const WalkOptions& options,
                                               const CodeTrie& codes,
                                               std::uint64_t max_code_hash = ~std::uint64_t{0});

}  // namespace oltsm::core
