#include "core/walk_index.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <cstdint>

#include "core/layout.h"

namespace oltsm::core {

namespace {

std::uint64_t KeyOfSectors(const Walk& walk, std::uint64_t sectors) {
  return MixHash(walk.code_hash ^ MixHash(sectors + (static_cast<std::uint64_t>(walk.length) << 32)));
}

}  // namespace

std::uint64_t WalkIndexKey(const Walk& walk, double offset_deg) {
  // key = MixHash(L, S^C, sector(e_1), …, sector(e_{L−1}))
  std::uint64_t sectors = 0;
  for (int e = 0; e < walk.edges(); ++e) {
    sectors = sectors * kBearingSectors +
              static_cast<std::uint64_t>(BearingSector(walk.vectors[static_cast<std::size_t>(e)], offset_deg));
  }
  return KeyOfSectors(walk, sectors);
}

void WalkIndexKeys(const Walk& walk, const std::vector<double>& offsets_deg, std::vector<std::uint64_t>* out) {
  std::array<double, kMaxWalkLength - 1> bearing{};
  for (int e = 0; e < walk.edges(); ++e)
    bearing[static_cast<std::size_t>(e)] = CompassBearingDeg(walk.vectors[static_cast<std::size_t>(e)]);
  // Neighbouring offsets mostly fall in the same sectors: a tuple equal to
  // the previous offset's is not hashed again.
  std::uint64_t previous = UINT64_MAX;
  for (double o : offsets_deg) {
    std::uint64_t sectors = 0;
    for (int e = 0; e < walk.edges(); ++e)
      sectors = sectors * kBearingSectors + static_cast<std::uint64_t>(SectorOfBearing(bearing[static_cast<std::size_t>(e)], o));
    if (sectors == previous) continue;
    previous = sectors;
    out->push_back(KeyOfSectors(walk, sectors));
  }
}

std::vector<WalkOptions> DescriptorWalkOptions(const WalkIndexOptions& options) {
  std::vector<WalkOptions> out{options.walks};
  if (options.short_length >= 2 && options.short_walks_per_node > 0 &&
      options.short_length != options.walks.length) {
    WalkOptions s = options.walks;
    s.length = options.short_length;
    out.push_back(s);
  }
  return out;
}

std::uint64_t TopologySignature(const Graph& graph, NodeId id) {
  const NodeId r = graph.Resolve(id);
  const Node* n = graph.FindNode(r);
  if (!n || r != id) return 0;
  std::uint64_t h = MixHash(static_cast<std::uint64_t>(n->class_id.value + 1) * 4 +
                            static_cast<std::uint64_t>(n->state));
  std::vector<NodeId> nbrs = graph.Neighbours(id);
  std::sort(nbrs.begin(), nbrs.end());
  for (NodeId k : nbrs) {
    const Node* nk = graph.FindNode(k);
    const std::optional<Eigen::Vector3d> d = graph.Vector(id, k);
    if (!nk || !d) continue;
    const auto word = static_cast<std::uint64_t>(k.value) * 16 +
                      static_cast<std::uint64_t>(BearingSector(*d)) * 2 +
                      (nk->state == NodeState::kActive ? 1u : 0u);
    h = MixHash(h ^ MixHash(word));
  }
  return h == 0 ? 1 : h;
}

Status WalkIndex::Init(const WalkIndexOptions& options) {
  const int R = options.walks.length;
  if (R < 2 || R > kMaxWalkLength) {
    return InvalidArgument("walk length must be in 2.." + std::to_string(kMaxWalkLength), "length");
  }
  OLTSM_RETURN_IF_ERROR(CheckClassCodeBound(options.walks.radix, R));
  if (options.short_length > kMaxWalkLength) return InvalidArgument("short walk length too long", "short_length");
  OLTSM_RETURN_IF_ERROR(CheckClassCodeBound(options.walks.radix, std::max(options.short_length, 1)));
  if (options.indexed_walks_per_node <= 0 || options.stop_posting_length <= 0) {
    return InvalidArgument("index caps must be positive", "indexed_walks_per_node");
  }
  options_ = options;
  return Status::Ok();
}

WalkIndex::NodeInfo& WalkIndex::Info(NodeId id) {
  const auto k = static_cast<std::size_t>(id.value - 1);
  while (nodes_.size() <= k) {
    NodeInfo info;
    info.parent = static_cast<std::int64_t>(nodes_.size()) + 1;
    nodes_.push_back(info);
  }
  return nodes_.Mutable(k);
}

std::uint64_t WalkIndex::DescriptorBound(NodeId id, std::size_t length_index) const {
  const NodeInfo* info = FindInfo(id);
  if (!info || !info->indexed || length_index >= info->bounds.size()) return ~std::uint64_t{0};
  return info->bounds[length_index];
}

const WalkIndex::NodeInfo* WalkIndex::FindInfo(NodeId id) const {
  if (!id.valid() || static_cast<std::size_t>(id.value) > nodes_.size()) return nullptr;
  return &nodes_[static_cast<std::size_t>(id.value - 1)];
}

bool WalkIndex::Live(const Run& run, std::uint32_t node) const {
  const std::uint32_t g = nodes_[node - 1].generation;
  return g >= run.first && g <= run.last;
}

std::int64_t WalkIndex::Find(std::int64_t v) const {
  while (nodes_[static_cast<std::size_t>(v - 1)].parent != v) v = nodes_[static_cast<std::size_t>(v - 1)].parent;
  return v;
}

void WalkIndex::Union(std::int64_t a, std::int64_t b) {
  // Union by smallest root: a component is named by its oldest node.
  std::int64_t ra = Find(a), rb = Find(b);
  if (ra == rb) return;
  if (rb < ra) std::swap(ra, rb);
  nodes_.Mutable(static_cast<std::size_t>(rb - 1)).parent = ra;
  // Path compression for both ends.
  for (std::int64_t v : {a, b}) {
    while (v != ra) {
      const std::int64_t next = nodes_[static_cast<std::size_t>(v - 1)].parent;
      if (next != ra) nodes_.Mutable(static_cast<std::size_t>(v - 1)).parent = ra;
      v = next;
    }
  }
}

ComponentId WalkIndex::ComponentOf(NodeId id) const {
  if (!FindInfo(id)) return ComponentId{};
  return ComponentId{Find(id.value)};
}

std::vector<std::uint64_t> WalkIndex::KeysOf(WalkGraph& walk_graph, NodeId id,
                                             std::array<std::uint64_t, 2>* bounds) const {
  std::vector<std::uint64_t> keys;
  bounds->fill(~std::uint64_t{0});
  const int v = walk_graph.VertexOf(id);
  if (v < 0) return keys;
  std::size_t l = 0;
  for (const WalkOptions& wo : DescriptorWalkOptions(options_)) {
    const std::vector<Walk> walks = EnumerateWalks(walk_graph, v, wo);
    if (l < bounds->size() && !walks.empty() && walks.size() >= static_cast<std::size_t>(wo.cap))
      (*bounds)[l] = walks.back().code_hash;
    ++l;
    const int cap = wo.length == options_.walks.length ? options_.indexed_walks_per_node : options_.short_walks_per_node;
    const std::size_t n = std::min<std::size_t>(walks.size(), static_cast<std::size_t>(cap));
    for (std::size_t w = 0; w < n; ++w) keys.push_back(WalkIndexKey(walks[w]));
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

std::pair<std::size_t, std::size_t> WalkIndex::Run::Range(std::uint64_t key) const {
  if (keys.empty()) return {0, 0};
  const auto b = static_cast<std::size_t>(key >> (64 - bits));
  auto range = std::equal_range(keys.begin() + directory[b], keys.begin() + directory[b + 1], key);
  return {static_cast<std::size_t>(range.first - keys.begin()), static_cast<std::size_t>(range.second - keys.begin())};
}

std::shared_ptr<const WalkIndex::Run> WalkIndex::MakeRun(const Postings& postings, std::uint32_t first,
                                                         std::uint32_t last) {
  auto run = std::make_shared<Run>();
  run->first = first;
  run->last = last;
  run->keys.reserve(postings.size());
  run->nodes.reserve(postings.size());
  for (const auto& [key, node] : postings) {
    run->keys.push_back(key);
    run->nodes.push_back(node);
  }
  // Radix directory over the top bits: about two postings per slot.
  const std::size_t p = postings.size();
  int bits = 1;
  while (bits < 24 && (std::size_t{1} << bits) < p / 2 + 1) ++bits;
  run->bits = bits;
  run->directory.assign((std::size_t{1} << bits) + 1, 0);
  std::size_t i = 0;
  for (std::size_t b = 0; b < (std::size_t{1} << bits); ++b) {
    while (i < p && (run->keys[i] >> (64 - bits)) < b) ++i;
    run->directory[b] = static_cast<std::uint32_t>(i);
  }
  run->directory.back() = static_cast<std::uint32_t>(p);
  return run;
}

std::shared_ptr<const WalkIndex::Run> WalkIndex::Merge(const std::vector<const Run*>& runs) const {
  // Each run is sorted; their live postings are concatenated and merged
  // in place run by run (std::inplace_merge), O(total · log runs).
  Postings postings;
  std::size_t total = 0;
  std::uint32_t first = UINT32_MAX, last = 0;
  for (const Run* r : runs) {
    total += r->size();
    first = std::min(first, r->first);
    last = std::max(last, r->last);
  }
  postings.reserve(total);
  for (const Run* r : runs) {
    const std::size_t mid = postings.size();
    for (std::size_t i = 0; i < r->size(); ++i)
      if (Live(*r, r->nodes[i])) postings.emplace_back(r->keys[i], r->nodes[i]);
    std::inplace_merge(postings.begin(), postings.begin() + static_cast<std::ptrdiff_t>(mid), postings.end());
  }
  return MakeRun(postings, runs.empty() ? 0 : first, last);
}

Result<WalkIndex> WalkIndex::Build(const Graph& graph, const WalkIndexOptions& options) {
  Builder builder(graph, options, 1);
  builder.Enumerate(0);
  return std::move(builder).Finish();
}

WalkIndex::Builder::Builder(const Graph& graph, const WalkIndexOptions& options, std::size_t parts)
    : graph_(graph), postings_(std::max<std::size_t>(parts, 1)) {
  status_ = index_.Init(options);
  if (!status_.ok()) return;
  if (graph.max_id().valid()) index_.Info(graph.max_id());
  for (NodeId id : graph.NodeIds()) {
    index_.Info(id).signature = TopologySignature(graph, id);
    for (NodeId k : graph.Neighbours(id)) index_.Union(id.value, k.value);
    if (graph.FindNode(id)->state != NodeState::kActive) continue;
    index_.Info(id).indexed = true;
    ++index_.indexed_nodes_;
    roots_.push_back(id);
  }
  bounds_.resize(roots_.size());
}

void WalkIndex::Builder::Enumerate(std::size_t part) {
  if (!status_.ok() || part >= parts()) return;
  const std::size_t begin = roots_.size() * part / parts(), end = roots_.size() * (part + 1) / parts();
  WalkGraph walk_graph = WalkGraph::OverMap(graph_);
  Postings& out = postings_[part];
  for (std::size_t r = begin; r < end; ++r) {
    for (std::uint64_t key : index_.KeysOf(walk_graph, roots_[r], &bounds_[r])) {
      out.emplace_back(key, static_cast<std::uint32_t>(roots_[r].value));
    }
  }
}

Result<WalkIndex> WalkIndex::Builder::Finish() && {
  if (!status_.ok()) return status_;
  for (std::size_t r = 0; r < roots_.size(); ++r) index_.Info(roots_[r]).bounds = bounds_[r];
  std::size_t total = 0;
  for (const Postings& part : postings_) total += part.size();
  Postings all = std::move(postings_[0]);
  all.reserve(total);
  for (std::size_t k = 1; k < parts(); ++k) {
    all.insert(all.end(), postings_[k].begin(), postings_[k].end());
    Postings().swap(postings_[k]);  // each part's memory goes as it is copied
  }
  std::sort(all.begin(), all.end());
  index_.base_ = MakeRun(all, 0, 0);
  return std::move(index_);
}

void WalkIndex::Compact() {
  std::vector<const Run*> all{base_.get()};
  for (const auto& r : runs_) all.push_back(r.get());
  base_ = Merge(all);
  runs_.clear();
}

Status WalkIndex::Update(const Graph& graph, const std::vector<NodeId>& changed, const std::function<void()>* pace) {
  last_recomputed_ = 0;
  if (!base_) base_ = MakeRun({}, 0, 0);  // a default-constructed index
  if (graph.max_id().valid()) Info(graph.max_id());
  // This update's generation: stamping a node with it supersedes every
  // posting it had (they lie in runs of older generations).
  const std::uint32_t gen = ++generation_;
  auto drop = [&](NodeId id) {
    NodeInfo& info = Info(id);
    info.generation = gen;
    if (info.indexed) --indexed_nodes_;
    info.indexed = false;
  };
  // The region to recompute. A walk of R nodes that reads a change (an edge
  // added, removed or turned into another sector, a node retired, restored
  // or merged away) first meets it at a node n: its R − 1 edges are taken in
  // order, the ones before unchanged, so n is at most R − 2 hops from the
  // root — and n's signature holds what changed (its edge set and sectors,
  // and each neighbour's activity; a node's class is fixed when it is made).
  // So the nodes within R − 2 hops of every node whose signature changed
  // are all the roots whose walks changed.
  // Such an n is noted by the caller or found here: a noted edge's ends are
  // noted (AppendTouchedNodes); a node that changed activity (or is new)
  // changed its neighbours' signatures, which are added with it; a node
  // merged away moved its edges onto the survivor, whose neighbours are
  // added with it. (Until the twelfth session the region was R − 1 hops;
  // one hop less cut the index thread's CPU by 11 % under a fleet's ingest
  // on the campus: docs/PERFORMANCE.md "Twelfth session".)
  std::vector<NodeId> dirty;
  auto with_neighbours = [&](NodeId id) {
    dirty.push_back(id);
    for (NodeId k : graph.Neighbours(id)) dirty.push_back(k);
  };
  for (NodeId raw : changed) {
    if (!raw.valid()) continue;
    const NodeId live = graph.Resolve(raw);
    if (live != raw) {  // merged away or unknown: its postings go
      drop(raw);
      Info(raw).signature = 0;
      if (live.valid()) with_neighbours(live);
      continue;
    }
    for (NodeId k : graph.Neighbours(live)) Union(live.value, k.value);
    const NodeInfo* info = FindInfo(live);
    const Node* n = graph.FindNode(live);
    const bool active = n && n->state == NodeState::kActive;
    if (!info || info->signature == 0 || info->indexed != active) {
      with_neighbours(live);  // new, or retired / restored
    } else if (TopologySignature(graph, live) != info->signature) {
      dirty.push_back(live);
    }
  }
  if (dirty.empty()) return Status::Ok();
  std::sort(dirty.begin(), dirty.end());
  dirty.erase(std::unique(dirty.begin(), dirty.end()), dirty.end());
  const std::vector<NodeId> region =
      NodesWithinHops(graph, dirty, std::max(options_.walks.length - 2, 0), /*include_retired=*/true);
  WalkGraph walk_graph = WalkGraph::OverMap(graph);
  Postings postings;
  for (NodeId id : region) {
    const std::uint64_t signature = TopologySignature(graph, id);
    for (NodeId k : graph.Neighbours(id)) Union(id.value, k.value);
    drop(id);
    NodeInfo& info = Info(id);
    info.signature = signature;
    const Node* n = graph.FindNode(id);
    if (!n || n->state != NodeState::kActive) continue;
    ++last_recomputed_;
    if (pace && *pace && last_recomputed_ % kPaceNodes == 0) (*pace)();
    info.indexed = true;
    ++indexed_nodes_;
    const auto node = static_cast<std::uint32_t>(id.value);
    for (std::uint64_t key : KeysOf(walk_graph, id, &info.bounds)) postings.emplace_back(key, node);
  }
  if (!postings.empty()) {
    std::sort(postings.begin(), postings.end());
    runs_.push_back(MakeRun(postings, gen, gen));
  }
  // Merge the newest two while the older is at most twice the newer: run
  // sizes then at least double towards the oldest, ≤ log2(overlay) runs.
  while (runs_.size() >= 2 && runs_[runs_.size() - 2]->size() <= 2 * runs_.back()->size()) {
    std::shared_ptr<const Run> merged = Merge({runs_[runs_.size() - 2].get(), runs_.back().get()});
    runs_.pop_back();
    runs_.back() = std::move(merged);
  }
  const auto floor = static_cast<std::size_t>(std::max(options_.compaction_min_postings, 0));
  if (overlay_postings() > std::max(floor, base_->size() / 8)) Compact();
  return Status::Ok();
}

std::size_t WalkIndex::DocumentFrequency(std::uint64_t key) const {
  std::size_t df = 0;
  if (base_) {
    const auto [lo, hi] = base_->Range(key);
    df += hi - lo;
  }
  for (const auto& r : runs_) {
    const auto [lo, hi] = r->Range(key);
    df += hi - lo;
  }
  return df;
}

std::size_t WalkIndex::Lookup(std::uint64_t key, std::vector<NodeId>* out, bool* stop_word) const {
  if (stop_word) *stop_word = false;
  if (!base_) return 0;
  // The base, then the newer runs; at most one of them holds a node's live
  // postings.
  std::array<std::pair<std::size_t, std::size_t>, 64> ranges{};
  const std::size_t runs = std::min<std::size_t>(runs_.size(), ranges.size() - 1);
  ranges[0] = base_->Range(key);
  std::size_t df = ranges[0].second - ranges[0].first;
  for (std::size_t r = 0; r < runs; ++r) {
    ranges[r + 1] = runs_[r]->Range(key);
    df += ranges[r + 1].second - ranges[r + 1].first;
  }
  if (df > static_cast<std::size_t>(options_.stop_posting_length)) {
    if (stop_word) *stop_word = true;
    return 0;
  }
  for (std::size_t r = 0; r <= runs; ++r) {
    const Run& run = r == 0 ? *base_ : *runs_[r - 1];
    for (std::size_t i = ranges[r].first; i < ranges[r].second; ++i)
      if (Live(run, run.nodes[i])) out->push_back(NodeId{run.nodes[i]});
  }
  return df;
}

double WalkIndex::Idf(std::size_t df) const {
  // idf = ln(1 + N / df)
  const double n = static_cast<double>(std::max<std::size_t>(indexed_nodes_, 1));
  return std::log(1.0 + n / static_cast<double>(std::max<std::size_t>(df, 1)));
}

std::size_t WalkIndex::overlay_postings() const {
  std::size_t n = 0;
  for (const auto& r : runs_) n += r->size();
  return n;
}

std::size_t WalkIndex::posting_count() const {
  return (base_ ? base_->size() : 0) + overlay_postings();
}

std::size_t WalkIndex::ApproxBytes() const {
  std::size_t bytes = sizeof(*this) + nodes_.ApproxBytes();
  auto run_bytes = [](const Run& r) {
    return sizeof(Run) + r.keys.capacity() * sizeof(std::uint64_t) + r.nodes.capacity() * sizeof(std::uint32_t) +
           r.directory.capacity() * sizeof(std::uint32_t);
  };
  if (base_) bytes += run_bytes(*base_);
  for (const auto& r : runs_) bytes += run_bytes(*r);
  return bytes;
}

}  // namespace oltsm::core
