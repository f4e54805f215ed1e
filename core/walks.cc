#include "core/walks.h"

#include <algorithm>
#include <cmath>

namespace oltsm::core {

int BearingSector(const Eigen::Vector3d& d, double offset_deg) {
  return SectorOfBearing(CompassBearingDeg(d), offset_deg);
}

int SectorOfBearing(double bearing_deg, double offset_deg) {
  // b = (bearing + offset) mod 360; fmod only off the common range (it
  // returns its argument unchanged there).
  double b = bearing_deg + offset_deg;
  if (!(b >= 0.0 && b < 360.0)) {
    b = std::fmod(b, 360.0);
    if (b < 0) b += 360.0;
  }
  const int s = static_cast<int>(b / (360.0 / kBearingSectors));
  return std::clamp(s, 0, kBearingSectors - 1);
}

WalkGraph WalkGraph::FromQuery(const QueryGraph& query) {
  WalkGraph g;
  for (std::size_t i = 0; i < query.size(); ++i) {
    Vertex v;
    v.node = NodeId{static_cast<std::int64_t>(i) + 1};
    v.class_id = query.nodes()[i].class_id;
    v.expanded = true;
    for (int k : query.Neighbours(static_cast<int>(i))) {
      const Eigen::Vector3d d = query.Vector(static_cast<int>(i), k);
      v.steps.push_back(WalkStep{k, d, d.norm(), BearingSector(d), query.nodes()[static_cast<std::size_t>(k)].class_id.value});
    }
    g.vertices_.push_back(std::move(v));
  }
  return g;
}

WalkGraph WalkGraph::OverMap(const Graph& graph) {
  WalkGraph g;
  g.graph_ = &graph;
  return g;
}

int WalkGraph::VertexOf(NodeId id) {
  if (!graph_) {
    return (id.valid() && static_cast<std::size_t>(id.value) <= vertices_.size())
               ? static_cast<int>(id.value - 1)
               : -1;
  }
  id = graph_->Resolve(id);
  if (auto it = index_.find(id); it != index_.end()) return it->second;
  const Node* n = graph_->FindNode(id);
  if (!n || n->state != NodeState::kActive) return -1;
  const int v = static_cast<int>(vertices_.size());
  Vertex vx;
  vx.node = id;
  vx.class_id = n->class_id;
  vertices_.push_back(std::move(vx));
  index_.emplace(id, v);
  return v;
}

const std::vector<WalkStep>& WalkGraph::Steps(int v) {
  Vertex& vx = vertices_[static_cast<std::size_t>(v)];
  if (vx.expanded) return vx.steps;
  vx.expanded = true;
  // Neighbours with their vectors in one pass over the edge list, then in id
  // order (the enumeration is deterministic in it).
  std::vector<std::pair<NodeId, Eigen::Vector3d>> nbrs;
  nbrs.reserve(graph_->Degree(vx.node));
  graph_->ForEachNeighbour(vx.node, [&](NodeId k, const Eigen::Vector3d& d) { nbrs.emplace_back(k, d); });
  std::sort(nbrs.begin(), nbrs.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<WalkStep> steps;
  steps.reserve(nbrs.size());
  for (const auto& [k, d] : nbrs) {
    const int to = VertexOf(k);  // may grow vertices_ (a deque: vx stays valid)
    if (to < 0) continue;
    steps.push_back(WalkStep{to, d, d.norm(), BearingSector(d), ClassOf(to).value});
  }
  vx.steps = std::move(steps);
  return vx.steps;
}

CodeTrie CodeTrie::Build(const std::vector<std::uint64_t>& codes, int length, std::uint64_t radix) {
  CodeTrie trie;
  trie.length_ = length;
  trie.radix_ = radix;
  if (length < 1 || radix < 2) return trie;
  std::vector<std::uint64_t> sorted = codes;
  std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  // Children as lists while building, flattened after.
  std::vector<std::vector<std::pair<std::uint64_t, std::uint32_t>>> children(1);
  std::vector<std::uint64_t> min_hash(1, ~std::uint64_t{0});  // per trie node
  std::vector<std::uint64_t> digits(static_cast<std::size_t>(length));
  for (std::uint64_t code : sorted) {
    // S = Σ d_i · B^(L−1−i): the digits, most significant first.
    std::uint64_t rest = code;
    for (int i = length - 1; i >= 0; --i) {
      digits[static_cast<std::size_t>(i)] = rest % radix;
      rest /= radix;
    }
    if (rest != 0) continue;  // more digits than `length`: not a code of it
    const std::uint64_t hash = MixHash(code ^ MixHash(static_cast<std::uint64_t>(length)));
    std::uint32_t at = 0;
    min_hash[0] = std::min(min_hash[0], hash);
    for (std::uint64_t d : digits) {
      auto& list = children[at];
      auto it = std::find_if(list.begin(), list.end(), [&](const auto& e) { return e.first == d; });
      if (it == list.end()) {
        const auto child = static_cast<std::uint32_t>(children.size());
        list.emplace_back(d, child);
        children.emplace_back();
        min_hash.push_back(~std::uint64_t{0});
        at = child;
      } else {
        at = it->second;
      }
      min_hash[at] = std::min(min_hash[at], hash);
    }
  }
  trie.nodes_.resize(children.size());
  for (std::size_t n = 0; n < children.size(); ++n) {
    trie.nodes_[n].first = static_cast<std::uint32_t>(trie.edges_.size());
    trie.nodes_[n].count = static_cast<std::uint32_t>(children[n].size());
    trie.nodes_[n].min_hash = min_hash[n];
    for (const auto& [d, child] : children[n]) trie.edges_.push_back(TrieEdge{d, child});
  }
  return trie;
}

// Shared by EnumerateWalks and EnumerateMatchingWalks: `codes` (null = all)
// filters the class codes followed; the bottom-k of cap are kept.
// The kept walks written out, in bottom-k order, as Walks or as WalkRefs.
struct WalkOutput {
  static void Write(const WalkGraph::Candidate& c, const WalkGraph::Payload& p, int root, int R, Walk& walk) {
    walk.length = R;
    walk.code = ClassCode{R, p.code};
    walk.code_hash = c.code_hash;
    walk.sector_hash = c.sector_hash;
    walk.sectors = p.sectors;
    walk.vertices[0] = root;
    for (int e = 0; e + 1 < R; ++e) {
      const WalkStep* s = p.steps[static_cast<std::size_t>(e)];
      walk.vertices[static_cast<std::size_t>(e + 1)] = s->to;
      walk.vectors[static_cast<std::size_t>(e)] = s->d;
    }
  }
  static void Write(const WalkGraph::Candidate& c, const WalkGraph::Payload& p, int, int R, WalkRef& walk) {
    walk.length = R;
    walk.code = p.code;
    walk.code_hash = c.code_hash;
    walk.sectors = p.sectors;
    for (int e = 0; e + 1 < R; ++e) walk.steps[static_cast<std::size_t>(e)] = p.steps[static_cast<std::size_t>(e)];
  }
};

class WalkEnumerator {
 public:
  template <typename Out>
  static std::vector<Out> Run(WalkGraph& graph, int root, const WalkOptions& options, const CodeTrie* codes,
                              std::uint64_t max_code_hash = ~std::uint64_t{0});
};

template <typename Out>
std::vector<Out> WalkEnumerator::Run(WalkGraph& graph, int root, const WalkOptions& options,
                                     const CodeTrie* codes, std::uint64_t max_code_hash) {
  using Candidate = WalkGraph::Candidate;
  std::vector<Out> out;
  const int R = options.length;
  if (root < 0 || static_cast<std::size_t>(root) >= graph.size() || R < 2 || R > kMaxWalkLength ||
      options.cap <= 0 || !CheckClassCodeBound(options.radix, R).ok()) {
    return out;
  }
  if (codes && (codes->empty() || codes->length() != R)) return out;
  // Depth-first over simple paths of R nodes; each level keeps the Horner
  // prefix of S^C, S ← S·B + (c + 1), the packed sectors (3 bits per edge)
  // and the range of steps still to try. With a code filter, each level also
  // keeps its trie node: a step is followed only when some code continues
  // the prefix with the step's class (−1: none does).
  std::array<int, kMaxWalkLength> trie{};
  // Bottom-k by (code_hash, sector_hash, enumeration order) in a bounded
  // max-heap: a walk is kept only while it beats the largest kept, so the
  // many walks past the cap cost a hash and a compare each, no copy.
  auto less = [](const Candidate& a, const Candidate& b) {
    if (a.code_hash != b.code_hash) return a.code_hash < b.code_hash;
    if (a.sector_hash != b.sector_hash) return a.sector_hash < b.sector_hash;
    return a.order < b.order;
  };
  const std::size_t limit = static_cast<std::size_t>(options.cap);
  std::vector<Candidate>& heap = graph.heap_;
  std::vector<WalkGraph::Payload>& slots = graph.slots_;
  heap.clear();
  slots.clear();
  // With a trie of the same radix, a complete walk's trie node is the leaf of
  // its code, and its MinHash is the walk's sampling hash: no rehash.
  const bool leaf_hash = codes && codes->radix() == options.radix;
  const std::uint64_t length_hash = MixHash(static_cast<std::uint64_t>(R));
  std::uint32_t order = 0;

  struct Level {
    const WalkStep* next;
    const WalkStep* end;
  };
  std::array<Level, kMaxWalkLength> level{};
  std::array<int, kMaxWalkLength> vertex{};
  std::array<std::uint64_t, kMaxWalkLength> code{};
  std::array<std::uint64_t, kMaxWalkLength> sectors{};
  std::array<const WalkStep*, kMaxWalkLength - 1> path{};
  vertex[0] = root;
  code[0] = ExtendClassCode(0, graph.ClassOf(root), options.radix);
  if (codes) {
    trie[0] = codes->Child(0, code[0]);
    if (trie[0] < 0) return out;
  }
  {
    const std::vector<WalkStep>& steps = graph.Steps(root);
    level[0] = Level{steps.data(), steps.data() + steps.size()};
  }
  int depth = 0;  // index of the last vertex of the path
  while (depth >= 0) {
    const auto d = static_cast<std::size_t>(depth);
    Level& at = level[d];
    if (at.next == at.end) {
      --depth;
      continue;
    }
    const WalkStep* s = at.next++;
    bool visited = false;
    for (std::size_t k = 0; k <= d; ++k) visited = visited || vertex[k] == s->to;
    if (visited) continue;
    const auto digit = static_cast<std::uint64_t>(s->to_class + 1);
    int t = 0;
    if (codes) {
      t = codes->Child(trie[d], digit);
      if (t < 0) continue;
      // No code below t hashes small enough to pass the bound, or to enter
      // the full heap.
      const std::uint64_t bound =
          heap.size() >= limit ? std::min(heap.front().code_hash, max_code_hash) : max_code_hash;
      if (codes->MinHash(t) > bound) continue;
    }
    const std::uint64_t c = code[d] * options.radix + digit;
    path[d] = s;
    const std::uint64_t sec = sectors[d] * kBearingSectors + static_cast<std::uint64_t>(s->sector);
    if (depth + 2 == R) {  // a complete walk; leaves are never expanded
      Candidate cand;
      cand.code_hash = leaf_hash ? codes->MinHash(t) : MixHash(c ^ length_hash);
      cand.order = order++;
      if (cand.code_hash > max_code_hash) continue;
      if (heap.size() >= limit && cand.code_hash > heap.front().code_hash) continue;
      cand.sector_hash = MixHash(sec ^ (std::uint64_t{0x5ec} << 40));
      if (heap.size() < limit) {
        cand.slot = static_cast<std::uint32_t>(slots.size());
        slots.push_back(WalkGraph::Payload{c, static_cast<std::uint32_t>(sec), path});
        heap.push_back(cand);
        std::push_heap(heap.begin(), heap.end(), less);
      } else if (less(cand, heap.front())) {
        std::pop_heap(heap.begin(), heap.end(), less);
        cand.slot = heap.back().slot;  // the evicted walk's payload is overwritten
        slots[cand.slot] = WalkGraph::Payload{c, static_cast<std::uint32_t>(sec), path};
        heap.back() = cand;
        std::push_heap(heap.begin(), heap.end(), less);
      }
      continue;
    }
    trie[d + 1] = t;
    vertex[d + 1] = s->to;
    code[d + 1] = c;
    sectors[d + 1] = sec;
    const std::vector<WalkStep>& steps = graph.Steps(s->to);  // stable: vertices live in a deque
    level[d + 1] = Level{steps.data(), steps.data() + steps.size()};
    ++depth;
  }
  std::sort_heap(heap.begin(), heap.end(), less);
  out.resize(heap.size());
  for (std::size_t w = 0; w < heap.size(); ++w) WalkOutput::Write(heap[w], slots[heap[w].slot], root, R, out[w]);
  return out;
}

std::vector<Walk> EnumerateWalks(WalkGraph& graph, int root, const WalkOptions& options) {
  return WalkEnumerator::Run<Walk>(graph, root, options, nullptr);
}

std::vector<Walk> EnumerateMatchingWalks(WalkGraph& graph, int root, const WalkOptions& options,
                                         const std::vector<std::uint64_t>& codes) {
  const CodeTrie trie = CodeTrie::Build(codes, options.length, options.radix);
  return WalkEnumerator::Run<Walk>(graph, root, options, &trie);
}

std::vector<Walk> EnumerateMatchingWalks(WalkGraph& graph, int root, const WalkOptions& options,
                                         const CodeTrie& codes) {
  return WalkEnumerator::Run<Walk>(graph, root, options, &codes);
}

std::vector<WalkRef> EnumerateMatchingWalkRefs(WalkGraph& graph, int root, const WalkOptions& options,
                                               const CodeTrie& codes, std::uint64_t max_code_hash) {
  return WalkEnumerator::Run<WalkRef>(graph, root, options, &codes, max_code_hash);
}

}  // namespace oltsm::core
