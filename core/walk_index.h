#pragma once
// Inverted index over walk keys (DESIGN §5 "Candidates").
//
//   key(w) = MixHash(L, S^C(w), sector(e_1), …, sector(e_{L−1}))
//
// with 8 bearing sectors per edge; a query probes the sector tuples of its
// walk under the yaw offsets it allows (multi-probe at sector borders).
// Each map node posts the keys of its first `indexed_walks_per_node` walks in
// the bottom-k hash order of EnumerateWalks (the same order a query uses), so
// a query and the map index the same walks of the same place.
// Votes are IDF-weighted, idf(key) = ln(1 + N / df(key)); posting lists longer
// than `stop_posting_length` are skipped like stop words, so a query reads a
// bounded number of postings however large the map grows.
//
// The index holds topology only (keys → node ids, a topology signature per
// node, a union-find of components); vectors are read from the graph
// snapshot when scoring. Storage: an immutable sorted base (keys, nodes and a
// radix directory) plus a small overlay for incremental updates, folded into
// the base when it grows past a fraction of it.
//
// Not thread-safe for writes; const methods may run concurrently on a copy
// that is no longer written.

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "core/graph.h"
#include "core/ids.h"
#include "core/status.h"
#include "core/walks.h"

namespace oltsm::core {

struct WalkIndexOptions {
  WalkOptions walks;                // R = 5, cap 256
  int indexed_walks_per_node = 48;  // bottom-k walks posted per node
  int stop_posting_length = 256;    // longer lists are skipped (stop words)
  // Short walks (R = 3, the mapping-side length) are indexed beside the long
  // ones: they survive missing objects far better (a 5-node walk needs four
  // consecutive objects seen). 0 disables.
  int short_length = 3;
  int short_walks_per_node = 16;
};

// The walk lengths a node is described by: options.walks.length, then
// short_length when enabled. Same WalkOptions otherwise.
std::vector<WalkOptions> DescriptorWalkOptions(const WalkIndexOptions& options);

// Posting-list key of a walk with its bearings rotated by offset_deg.
std::uint64_t WalkIndexKey(const Walk& walk, double offset_deg = 0.0);
// The keys of `walk` under each of `offsets_deg` (same values as
// WalkIndexKey, bearings computed once), appended to `out`.
void WalkIndexKeys(const Walk& walk, const std::vector<double>& offsets_deg, std::vector<std::uint64_t>* out);

class WalkIndex {
 public:
  WalkIndex() = default;

  // Indexes every active node of `graph`. InvalidArgument for a walk length
  // outside 2..kMaxWalkLength or a class-code bound that fails.
  static Result<WalkIndex> Build(const Graph& graph, const WalkIndexOptions& options = {});

  // Incremental update after `changed` nodes were added, merged (pass both
  // ids), retired, restored or had an edge set or refined. Nodes whose
  // topology signature (class, state, neighbours, bearing sectors of their
  // edges) is unchanged are skipped — a refinement touches the index only
  // when a bearing sector changes; otherwise the walks of every node within
  // R − 1 hops are recomputed. Merged-away, retired and unknown ids lose
  // their postings.
  Status Update(const Graph& graph, const std::vector<NodeId>& changed);

  // The postings of `key`: appends node ids to `out` and returns how many
  // were read. A stop word (df > stop_posting_length) reads nothing and
  // returns 0; `*stop_word` is set when non-null.
  std::size_t Lookup(std::uint64_t key, std::vector<NodeId>* out, bool* stop_word = nullptr) const;
  // Postings of `key` (stale ones included), without reading them.
  std::size_t DocumentFrequency(std::uint64_t key) const;
  // ln(1 + N / df).
  double Idf(std::size_t df) const;

  // Component of an indexed node: the smallest node id joined to it by
  // edges seen so far (a union-find; merges only join). ComponentId{} for
  // an unknown node.
  ComponentId ComponentOf(NodeId id) const;

  const WalkIndexOptions& options() const { return options_; }
  std::size_t indexed_nodes() const { return indexed_nodes_; }
  std::size_t posting_count() const;
  std::size_t overlay_postings() const { return overlay_postings_; }
  // Nodes whose walks were recomputed by the last Update.
  std::size_t last_update_recomputed() const { return last_recomputed_; }
  // Approximate heap bytes held.
  std::size_t ApproxBytes() const;

 private:
  struct NodeInfo {
    std::uint64_t signature = 0;  // topology signature
    std::int64_t parent = 0;      // union-find parent (node id value)
    bool stale = false;           // base postings ignored (overlay has them)
    bool indexed = false;
  };
  Status Init(const WalkIndexOptions& options);
  NodeInfo& Info(NodeId id);
  const NodeInfo* FindInfo(NodeId id) const;
  std::int64_t Find(std::int64_t v) const;
  void Union(std::int64_t a, std::int64_t b);
  std::vector<std::uint64_t> KeysOf(WalkGraph& walk_graph, NodeId id) const;
  void RemoveOverlay(std::uint32_t node);
  void Compact();
  void BuildDirectory();

  WalkIndexOptions options_;
  // Base: postings sorted by (key, node); directory_[top bits] = first index.
  std::vector<std::uint64_t> base_keys_;
  std::vector<std::uint32_t> base_nodes_;
  std::vector<std::uint32_t> directory_;
  int directory_bits_ = 0;
  // Overlay: postings of nodes updated since the last compaction.
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> overlay_;
  std::unordered_map<std::uint32_t, std::vector<std::uint64_t>> overlay_keys_;
  std::size_t overlay_postings_ = 0;
  std::size_t stale_postings_ = 0;
  std::vector<NodeInfo> nodes_;  // index = id − 1
  std::size_t indexed_nodes_ = 0;
  std::size_t last_recomputed_ = 0;
};

// The topology signature of a node: class, state and (neighbour id, bearing
// sector) of each edge, hashed.
std::uint64_t TopologySignature(const Graph& graph, NodeId id);

}  // namespace oltsm::core
