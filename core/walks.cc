#include "core/walks.h"

#include <algorithm>
#include <cmath>

namespace oltsm::core {

int BearingSector(const Eigen::Vector3d& d, double offset_deg) {
  return SectorOfBearing(CompassBearingDeg(d), offset_deg);
}

int SectorOfBearing(double bearing_deg, double offset_deg) {
  double b = std::fmod(bearing_deg + offset_deg, 360.0);
  if (b < 0) b += 360.0;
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
      v.steps.push_back(WalkStep{k, d, BearingSector(d)});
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
    steps.push_back(WalkStep{to, d, BearingSector(d)});
  }
  vx.steps = std::move(steps);
  return vx.steps;
}

namespace {

struct Candidate {
  std::uint64_t code_hash;
  std::uint64_t sector_hash;
  std::uint32_t sectors;
  std::uint32_t order;
  std::uint64_t code;
  std::array<int, kMaxWalkLength> v;
  std::array<std::uint16_t, kMaxWalkLength - 1> step;
};

std::uint64_t CodeHash(int length, std::uint64_t code) {
  return MixHash(code ^ MixHash(static_cast<std::uint64_t>(length)));
}

}  // namespace

namespace {

// Shared by EnumerateWalks and EnumerateMatchingWalks: `codes` (sorted, or
// null = all) filters the class codes followed, `capped` keeps the bottom-k.
std::vector<Walk> Enumerate(WalkGraph& graph, int root, const WalkOptions& options,
                            const std::vector<std::uint64_t>* codes, bool capped) {
  std::vector<Walk> out;
  const int R = options.length;
  if (root < 0 || static_cast<std::size_t>(root) >= graph.size() || R < 2 || R > kMaxWalkLength ||
      options.cap <= 0 || !CheckClassCodeBound(options.radix, R).ok()) {
    return out;
  }
  // Depth-first over simple paths of R nodes; each level keeps the Horner
  // prefix of S^C and the packed sectors (3 bits per edge). With a code
  // filter, a prefix P of k digits is followed only when some code S lies in
  // [P·B^(R−k), (P+1)·B^(R−k)), i.e. S's first k digits are P.
  std::array<std::uint64_t, kMaxWalkLength + 1> power{};
  power[0] = 1;
  for (int k = 1; k <= R; ++k) power[static_cast<std::size_t>(k)] = power[static_cast<std::size_t>(k - 1)] * options.radix;
  auto feasible = [&](std::uint64_t prefix, int nodes) {
    if (!codes) return true;
    const std::uint64_t scale = power[static_cast<std::size_t>(R - nodes)];
    auto it = std::lower_bound(codes->begin(), codes->end(), prefix * scale);
    return it != codes->end() && *it < (prefix + 1) * scale;
  };
  if (codes && codes->empty()) return out;
  std::vector<Candidate> all;
  all.reserve(static_cast<std::size_t>(options.cap) * 4);
  Candidate cur{};
  cur.v[0] = root;
  std::array<std::uint64_t, kMaxWalkLength> code{};
  std::array<std::uint64_t, kMaxWalkLength> sectors{};
  code[0] = ExtendClassCode(0, graph.ClassOf(root), options.radix);
  if (!feasible(code[0], 1)) return out;
  std::array<std::size_t, kMaxWalkLength> next{};
  int depth = 0;  // index of the last vertex in cur.v
  std::uint32_t order = 0;
  while (depth >= 0) {
    const auto d = static_cast<std::size_t>(depth);
    if (depth == R - 1) {  // a complete walk; leaves are never expanded
      cur.code = code[d];
      cur.code_hash = CodeHash(R, cur.code);
      cur.sector_hash = MixHash(sectors[d] ^ (std::uint64_t{0x5ec} << 40));
      cur.sectors = static_cast<std::uint32_t>(sectors[d]);
      cur.order = order++;
      all.push_back(cur);
      --depth;
      continue;
    }
    const std::vector<WalkStep>& steps = graph.Steps(cur.v[d]);
    if (next[d] >= steps.size()) {
      --depth;
      continue;
    }
    const std::size_t si = next[d]++;
    const WalkStep& s = steps[si];
    bool visited = false;
    for (std::size_t k = 0; k <= d; ++k) visited = visited || cur.v[k] == s.to;
    if (visited) continue;
    code[d + 1] = ExtendClassCode(code[d], graph.ClassOf(s.to), options.radix);
    if (!feasible(code[d + 1], depth + 2)) continue;
    cur.step[d] = static_cast<std::uint16_t>(si);
    cur.v[d + 1] = s.to;
    sectors[d + 1] = sectors[d] * kBearingSectors + static_cast<std::uint64_t>(s.sector);
    ++depth;
    next[d + 1] = 0;
  }
  auto less = [](const Candidate& a, const Candidate& b) {
    if (a.code_hash != b.code_hash) return a.code_hash < b.code_hash;
    if (a.sector_hash != b.sector_hash) return a.sector_hash < b.sector_hash;
    return a.order < b.order;
  };
  // Matching walks keep a wider bottom-k (4 × cap): a place of one class
  // repeated (a corridor of doors) must not make a node's list unbounded.
  const std::size_t limit = static_cast<std::size_t>(options.cap) * (capped ? 1 : 4);
  const std::size_t keep = std::min<std::size_t>(all.size(), limit);
  std::partial_sort(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(keep), all.end(), less);
  out.reserve(keep);
  for (std::size_t w = 0; w < keep; ++w) {
    const Candidate& c = all[w];
    Walk walk;
    walk.length = R;
    walk.code = ClassCode{R, c.code};
    walk.code_hash = c.code_hash;
    walk.sector_hash = c.sector_hash;
    walk.sectors = c.sectors;
    for (int k = 0; k < R; ++k) walk.vertices[static_cast<std::size_t>(k)] = c.v[static_cast<std::size_t>(k)];
    for (int e = 0; e + 1 < R; ++e) {
      const auto& steps = graph.Steps(c.v[static_cast<std::size_t>(e)]);
      walk.vectors[static_cast<std::size_t>(e)] = steps[c.step[static_cast<std::size_t>(e)]].d;
    }
    out.push_back(walk);
  }
  return out;
}

}  // namespace

std::vector<Walk> EnumerateWalks(WalkGraph& graph, int root, const WalkOptions& options) {
  return Enumerate(graph, root, options, nullptr, /*capped=*/true);
}

std::vector<Walk> EnumerateMatchingWalks(WalkGraph& graph, int root, const WalkOptions& options,
                                         const std::vector<std::uint64_t>& codes) {
  return Enumerate(graph, root, options, &codes, /*capped=*/false);
}

}  // namespace oltsm::core
