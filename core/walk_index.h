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
// snapshot when scoring.
//
// Storage is persistent, so a copy (the one each published snapshot carries)
// costs O(runs + N/64), not O(index): postings live in immutable runs sorted
// by (key, node) — the base, written by Build and by compaction, and a few
// newer runs, one per Update, merged pairwise while the older of the last two
// is at most twice the newer (sizes halve towards the newest, so there are
// O(log) of them) and folded into the base when they together pass 1/8 of
// it. Runs are shared_ptr<const>: a copy shares every run, and an update
// never writes one. Per-node state sits in copy-on-write chunks of 64 nodes
// (ChunkedVector): an update un-shares only the chunks of the nodes it
// touches. A run holds the postings of generations [first, last] (the Build
// is generation 0, each Update the next); a posting of node n is live iff the
// generation that last wrote n's postings lies in the run's range, so an
// update supersedes a node's old postings by stamping its generation, without
// touching the runs that hold them; merges drop what is no longer live.
//
// Not thread-safe for writes; const methods may run concurrently on a copy
// that is no longer written, while the original goes on being updated.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "core/chunked_vector.h"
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
  // Runs newer than the base are folded into it once they hold more than
  // max(compaction_min_postings, base postings / 8).
  int compaction_min_postings = 4096;
};

// The walk lengths a node is described by: options.walks.length, then
// short_length when enabled. Same WalkOptions otherwise.
std::vector<WalkOptions> DescriptorWalkOptions(const WalkIndexOptions& options);

// Posting-list key of a walk with its bearings rotated by offset_deg.
std::uint64_t WalkIndexKey(const Walk& walk, double offset_deg = 0.0);
// The keys of `walk` under each of `offsets_deg` (same values as
// WalkIndexKey, bearings computed once), appended to `out`; an offset whose
// key equals the previous offset's appends nothing (pass offsets in
// ascending order and most repeats go).
void WalkIndexKeys(const Walk& walk, const std::vector<double>& offsets_deg, std::vector<std::uint64_t>* out);

class WalkIndex {
 public:
  WalkIndex() = default;

  // Indexes every active node of `graph`. InvalidArgument for a walk length
  // outside 2..kMaxWalkLength or a class-code bound that fails.
  static Result<WalkIndex> Build(const Graph& graph, const WalkIndexOptions& options = {});
  // Build in parts, for a caller with threads (core has none): below.
  class Builder;

  // Incremental update after `changed` nodes were added, merged (pass both
  // ids), retired, restored or had an edge set or refined. Nodes whose
  // topology signature (class, state, neighbours, bearing sectors of their
  // edges) is unchanged are skipped — a refinement touches the index only
  // when a bearing sector changes; otherwise the walks of every node within
  // R − 2 hops of it are recomputed (within R − 2 hops of its neighbours too
  // when it changed activity or is new, or was merged into: walk_index.cc).
  // For an edge, pass both ends. Merged-away, retired and unknown ids lose
  // their postings.
  //
  // `pace`, when given, is called after every kPaceNodes recomputed roots:
  // a caller with threads may give the cores away there (core has none; the
  // map's index thread sleeps in it past capacity: api/index_maintainer.h).
  static constexpr std::size_t kPaceNodes = 64;
  Status Update(const Graph& graph, const std::vector<NodeId>& changed, const std::function<void()>* pace = nullptr);

  // The live postings of `key`: appends node ids to `out` and returns how
  // many were read (superseded ones are read and skipped). A stop word (df > stop_posting_length) reads nothing and
  // returns 0; `*stop_word` is set when non-null.
  std::size_t Lookup(std::uint64_t key, std::vector<NodeId>* out, bool* stop_word = nullptr) const;
  // Postings of `key` (superseded ones not yet merged away included),
  // without reading them.
  std::size_t DocumentFrequency(std::uint64_t key) const;
  // ln(1 + N / df).
  double Idf(std::size_t df) const;

  // The node's descriptor bound for the l-th of DescriptorWalkOptions: the
  // sampling hash (Walk::code_hash) of the last of its walks EnumerateWalks
  // keeps when that many reach the cap, else ~0 (every walk is kept). Walk
  // hashes depend on topology and classes only, so the bound is as current
  // as the node's postings. ~0 for a node not indexed.
  std::uint64_t DescriptorBound(NodeId id, std::size_t length_index) const;

  // Component of an indexed node: the smallest node id joined to it by
  // edges seen so far (a union-find; merges only join). ComponentId{} for
  // an unknown node.
  ComponentId ComponentOf(NodeId id) const;

  const WalkIndexOptions& options() const { return options_; }
  std::size_t indexed_nodes() const { return indexed_nodes_; }
  std::size_t posting_count() const;
  // Postings in the runs newer than the base (folded into it past 1/8).
  std::size_t overlay_postings() const;
  // Runs newer than the base.
  std::size_t overlay_runs() const { return runs_.size(); }
  // Nodes whose walks were recomputed by the last Update.
  std::size_t last_update_recomputed() const { return last_recomputed_; }
  // Approximate heap bytes held (shared runs and chunks counted fully).
  std::size_t ApproxBytes() const;

 private:
  struct NodeInfo {
    std::uint64_t signature = 0;   // topology signature
    std::int64_t parent = 0;       // union-find parent (node id value)
    std::uint32_t generation = 0;  // the Build (0) or Update that last wrote its postings
    bool indexed = false;
    std::array<std::uint64_t, 2> bounds{~std::uint64_t{0}, ~std::uint64_t{0}};  // DescriptorBound
  };
  // Immutable postings sorted by (key, node), of generations [first, last];
  // directory[top `bits` bits of a key] = index of its first posting.
  struct Run {
    std::vector<std::uint64_t> keys;
    std::vector<std::uint32_t> nodes;
    std::vector<std::uint32_t> directory;
    int bits = 0;
    std::uint32_t first = 0, last = 0;
    std::size_t size() const { return keys.size(); }
    // [lo, hi) of `key`'s postings.
    std::pair<std::size_t, std::size_t> Range(std::uint64_t key) const;
  };
  using Postings = std::vector<std::pair<std::uint64_t, std::uint32_t>>;
  Status Init(const WalkIndexOptions& options);
  NodeInfo& Info(NodeId id);
  const NodeInfo* FindInfo(NodeId id) const;
  bool Live(const Run& run, std::uint32_t node) const;
  std::int64_t Find(std::int64_t v) const;
  void Union(std::int64_t a, std::int64_t b);
  // The keys `id` posts; its descriptor bounds into `bounds`.
  std::vector<std::uint64_t> KeysOf(WalkGraph& walk_graph, NodeId id, std::array<std::uint64_t, 2>* bounds) const;
  // A run of `postings` (sorted) for generations [first, last].
  static std::shared_ptr<const Run> MakeRun(const Postings& postings, std::uint32_t first, std::uint32_t last);
  // The live postings of runs, merged into one run over their generations.
  std::shared_ptr<const Run> Merge(const std::vector<const Run*>& runs) const;
  void Compact();

  WalkIndexOptions options_;
  std::shared_ptr<const Run> base_;
  std::vector<std::shared_ptr<const Run>> runs_;  // newer than the base, oldest first
  ChunkedVector<NodeInfo> nodes_;                 // index = id − 1
  std::uint32_t generation_ = 0;
  std::size_t indexed_nodes_ = 0;
  std::size_t last_recomputed_ = 0;
};

// Build in parts. The constructor does the serial part (signatures,
// components, the active nodes to index); Enumerate(k) the walks of the k-th
// of `parts` equal slices of those nodes, over a WalkGraph of its own, writing
// only that slice's postings and bounds — so the parts may run at once, one
// per thread, while `graph` does not change; Finish sorts what they found
// into the index. The index is the same as Build's whatever the number of
// parts (WalkIndexTest.BuildInPartsIsTheSameIndex): a node's walks depend on
// the graph alone. A server builds a map's index at start-up this way on
// every core (api/index_maintainer.cc): the walks are most of the time a
// restart takes before it serves.
class WalkIndex::Builder {
 public:
  Builder(const Graph& graph, const WalkIndexOptions& options, std::size_t parts);
  std::size_t parts() const { return postings_.size(); }
  // Part k < parts(), once each, in any order or at once.
  void Enumerate(std::size_t part);
  // After every part: the index, or why it could not be built (Build's errors).
  Result<WalkIndex> Finish() &&;

 private:
  const Graph& graph_;
  Status status_;
  WalkIndex index_;
  std::vector<NodeId> roots_;                          // the nodes indexed, in id order
  std::vector<std::array<std::uint64_t, 2>> bounds_;   // per root
  std::vector<Postings> postings_;                     // per part
};

// The topology signature of a node: class, state and (neighbour id, bearing
// sector) of each edge, hashed.
std::uint64_t TopologySignature(const Graph& graph, NodeId id);

}  // namespace oltsm::core
