#include "core/walk_index.h"

#include <algorithm>
#include <array>
#include <cmath>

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
  for (double o : offsets_deg) {
    std::uint64_t sectors = 0;
    for (int e = 0; e < walk.edges(); ++e)
      sectors = sectors * kBearingSectors + static_cast<std::uint64_t>(SectorOfBearing(bearing[static_cast<std::size_t>(e)], o));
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
  if (nodes_.size() <= k) {
    const std::size_t old = nodes_.size();
    nodes_.resize(k + 1);
    for (std::size_t i = old; i < nodes_.size(); ++i) nodes_[i].parent = static_cast<std::int64_t>(i) + 1;
  }
  return nodes_[k];
}

const WalkIndex::NodeInfo* WalkIndex::FindInfo(NodeId id) const {
  if (!id.valid() || static_cast<std::size_t>(id.value) > nodes_.size()) return nullptr;
  return &nodes_[static_cast<std::size_t>(id.value - 1)];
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
  nodes_[static_cast<std::size_t>(rb - 1)].parent = ra;
  // Path compression for both ends.
  for (std::int64_t v : {a, b}) {
    while (v != ra) {
      const std::int64_t next = nodes_[static_cast<std::size_t>(v - 1)].parent;
      nodes_[static_cast<std::size_t>(v - 1)].parent = ra;
      v = next;
    }
  }
}

ComponentId WalkIndex::ComponentOf(NodeId id) const {
  if (!FindInfo(id)) return ComponentId{};
  return ComponentId{Find(id.value)};
}

std::vector<std::uint64_t> WalkIndex::KeysOf(WalkGraph& walk_graph, NodeId id) const {
  std::vector<std::uint64_t> keys;
  const int v = walk_graph.VertexOf(id);
  if (v < 0) return keys;
  for (const WalkOptions& wo : DescriptorWalkOptions(options_)) {
    const std::vector<Walk> walks = EnumerateWalks(walk_graph, v, wo);
    const int cap = wo.length == options_.walks.length ? options_.indexed_walks_per_node : options_.short_walks_per_node;
    const std::size_t n = std::min<std::size_t>(walks.size(), static_cast<std::size_t>(cap));
    for (std::size_t w = 0; w < n; ++w) keys.push_back(WalkIndexKey(walks[w]));
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

void WalkIndex::BuildDirectory() {
  const std::size_t p = base_keys_.size();
  int bits = 1;
  while (bits < 24 && (std::size_t{1} << bits) < p / 2 + 1) ++bits;
  directory_bits_ = bits;
  directory_.assign((std::size_t{1} << bits) + 1, 0);
  std::size_t i = 0;
  for (std::size_t b = 0; b < (std::size_t{1} << bits); ++b) {
    while (i < p && (base_keys_[i] >> (64 - bits)) < b) ++i;
    directory_[b] = static_cast<std::uint32_t>(i);
  }
  directory_.back() = static_cast<std::uint32_t>(p);
}

Result<WalkIndex> WalkIndex::Build(const Graph& graph, const WalkIndexOptions& options) {
  WalkIndex index;
  OLTSM_RETURN_IF_ERROR(index.Init(options));
  if (graph.max_id().valid()) index.Info(graph.max_id());
  WalkGraph walk_graph = WalkGraph::OverMap(graph);
  std::vector<std::pair<std::uint64_t, std::uint32_t>> postings;
  for (NodeId id : graph.NodeIds()) {
    NodeInfo& info = index.Info(id);
    info.signature = TopologySignature(graph, id);
    for (NodeId k : graph.Neighbours(id)) index.Union(id.value, k.value);
    const Node* n = graph.FindNode(id);
    if (n->state != NodeState::kActive) continue;
    info.indexed = true;
    ++index.indexed_nodes_;
    for (std::uint64_t key : index.KeysOf(walk_graph, id)) {
      postings.emplace_back(key, static_cast<std::uint32_t>(id.value));
    }
  }
  std::sort(postings.begin(), postings.end());
  index.base_keys_.reserve(postings.size());
  index.base_nodes_.reserve(postings.size());
  for (const auto& [key, node] : postings) {
    index.base_keys_.push_back(key);
    index.base_nodes_.push_back(node);
  }
  index.BuildDirectory();
  return index;
}

void WalkIndex::RemoveOverlay(std::uint32_t node) {
  auto it = overlay_keys_.find(node);
  if (it == overlay_keys_.end()) return;
  for (std::uint64_t key : it->second) {
    auto list = overlay_.find(key);
    if (list == overlay_.end()) continue;
    auto& v = list->second;
    v.erase(std::remove(v.begin(), v.end(), node), v.end());
    if (v.empty()) overlay_.erase(list);
    --overlay_postings_;
  }
  overlay_keys_.erase(it);
}

void WalkIndex::Compact() {
  std::vector<std::pair<std::uint64_t, std::uint32_t>> postings;
  postings.reserve(base_keys_.size() + overlay_postings_);
  for (std::size_t i = 0; i < base_keys_.size(); ++i) {
    if (!nodes_[base_nodes_[i] - 1].stale) postings.emplace_back(base_keys_[i], base_nodes_[i]);
  }
  for (const auto& [node, keys] : overlay_keys_) {
    for (std::uint64_t key : keys) postings.emplace_back(key, node);
  }
  std::sort(postings.begin(), postings.end());
  base_keys_.clear();
  base_nodes_.clear();
  for (const auto& [key, node] : postings) {
    base_keys_.push_back(key);
    base_nodes_.push_back(node);
  }
  base_keys_.shrink_to_fit();
  base_nodes_.shrink_to_fit();
  for (NodeInfo& info : nodes_) info.stale = false;
  overlay_.clear();
  overlay_keys_.clear();
  overlay_postings_ = 0;
  BuildDirectory();
}

Status WalkIndex::Update(const Graph& graph, const std::vector<NodeId>& changed) {
  last_recomputed_ = 0;
  if (graph.max_id().valid()) Info(graph.max_id());
  auto drop = [&](NodeId id) {
    NodeInfo& info = Info(id);
    info.stale = true;
    RemoveOverlay(static_cast<std::uint32_t>(id.value));
    if (info.indexed) --indexed_nodes_;
    info.indexed = false;
  };
  std::vector<NodeId> dirty;
  for (NodeId raw : changed) {
    if (!raw.valid()) continue;
    const NodeId live = graph.Resolve(raw);
    if (live != raw) {  // merged away or unknown: its postings go
      drop(raw);
      Info(raw).signature = 0;
      if (live.valid()) dirty.push_back(live);
      continue;
    }
    for (NodeId k : graph.Neighbours(live)) Union(live.value, k.value);
    if (TopologySignature(graph, live) != Info(live).signature) dirty.push_back(live);
  }
  if (dirty.empty()) return Status::Ok();
  // Walks of R nodes reach R − 1 hops: recompute every node that close.
  const std::vector<NodeId> region =
      NodesWithinHops(graph, dirty, options_.walks.length - 1, /*include_retired=*/true);
  WalkGraph walk_graph = WalkGraph::OverMap(graph);
  for (NodeId id : region) {
    NodeInfo& info = Info(id);
    info.signature = TopologySignature(graph, id);
    for (NodeId k : graph.Neighbours(id)) Union(id.value, k.value);
    drop(id);
    const Node* n = graph.FindNode(id);
    if (!n || n->state != NodeState::kActive) continue;
    ++last_recomputed_;
    Info(id).indexed = true;
    ++indexed_nodes_;
    const auto node = static_cast<std::uint32_t>(id.value);
    std::vector<std::uint64_t> keys = KeysOf(walk_graph, id);
    for (std::uint64_t key : keys) overlay_[key].push_back(node);
    overlay_postings_ += keys.size();
    overlay_keys_[node] = std::move(keys);
  }
  if (overlay_postings_ > std::max<std::size_t>(4096, base_keys_.size() / 8)) Compact();
  return Status::Ok();
}

std::size_t WalkIndex::DocumentFrequency(std::uint64_t key) const {
  std::size_t df = 0;
  if (!base_keys_.empty()) {
    const std::size_t b = static_cast<std::size_t>(key >> (64 - directory_bits_));
    auto first = base_keys_.begin() + directory_[b];
    auto last = base_keys_.begin() + directory_[b + 1];
    auto range = std::equal_range(first, last, key);
    df += static_cast<std::size_t>(range.second - range.first);
  }
  if (auto it = overlay_.find(key); it != overlay_.end()) df += it->second.size();
  return df;
}

std::size_t WalkIndex::Lookup(std::uint64_t key, std::vector<NodeId>* out, bool* stop_word) const {
  if (stop_word) *stop_word = false;
  std::size_t lo = 0, hi = 0;
  if (!base_keys_.empty()) {
    const std::size_t b = static_cast<std::size_t>(key >> (64 - directory_bits_));
    auto first = base_keys_.begin() + directory_[b];
    auto last = base_keys_.begin() + directory_[b + 1];
    auto range = std::equal_range(first, last, key);
    lo = static_cast<std::size_t>(range.first - base_keys_.begin());
    hi = static_cast<std::size_t>(range.second - base_keys_.begin());
  }
  const auto overlay = overlay_.find(key);
  const std::size_t df = (hi - lo) + (overlay == overlay_.end() ? 0 : overlay->second.size());
  if (df > static_cast<std::size_t>(options_.stop_posting_length)) {
    if (stop_word) *stop_word = true;
    return 0;
  }
  for (std::size_t i = lo; i < hi; ++i) {
    if (!nodes_[base_nodes_[i] - 1].stale) out->push_back(NodeId{base_nodes_[i]});
  }
  if (overlay != overlay_.end()) {
    for (std::uint32_t n : overlay->second) out->push_back(NodeId{n});
  }
  return df;
}

double WalkIndex::Idf(std::size_t df) const {
  // idf = ln(1 + N / df)
  const double n = static_cast<double>(std::max<std::size_t>(indexed_nodes_, 1));
  return std::log(1.0 + n / static_cast<double>(std::max<std::size_t>(df, 1)));
}

std::size_t WalkIndex::posting_count() const {
  return base_keys_.size() + overlay_postings_;
}

std::size_t WalkIndex::ApproxBytes() const {
  std::size_t bytes = sizeof(*this);
  bytes += base_keys_.capacity() * sizeof(std::uint64_t) + base_nodes_.capacity() * sizeof(std::uint32_t);
  bytes += directory_.capacity() * sizeof(std::uint32_t);
  bytes += nodes_.capacity() * sizeof(NodeInfo);
  // Overlay: a hash node per key and per node, plus the vectors.
  bytes += overlay_.size() * 64 + overlay_keys_.size() * 64 + overlay_postings_ * 12;
  return bytes;
}

}  // namespace oltsm::core
