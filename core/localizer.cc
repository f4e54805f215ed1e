#include "core/localizer.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <deque>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <tuple>
#include <unordered_map>

namespace oltsm::core {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

double WrapDeg(double deg) {
  deg = std::fmod(deg, 360.0);
  if (deg <= -180.0) deg += 360.0;
  if (deg > 180.0) deg -= 360.0;
  return deg;
}

struct CandidatePair {
  int query_index = 0;
  NodeId node;
  double votes = 0;
  NodeSimilarity similarity;
};

// The usable nodes of a region by class: active, live, not excluded.
struct RegionNode {
  NodeId node;
  Eigen::Vector3d p;
  const std::string* colour;
};
using RegionIndex = std::unordered_map<std::int64_t, std::vector<RegionNode>>;

// A candidate region: the local layout around its seed (seed at the
// origin), its usable nodes by class, and every node's position as a plain
// list (the contradiction test scans them all).
struct Region {
  Positions layout;
  RegionIndex index;
  std::vector<Eigen::Vector3d> points;
};

// One verified place.
struct Place {
  VerificationResult fit;
  std::vector<Correspondence> corrs;
  std::shared_ptr<const Region> region;
  NodeId seed;
  ComponentId component;
  NodeId anchor;
  Eigen::Vector3d robot = Eigen::Vector3d::Zero();  // in the region frame
  double score = 0;
  std::vector<NodeId> inlier_nodes;
  int contradictions = 0;
  bool contradicted = false;  // dropped as the answer, kept as a rival (ambiguity)
};

Eigen::Vector3d RotateZ(double yaw, const Eigen::Vector3d& v) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return Eigen::Vector3d(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
}

}  // namespace

// eq. 6 for (query node, map node) pairs of one query: the query's walks
// once; per pair, the map node's walks whose codes the query node's walks
// have (a trie per query node: a node of a repeated class walks only what
// this query node can match, not what any query node of its class can), so
// no map walks are kept between pairs — a pair is scored once (the
// localizer keeps its score) and a map node is rarely paired with two query
// nodes. With lanes (core/lanes.h), ScoreAll spreads the pairs of a batch
// over them, each lane walking its own lazy WalkGraph of the map; a pair's
// score is a function of the query, the graph and the pair alone, so the
// answer does not depend on the lanes. (Until the twelfth session the walks
// were per map node, over the codes of every query node of its class: 7 %
// more CPU on the load client's campus windows; scores differ only where
// that union overflowed the cap at the node's descriptor bound, which cut
// walks of the pair's own codes — docs/PERFORMANCE.md "Twelfth session".)
class PairScorer {
 public:
  // A map node's walks per length (those sharing a code with one query
  // node's walks) and its descriptor bound per length.
  struct MapNodeWalks {
    std::vector<std::vector<WalkRef>> walks;
    std::vector<std::uint64_t> bounds;
  };
  // `index`: the map nodes' descriptor bounds.
  PairScorer(const Graph& graph, const WalkIndex& index, const QueryGraph& query, std::vector<WalkOptions> lengths,
             const SimilarityOptions& options, Lanes* lanes = nullptr)
      : graph_(graph),
        index_(index),
        lengths_(std::move(lengths)),
        options_(options),
        lanes_(lanes && lanes->count() > 1 ? lanes : nullptr),
        query_graph_(WalkGraph::FromQuery(query)),
        map_graph_(WalkGraph::OverMap(graph)) {
    // Each query node's walks, one node per task on the lanes; each lane
    // enumerates on its own copy of the query's WalkGraph (an enumeration
    // reuses buffers its graph holds; a query's vertices are all expanded
    // up front, so the copies are equal and only read otherwise).
    const std::size_t qn = query.size();
    walks_.resize(qn);
    std::vector<WalkGraph> lane_queries(lanes_ && qn > 1 ? static_cast<std::size_t>(lanes_->count() - 1) : 0,
                                        query_graph_);
    auto walk_node = [&](int lane, std::size_t i) {
      WalkGraph& g = lane == 0 ? query_graph_ : lane_queries[static_cast<std::size_t>(lane - 1)];
      for (std::size_t l = 0; l < lengths_.size(); ++l)
        walks_[i].push_back(EnumerateWalks(g, static_cast<int>(i), lengths_[l]));
    };
    if (!lane_queries.empty()) {
      lanes_->Run(qn, walk_node);
    } else {
      for (std::size_t i = 0; i < qn; ++i) walk_node(0, i);
    }
    // Node i's codes per length, as a trie: a map node paired with i walks
    // only the paths i's walks could match.
    tries_.resize(qn);
    classes_.resize(qn);
    std::vector<std::uint64_t> codes;
    for (std::size_t i = 0; i < qn; ++i) {
      classes_[i] = query.nodes()[i].class_id;
      for (std::size_t l = 0; l < lengths_.size(); ++l) {
        codes.clear();
        for (const Walk& w : walks_[i][l]) codes.push_back(w.code.value);
        tries_[i].push_back(CodeTrie::Build(codes, lengths_[l].length, lengths_[l].radix));
      }
    }
  }
  // walks[l]: node i's walks of the l-th length (bottom-k order).
  const std::vector<std::vector<Walk>>& QueryWalks(int i) const { return walks_[static_cast<std::size_t>(i)]; }

  NodeSimilarity Score(int i, NodeId node) { return Combine(i, MapWalks(map_graph_, node, i)); }

  // The scores of `pairs` (query index, map node), in their order: on the
  // lanes when there are more than one and the batch has two pairs, else as
  // Score one by one. Each pair is one task: the map node's walks matching
  // the query node's codes, then eq. 6.
  std::vector<NodeSimilarity> ScoreAll(const std::vector<std::pair<int, NodeId>>& pairs) {
    std::vector<NodeSimilarity> out(pairs.size());
    if (!lanes_ || pairs.size() < 2) {
      for (std::size_t k = 0; k < pairs.size(); ++k) out[k] = Score(pairs[k].first, pairs[k].second);
      return out;
    }
    while (lane_graphs_.size() + 1 < static_cast<std::size_t>(lanes_->count()))
      lane_graphs_.push_back(WalkGraph::OverMap(graph_));
    lanes_->Run(pairs.size(), [&](int lane, std::size_t k) {
      WalkGraph& g = lane == 0 ? map_graph_ : lane_graphs_[static_cast<std::size_t>(lane - 1)];
      out[k] = Combine(pairs[k].first, MapWalks(g, pairs[k].second, pairs[k].first));
    });
    return out;
  }

 private:
  // Only the map walks whose class code one of query node i's walks has (a
  // candidate shares its query node's class; another class has none).
  MapNodeWalks MapWalks(WalkGraph& g, NodeId node, int i) const {
    MapNodeWalks all;
    all.walks.resize(lengths_.size());
    all.bounds.assign(lengths_.size(), ~std::uint64_t{0});
    const int v = g.VertexOf(node);
    if (v >= 0 && g.ClassOf(v) == classes_[static_cast<std::size_t>(i)]) {
      for (std::size_t l = 0; l < lengths_.size(); ++l) {
        all.bounds[l] = index_.DescriptorBound(g.NodeOf(v), l);
        all.walks[l] = EnumerateMatchingWalkRefs(g, v, lengths_[l], tries_[static_cast<std::size_t>(i)][l], all.bounds[l]);
      }
    }
    return all;
  }

  // The node score averages eq. 6 over the walk lengths, so the many long
  // walks do not drown the robust short ones.
  NodeSimilarity Combine(int i, const MapNodeWalks& map_walks) const {
    const auto& qw = walks_[static_cast<std::size_t>(i)];
    NodeSimilarity out;
    int lengths_used = 0;
    for (std::size_t l = 0; l < qw.size(); ++l) {
      if (qw[l].empty()) continue;
      const NodeSimilarity s = ScoreNode(qw[l], map_walks.walks[l], options_, map_walks.bounds[l]);
      out.score += s.score;
      out.s_theta += s.s_theta * s.matched_walks;
      out.matched_walks += s.matched_walks;
      ++lengths_used;
    }
    if (lengths_used > 0) out.score /= lengths_used;
    if (out.matched_walks > 0) out.s_theta /= out.matched_walks;
    return out;
  }

  const Graph& graph_;
  const WalkIndex& index_;
  std::vector<WalkOptions> lengths_;
  SimilarityOptions options_;
  Lanes* lanes_;
  WalkGraph query_graph_;
  WalkGraph map_graph_;                // lane 0's
  std::deque<WalkGraph> lane_graphs_;  // lanes 1.., built on first use
  std::vector<std::vector<std::vector<Walk>>> walks_;
  // Per query node, per length: its walks' class codes as a trie; its class.
  std::vector<std::vector<CodeTrie>> tries_;
  std::vector<ClassId> classes_;
};

const char* LocalizationStatusName(LocalizationStatus status) {
  switch (status) {
    case LocalizationStatus::kLocalized:
      return "localized";
    case LocalizationStatus::kAmbiguous:
      return "ambiguous";
    case LocalizationStatus::kNotLocalized:
      return "not_localized";
  }
  return "not_localized";
}

Localizer::Localizer(const Graph& graph, const WalkIndex& index, const Positions* layout,
                     LocalizerOptions options)
    : graph_(graph), index_(index), layout_(layout), options_(options) {}

Localizer::Localizer(const Graph& graph, const WalkIndex& index, const ComponentFrames* frames,
                     LocalizerOptions options)
    : graph_(graph),
      index_(index),
      layout_(frames ? &frames->positions : nullptr),
      layout_component_(frames ? &frames->component : nullptr),
      options_(options) {}

ParameterList Localizer::Parameters() const {
  auto num = [](double v) { return std::to_string(v); };
  const WalkIndexOptions& io = index_.options();
  return {
      {"walk_length", std::to_string(io.walks.length)},
      {"walk_cap", std::to_string(io.walks.cap)},
      {"class_radix", std::to_string(io.walks.radix)},
      {"bearing_sectors", std::to_string(kBearingSectors)},
      {"indexed_walks_per_node", std::to_string(io.indexed_walks_per_node)},
      {"stop_posting_length", std::to_string(io.stop_posting_length)},
      {"short_walk_length", std::to_string(io.short_length)},
      {"short_walks_per_node", std::to_string(io.short_walks_per_node)},
      {"probe_walks_per_node", std::to_string(options_.probe_walks_per_node)},
      {"postings_per_query_node", std::to_string(options_.postings_per_query_node)},
      {"elsewhere_seeds", std::to_string(options_.elsewhere_seeds)},
      {"probe_step_deg", num(options_.probe_step_deg)},
      {"candidates_per_query_node", std::to_string(options_.candidates_per_query_node)},
      {"max_places", std::to_string(options_.max_places)},
      {"region_hops", std::to_string(options_.region_hops)},
      {"sigma0_m", num(options_.similarity.sigma0_m)},
      {"sigma_per_m", num(options_.similarity.sigma_per_m)},
      {"min_similarity", num(options_.min_similarity)},
      {"tol0_m", num(options_.verification.tol0_m)},
      {"tol_per_m", num(options_.verification.tol_per_m)},
      {"yaw_step_deg", num(options_.verification.yaw_step_deg)},
      {"min_inliers", std::to_string(options_.verification.min_inliers)},
      {"exact_clique_max", std::to_string(options_.verification.exact_clique_max)},
      {"min_score", num(options_.min_score)},
      {"ambiguity_ratio", num(options_.ambiguity_ratio)},
      {"places_per_region", std::to_string(options_.places_per_region)},
  };
}

Result<LocalizationResult> Localizer::MatchAgainstMap(const QueryGraph& stg,
                                                      const std::unordered_set<NodeId>& excluded,
                                                      LocalizeOptions options) const {
  options.excluded.insert(options.excluded.end(), excluded.begin(), excluded.end());
  return Localize(stg, options);
}

Result<LocalizationResult> MatchAgainstMap(const Graph& graph, const WalkIndex& index,
                                           const QueryGraph& stg,
                                           const std::unordered_set<NodeId>& excluded,
                                           const LocalizeOptions& options,
                                           const LocalizerOptions& localizer_options) {
  return Localizer(graph, index, static_cast<const Positions*>(nullptr), localizer_options)
      .MatchAgainstMap(stg, excluded, options);
}

namespace {

SimilarityOptions ScorerOptions(const SimilarityOptions& base, const LocalizeOptions& options) {
  SimilarityOptions sopt = base;
  sopt.yaw_window_deg = options.heading_known ? std::clamp(options.yaw_window_deg, 0.0, 179.0) : 180.0;
  return sopt;
}

}  // namespace

Result<std::vector<RankedCandidate>> Localizer::RankCandidates(const QueryGraph& query,
                                                               const LocalizeOptions& options,
                                                               LocalizationResult* counters) const {
  for (std::size_t i = 0; i < query.size(); ++i) {
    if (!query.nodes()[i].class_id.valid() || !query.nodes()[i].position.allFinite()) {
      return InvalidArgument("query node is invalid", "/nodes/" + std::to_string(i));
    }
  }
  PairScorer scorer(graph_, index_, query, DescriptorWalkOptions(index_.options()),
                    ScorerOptions(options_.similarity, options), lanes_);
  return Rank(query, options, counters, scorer);
}

Result<std::vector<RankedCandidate>> Localizer::Rank(const QueryGraph& query,
                                                     const LocalizeOptions& options,
                                                     LocalizationResult* counters,
                                                     PairScorer& scorer) const {
  LocalizationResult local;
  LocalizationResult& result = counters ? *counters : local;
  std::vector<RankedCandidate> scored;
  const int qn = static_cast<int>(query.size());
  for (int i = 0; i < qn; ++i) {
    if (!query.nodes()[static_cast<std::size_t>(i)].class_id.valid() ||
        !query.nodes()[static_cast<std::size_t>(i)].position.allFinite()) {
      return InvalidArgument("query node is invalid", "/nodes/" + std::to_string(i));
    }
  }
  const double window = options.heading_known ? std::clamp(options.yaw_window_deg, 0.0, 179.0) : 180.0;
  if (qn < options_.verification.min_inliers) return scored;

  const std::unordered_set<NodeId> excluded(options.excluded.begin(), options.excluded.end());

  // 1. Walks of the query (Algorithm 2): the long walks, then the short
  //    ones, each list in bottom-k order (held by the scorer); the first
  //    probe_walks_per_node of each length probe the index.
  std::vector<std::vector<Walk>> probe_walks(static_cast<std::size_t>(qn));
  for (int i = 0; i < qn; ++i) {
    for (const std::vector<Walk>& walks : scorer.QueryWalks(i)) {
      const std::size_t probe = std::min<std::size_t>(walks.size(), static_cast<std::size_t>(options_.probe_walks_per_node));
      probe_walks[static_cast<std::size_t>(i)].insert(probe_walks[static_cast<std::size_t>(i)].end(), walks.begin(), walks.begin() + static_cast<std::ptrdiff_t>(probe));
    }
  }

  // 2. Candidates: probe the index with each walk's keys under the yaw
  //    offsets allowed (multi-probe at sector borders); IDF-weighted votes.
  std::vector<double> offsets;
  const double step = std::max(options_.probe_step_deg, 1.0);
  if (window >= 180.0) {
    for (double o = 0; o < 360.0 - 1e-9; o += step) offsets.push_back(o);
  } else {
    offsets.push_back(0.0);
    for (double o = step; o <= window + 1e-9; o += step) {
      offsets.push_back(o);
      offsets.push_back(-o);
    }
    std::sort(offsets.begin(), offsets.end());  // ascending: WalkIndexKeys skips repeats
  }
  std::vector<CandidatePair> candidates;
  std::vector<NodeId> hits;
  std::vector<std::uint64_t> keys;
  for (int i = 0; i < qn; ++i) {
    const QueryNode& qnode = query.nodes()[static_cast<std::size_t>(i)];
    std::unordered_map<NodeId, double> votes;
    const auto& walks = probe_walks[static_cast<std::size_t>(i)];
    // The node's probes: each walk's distinct keys under the offsets, with
    // their multiplicity over the node's walks.
    std::vector<std::uint64_t> node_keys;
    for (std::size_t w = 0; w < walks.size(); ++w) {
      keys.clear();
      WalkIndexKeys(walks[w], offsets, &keys);
      std::sort(keys.begin(), keys.end());
      keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
      node_keys.insert(node_keys.end(), keys.begin(), keys.end());
    }
    std::sort(node_keys.begin(), node_keys.end());
    // (df, key, multiplicity): rarest keys first — they carry the largest
    // IDF — and reading stops at the node's postings budget, so a query
    // reads a bounded number of postings however large the map grows.
    std::vector<std::tuple<std::size_t, std::uint64_t, int>> probes;
    for (std::size_t k = 0; k < node_keys.size();) {
      std::size_t e = k;
      while (e < node_keys.size() && node_keys[e] == node_keys[k]) ++e;
      const std::size_t df = index_.DocumentFrequency(node_keys[k]);
      if (df > 0 && df <= static_cast<std::size_t>(index_.options().stop_posting_length)) {
        probes.emplace_back(df, node_keys[k], static_cast<int>(e - k));
      }
      k = e;
    }
    std::sort(probes.begin(), probes.end());
    std::size_t budget = static_cast<std::size_t>(std::max(options_.postings_per_query_node, 0));
    for (const auto& [df, key, multiplicity] : probes) {
      if (df > budget) break;
      hits.clear();
      const std::size_t read = index_.Lookup(key, &hits);
      budget -= read;
      result.postings_read += static_cast<std::int64_t>(read);
      if (hits.empty()) continue;
      const double idf = index_.Idf(read) * multiplicity;
      for (NodeId m : hits) votes[m] += idf;
    }
    std::vector<std::pair<double, NodeId>> ranked;
    for (const auto& [m, v] : votes) {
      if (excluded.count(m)) continue;
      const Node* node = graph_.FindNode(m);
      if (!node || graph_.Resolve(m) != m || node->state != NodeState::kActive) continue;
      if (node->class_id != qnode.class_id || !ColoursCompatible(node->colour, qnode.colour)) continue;
      ranked.emplace_back(-v, m);
    }
    std::sort(ranked.begin(), ranked.end());
    // Top-C, extended over near-ties (a repeated place must not lose its
    // twins to an id tie-break), at most 4·C.
    std::size_t keep = std::min<std::size_t>(ranked.size(), static_cast<std::size_t>(options_.candidates_per_query_node));
    if (keep > 0) {
      const double floor_votes = 0.9 * -ranked[keep - 1].first;
      const std::size_t limit = std::min<std::size_t>(ranked.size(), 4 * static_cast<std::size_t>(options_.candidates_per_query_node));
      while (keep < limit && -ranked[keep].first >= floor_votes) ++keep;
    }
    for (std::size_t k = 0; k < keep; ++k) {
      candidates.push_back(CandidatePair{i, ranked[k].second, -ranked[k].first, {}});
    }
  }

  // 3. Scoring (eq. 6), map walks read from the snapshot.
  std::vector<std::pair<int, NodeId>> pairs;
  pairs.reserve(candidates.size());
  for (const CandidatePair& c : candidates) pairs.emplace_back(c.query_index, c.node);
  const std::vector<NodeSimilarity> sims = scorer.ScoreAll(pairs);
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const CandidatePair& c = candidates[k];
    scored.push_back(RankedCandidate{c.query_index, c.node, c.votes, sims[k]});
  }
  std::sort(scored.begin(), scored.end(), [](const RankedCandidate& a, const RankedCandidate& b) {
    if (a.similarity.score != b.similarity.score) return a.similarity.score > b.similarity.score;
    if (a.query_index != b.query_index) return a.query_index < b.query_index;
    return a.node < b.node;
  });
  return scored;
}

Result<LocalizationResult> Localizer::Localize(const QueryGraph& query,
                                               const LocalizeOptions& options) const {
  LocalizationResult result;
  for (std::size_t i = 0; i < query.size(); ++i) {
    if (!query.nodes()[i].class_id.valid() || !query.nodes()[i].position.allFinite()) {
      return InvalidArgument("query node is invalid", "/nodes/" + std::to_string(i));
    }
  }
  const int qn = static_cast<int>(query.size());
  VerificationOptions vopt = options_.verification;
  vopt.yaw_window_deg = options.heading_known ? std::clamp(options.yaw_window_deg, 0.0, 179.0) : 180.0;
  if (!options.heading_known) vopt.yaw_step_deg = std::max(vopt.yaw_step_deg, 5.0);
  if (qn < vopt.min_inliers) return result;
  PairScorer scorer(graph_, index_, query, DescriptorWalkOptions(index_.options()),
                    ScorerOptions(options_.similarity, options), lanes_);
  Result<std::vector<RankedCandidate>> ranked = Rank(query, options, &result, scorer);
  if (!ranked.ok()) return ranked.status();
  std::vector<RankedCandidate> scored;
  std::unordered_map<NodeId, std::vector<std::pair<int, NodeSimilarity>>> known;  // pair scores
  for (const RankedCandidate& c : *ranked) {
    known[c.node].emplace_back(c.query_index, c.similarity);
    if (c.similarity.score >= options_.min_similarity) scored.push_back(c);
  }
  auto known_pair = [&](int qi, NodeId node) -> const NodeSimilarity* {
    auto it = known.find(node);
    if (it == known.end()) return nullptr;
    for (const auto& [i, s] : it->second)
      if (i == qi) return &s;
    return nullptr;
  };
  auto similarity = [&](int qi, NodeId node) -> NodeSimilarity {
    if (const NodeSimilarity* s = known_pair(qi, node)) return *s;
    const NodeSimilarity s = scorer.Score(qi, node);
    known[node].emplace_back(qi, s);
    return s;
  };
  // The pairs of `corrs` not scored yet, scored as one batch (on the lanes).
  auto score_all = [&](const std::vector<Correspondence>& corrs) {
    std::vector<std::pair<int, NodeId>> todo;
    for (const Correspondence& c : corrs)
      if (!known_pair(c.query_index, c.node)) todo.emplace_back(c.query_index, c.node);
    if (todo.empty()) return;
    const std::vector<NodeSimilarity> sims = scorer.ScoreAll(todo);
    for (std::size_t k = 0; k < todo.size(); ++k) known[todo[k].second].emplace_back(todo[k].first, sims[k]);
  };
  const std::unordered_set<NodeId> excluded(options.excluded.begin(), options.excluded.end());

  // The layout's frame of a node it holds (one frame unless it holds
  // several components).
  auto frame_of = [&](NodeId n) {
    if (!layout_component_) return ComponentId{0};
    auto it = layout_component_->find(n);
    return it == layout_component_->end() ? ComponentId{-1} : it->second;
  };
  // Whether the layout holds every node of `nodes` in one frame (published
  // frames trail the graph: a node newer than them, or a region across a
  // merge made since, is not placed in them).
  auto in_one_frame = [&](const std::vector<NodeId>& nodes) {
    if (!layout_ || nodes.empty()) return false;
    const ComponentId f = frame_of(nodes.front());
    for (NodeId n : nodes)
      if (!layout_->count(n) || frame_of(n) != f) return false;
    return true;
  };
  // Region around a seed, seed at the origin: the published layout
  // re-centred (no solve per query), else a local layout anchored at it.
  // Regions are kept per seed for the query: the elsewhere search (stage 5)
  // re-seeds many of the nodes stage 4 seeded (a third of the solves on the
  // 12k campus), and a region depends on nothing but its seed (the graph,
  // region_hops and `excluded` are fixed for the query), so a kept region is
  // the one a new solve would give. Null when the solve fails.
  std::unordered_map<NodeId, std::shared_ptr<const Region>> regions;
  auto region_of = [&](NodeId seed) -> std::shared_ptr<const Region> {
    auto [kept, inserted] = regions.emplace(seed, nullptr);
    if (!inserted) return kept->second;
    auto region = std::make_shared<Region>();
    const std::vector<NodeId> nodes = NodesWithinHops(graph_, {seed}, options_.region_hops);
    if (layout_component_ ? in_one_frame(nodes) : layout_ && layout_->count(seed)) {
      const Eigen::Vector3d origin = layout_->at(seed);
      region->layout.reserve(nodes.size());
      for (NodeId n : nodes)
        if (auto p = layout_->find(n); p != layout_->end()) region->layout.emplace(n, p->second - origin);
    } else {
      Result<Positions> solved = SolveLayout(graph_, nodes, {LayoutAnchor{seed, Eigen::Vector3d::Zero()}});
      if (!solved.ok()) return nullptr;
      region->layout = std::move(*solved);
    }
    region->points.reserve(region->layout.size());
    for (const auto& [n, p] : region->layout) {
      region->points.push_back(p);
      const Node* node = graph_.FindNode(n);
      if (!node || node->state != NodeState::kActive || graph_.Resolve(n) != n || excluded.count(n)) continue;
      region->index[node->class_id.value].push_back(RegionNode{n, p, &node->colour});
    }
    for (auto& [cls, list] : region->index)
      std::sort(list.begin(), list.end(), [](const RegionNode& x, const RegionNode& y) { return x.node < y.node; });
    kept->second = region;
    return region;
  };
  // Guided matching under map_p = Rz(ψ) q + t: every query node takes the
  // nearest region node of its class (colour compatible) within
  // τ(|p − centre|)/2 of its posed position, one map node per query node and
  // back, lowest residual first.
  auto guided = [&](const RegionIndex& idx, ComponentId component, double yaw, const Eigen::Vector3d& t,
                    const Eigen::Vector3d& centre) {
    std::vector<std::tuple<double, int, const RegionNode*>> near;
    for (int a = 0; a < qn; ++a) {
      const QueryNode& qa = query.nodes()[static_cast<std::size_t>(a)];
      auto list = idx.find(qa.class_id.value);
      if (list == idx.end()) continue;
      const Eigen::Vector3d posed = RotateZ(yaw, qa.position) + t;
      const double tol = 0.5 * ConsistencyTolerance((posed - centre).norm(), vopt);
      for (const RegionNode& rn : list->second) {
        const double r = (rn.p - posed).norm();
        if (r <= tol && ColoursCompatible(*rn.colour, qa.colour)) near.emplace_back(r, a, &rn);
      }
    }
    std::sort(near.begin(), near.end(), [](const auto& x, const auto& y) {
      if (std::get<0>(x) != std::get<0>(y)) return std::get<0>(x) < std::get<0>(y);
      if (std::get<1>(x) != std::get<1>(y)) return std::get<1>(x) < std::get<1>(y);
      return std::get<2>(x)->node < std::get<2>(y)->node;
    });
    std::vector<Correspondence> out;
    std::vector<bool> used_q(static_cast<std::size_t>(qn), false);
    std::unordered_set<NodeId> used_n;
    for (const auto& [r, a, rn] : near) {
      if (used_q[static_cast<std::size_t>(a)] || used_n.count(rn->node)) continue;
      used_q[static_cast<std::size_t>(a)] = true;
      used_n.insert(rn->node);
      out.push_back(Correspondence{a, rn->node, component, query.nodes()[static_cast<std::size_t>(a)].position, rn->p, 1.0});
    }
    return out;
  };
  // A place's score: its pairs' eq. 6 scores (the inlier weights) summed
  // over the query's nodes; the anchor is its best-scored pair.
  auto score_place = [&](Place& place) {
    place.score = 0;
    place.inlier_nodes.clear();
    score_all(place.corrs);
    double best_sim = -1;
    for (Correspondence& c : place.corrs) {
      c.weight = similarity(c.query_index, c.node).score;
      place.score += c.weight;
      place.inlier_nodes.push_back(c.node);
      if (c.weight > best_sim) {
        best_sim = c.weight;
        place.anchor = c.node;
      }
    }
    place.score = std::min(1.0, place.score / static_cast<double>(qn));
  };
  // Guided matching from a pose, refit, once more; the place then holds
  // every object it explains. Inlier weights are the pairs' eq. 6 scores.
  auto densify = [&](Place& place, double yaw, Eigen::Vector3d t, Eigen::Vector3d centre) {
    const RegionIndex& idx = place.region->index;
    std::vector<Correspondence> pairs;
    VerificationResult fit;
    for (int round = 0; round < 2; ++round) {
      pairs = guided(idx, place.component, yaw, t, centre);
      if (static_cast<int>(pairs.size()) < vopt.min_inliers) return false;
      std::vector<int> all(pairs.size());
      for (std::size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k);
      fit = FitYawTranslation(pairs, all, vopt);
      yaw = fit.yaw_rad;
      t = fit.t;
      centre.setZero();
      for (const Correspondence& c : pairs) centre += c.map_p;
      centre /= static_cast<double>(pairs.size());
    }
    if (!fit.ok) return false;
    // Negative evidence: unmatched query nodes posed among the region's
    // objects with no node of their class within τ. A contradicted place
    // cannot be the answer, but it stays a rival: it was a match, and a
    // weaker place left standing beside it is no less ambiguous for its
    // loss. (Counted before the pairs are scored: a rival is scored only if
    // the answer needs it, and eq. 6 costs a walk enumeration per new map
    // node.)
    std::vector<char> matched(static_cast<std::size_t>(qn), 0);
    for (const Correspondence& c : pairs) matched[static_cast<std::size_t>(c.query_index)] = 1;
    const double cover2 = options_.contradiction_cover_m * options_.contradiction_cover_m;
    place.contradictions = 0;
    for (int a = 0; a < qn; ++a) {
      if (matched[static_cast<std::size_t>(a)]) continue;
      const QueryNode& qa = query.nodes()[static_cast<std::size_t>(a)];
      const Eigen::Vector3d posed = RotateZ(yaw, qa.position) + t;
      bool covered_here = false;
      for (const Eigen::Vector3d& p : place.region->points) {
        if ((p - posed).squaredNorm() <= cover2) {
          covered_here = true;
          break;
        }
      }
      if (!covered_here) continue;
      const double tol = ConsistencyTolerance((posed - centre).norm(), vopt);
      bool explained = false;
      auto list = idx.find(qa.class_id.value);
      if (list != idx.end()) {
        for (const RegionNode& rn : list->second) {
          if ((rn.p - posed).norm() <= tol) {
            explained = true;
            break;
          }
        }
      }
      if (!explained) ++place.contradictions;
    }
    if (place.contradictions >= options_.min_contradictions &&
        place.contradictions > options_.max_contradiction_ratio * static_cast<double>(pairs.size())) {
      place.contradicted = true;  // a rival: scored only if the answer needs it (step 6)
    }
    place.fit = fit;
    place.robot = fit.t;  // the query origin, posed
    place.corrs = std::move(pairs);
    if (!place.contradicted) score_place(place);
    return true;
  };

  // 4. Verification per place: the region around a seed candidate.
  std::vector<Place> places;
  std::vector<Place> rivals;
  std::unordered_set<NodeId> covered;
  std::unordered_set<std::uint64_t> verified_sets;
  for (const RankedCandidate& seed : scored) {
    if (static_cast<int>(result.hypotheses) >= options_.max_places) break;
    if (covered.count(seed.node)) continue;
    const std::shared_ptr<const Region> region = region_of(seed.node);
    if (!region) continue;
    const Positions* layout = &region->layout;
    ++result.hypotheses;
    // Only the seed and the inliers of the places found are covered: a
    // repeated place inside this region can still seed its own region.
    covered.insert(seed.node);
    const ComponentId component = index_.ComponentOf(seed.node);
    std::vector<Correspondence> corrs;
    for (const RankedCandidate& c : scored) {
      auto p = layout->find(c.node);
      if (p == layout->end()) continue;
      corrs.push_back(Correspondence{c.query_index, c.node, component,
                                     query.nodes()[static_cast<std::size_t>(c.query_index)].position,
                                     p->second, c.similarity.score});
    }
    // A region holding exactly the candidate pairs of one already verified
    // (a small map, or a corridor inside one region) finds the same places.
    std::uint64_t signature = MixHash(corrs.size());
    for (const Correspondence& c : corrs)
      signature = MixHash(signature ^ MixHash(static_cast<std::uint64_t>(c.node.value) * 1024 + static_cast<std::uint64_t>(c.query_index)));
    if (!verified_sets.insert(signature).second) continue;
    result.candidates_verified += static_cast<std::int64_t>(corrs.size());
    // Up to places_per_region places per region: the best set, then the
    // best of the rest (a repeated place one door further along).
    std::vector<Correspondence> remaining = std::move(corrs);
    for (int round = 0; round < options_.places_per_region; ++round) {
      VerificationResult fit = Verify(remaining, vopt, options.use_max_clique);
      if (!fit.ok) break;
      std::vector<Correspondence> rest;
      Eigen::Vector3d centre = Eigen::Vector3d::Zero();
      for (int k : fit.inliers) centre += remaining[static_cast<std::size_t>(k)].map_p;
      centre /= static_cast<double>(fit.inliers.size());
      for (std::size_t k = 0; k < remaining.size(); ++k) {
        if (std::find(fit.inliers.begin(), fit.inliers.end(), static_cast<int>(k)) == fit.inliers.end()) {
          rest.push_back(remaining[k]);
        }
      }
      remaining = std::move(rest);
      Place place;
      place.seed = seed.node;
      place.component = component;
      place.region = region;
      if (!densify(place, fit.yaw_rad, fit.t, centre)) continue;
      if (place.contradicted) {
        rivals.push_back(std::move(place));
        continue;
      }
      for (NodeId n : place.inlier_nodes) covered.insert(n);
      places.push_back(std::move(place));
    }
  }
  if (places.empty()) return result;
  auto better = [](const Place& a, const Place& b) {
    if (a.score != b.score) return a.score > b.score;
    return a.fit.inliers.size() > b.fit.inliers.size();
  };
  std::stable_sort(places.begin(), places.end(), better);

  // 5. The best place elsewhere, searched explicitly: candidates the best
  //    pose does not explain re-seed verification in their own region.
  const double separation = 2.0 * vopt.tol0_m + 1.0;
  {
    const Place& best = places.front();
    std::unordered_set<NodeId> claimed;
    for (const Place& p : places)
      for (NodeId n : p.inlier_nodes) claimed.insert(n);
    const std::vector<double> yaws = YawHypotheses(vopt);
    const double best_yaw = best.fit.yaw_rad;
    const Eigen::Vector3d best_t = best.fit.t;
    const std::shared_ptr<const Region> best_region = best.region;
    const ComponentId best_component = best.component;
    int tried = 0;
    std::vector<Place> found;
    for (const RankedCandidate& c : scored) {
      if (tried >= options_.elsewhere_seeds) break;
      if (claimed.count(c.node)) continue;
      const Eigen::Vector3d q = query.nodes()[static_cast<std::size_t>(c.query_index)].position;
      if (index_.ComponentOf(c.node) == best_component) {
        auto p = best_region->layout.find(c.node);
        if (p != best_region->layout.end() && (p->second - (RotateZ(best_yaw, q) + best_t)).norm() <= separation) continue;
      }
      ++tried;
      claimed.insert(c.node);
      std::shared_ptr<const Region> region = region_of(c.node);
      if (!region) continue;
      ++result.hypotheses;
      const RegionIndex& idx = region->index;
      Place place;
      place.seed = c.node;
      place.component = index_.ComponentOf(c.node);
      place.region = std::move(region);
      // 1-point pose per yaw hypothesis: the seed pair fixes t = −Rz(ψ) q
      // (the seed is the region's origin); the yaw explaining most query
      // nodes wins (smallest |ψ| on ties: the hypotheses are in that order).
      std::size_t most = 0;
      double yaw_at = 0;
      for (double yaw : yaws) {
        const Eigen::Vector3d t = -RotateZ(yaw, q);
        const std::size_t n = guided(idx, place.component, yaw, t, Eigen::Vector3d::Zero()).size();
        if (n > most) {
          most = n;
          yaw_at = yaw;
        }
      }
      if (static_cast<int>(most) < vopt.min_inliers) continue;
      if (!densify(place, yaw_at, -RotateZ(yaw_at, q), Eigen::Vector3d::Zero())) continue;
      if (place.contradicted) {
        rivals.push_back(std::move(place));
        continue;
      }
      for (NodeId n : place.inlier_nodes) claimed.insert(n);
      found.push_back(std::move(place));
    }
    for (Place& p : found) places.push_back(std::move(p));
    std::stable_sort(places.begin(), places.end(), better);
  }

  // 6. The answer. Robot positions of two places compare in the best
  //    place's region frame.
  const Place& best = places.front();
  auto robot_in_best_frame = [&](const Place& p) -> std::optional<Eigen::Vector3d> {
    auto a = best.region->layout.find(p.anchor);
    if (a == best.region->layout.end()) return std::nullopt;
    return Eigen::Vector3d(a->second + (p.robot - p.region->layout.at(p.anchor)));
  };
  // Another place than the best: another component, or an anchor more than
  // `separation` away in the best place's frame sharing no matched pair (an
  // inlier is a pair: a place one period along may reuse a map node of the
  // overlap for another query node and still differ).
  auto elsewhere = [&](const Place& p) {
    if (p.component != best.component) return true;
    for (const Correspondence& c : p.corrs)
      for (const Correspondence& b : best.corrs)
        if (c.query_index == b.query_index && c.node == b.node) return false;
    const std::optional<Eigen::Vector3d> r = robot_in_best_frame(p);
    return !r || (*r - best.robot).norm() > separation;
  };
  const Place* runner_up = nullptr;
  std::vector<const Place*> distinct;
  for (std::size_t k = 1; k < places.size(); ++k) {
    const Place& p = places[k];
    if (!elsewhere(p)) continue;
    if (!runner_up) runner_up = &p;
    distinct.push_back(&p);
  }

  // Component-frame positions: the published layout (through the anchor,
  // or, for an anchor newer than published frames, through the region's
  // nodes they hold in one frame: the mean of layout − region over them),
  // else a layout of the anchor's component (oldest node at the origin).
  struct Placed {
    Eigen::Vector3d position;
    ComponentId component;
  };
  Positions component_layout;
  const Positions* frame = layout_;
  auto component_position = [&](const Place& p) -> Placed {
    const Eigen::Vector3d anchor_p_robot = p.robot - p.region->layout.at(p.anchor);
    if (relative_to_anchor_) return {anchor_p_robot, p.component};
    if (layout_component_ && !layout_->count(p.anchor)) {
      // The frame most of the region's placed nodes are in.
      std::unordered_map<std::int64_t, std::pair<int, Eigen::Vector3d>> by_frame;
      for (const auto& [n, q] : p.region->layout) {
        auto at = layout_->find(n);
        if (at == layout_->end()) continue;
        auto& [count, sum] = by_frame.try_emplace(frame_of(n).value, 0, Eigen::Vector3d::Zero()).first->second;
        ++count;
        sum += at->second - q;
      }
      const std::pair<const std::int64_t, std::pair<int, Eigen::Vector3d>>* most = nullptr;
      for (const auto& entry : by_frame)
        if (!most || entry.second.first > most->second.first ||
            (entry.second.first == most->second.first && entry.first < most->first))
          most = &entry;
      if (most) return {p.robot + most->second.second / most->second.first, ComponentId{most->first}};
    } else if (layout_component_) {
      return {layout_->at(p.anchor) + anchor_p_robot, frame_of(p.anchor)};
    }
    if (!frame || !frame->count(p.anchor)) {
      const std::vector<NodeId> nodes = NodesWithinHops(graph_, {p.anchor}, INT_MAX, true);
      Result<Positions> solved = SolveLayout(graph_, nodes, {});
      if (solved.ok()) {
        component_layout = std::move(*solved);
        frame = &component_layout;
      }
    }
    if (frame && frame->count(p.anchor)) return {frame->at(p.anchor) + anchor_p_robot, p.component};
    return {anchor_p_robot, p.component};
  };
  auto hypothesis = [&](const Place& p) {
    PlaceHypothesis h;
    const Placed placed = component_position(p);
    h.component = placed.component;
    h.anchor = p.anchor;
    h.anchor_p_robot = p.robot - p.region->layout.at(p.anchor);
    h.position = placed.position;
    h.yaw_correction_deg = WrapDeg(-p.fit.yaw_rad / kDeg);
    h.score = p.score;
    h.inliers = static_cast<int>(p.fit.inliers.size());
    return h;
  };

  result.score = best.score;
  result.contradictions = best.contradictions;
  const Placed best_placed = component_position(best);
  result.component = best_placed.component;
  result.anchor = best.anchor;
  result.anchor_p_robot = best.robot - best.region->layout.at(best.anchor);
  result.position = best_placed.position;
  result.yaw_enu_rad = options.query_yaw_enu_rad + best.fit.yaw_rad;
  result.yaw_correction_deg = WrapDeg(-best.fit.yaw_rad / kDeg);
  result.covariance = Eigen::Matrix<double, 6, 6>::Zero();
  const int idx[4] = {0, 1, 2, 5};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) result.covariance(idx[r], idx[c]) = best.fit.covariance(r, c);
  result.covariance(3, 3) = 1e6;
  result.covariance(4, 4) = 1e6;
  for (std::size_t k = 0; k < best.fit.inliers.size(); ++k) {
    const Correspondence& c = best.corrs[static_cast<std::size_t>(best.fit.inliers[k])];
    MatchedPair pair;
    pair.query_index = c.query_index;
    pair.node = c.node;
    pair.residual_m = best.fit.residuals_m[k];
    pair.similarity = c.weight;
    pair.s_theta = similarity(c.query_index, c.node).s_theta;
    result.pairs.push_back(pair);
  }
  for (const Place* p : distinct) {
    if (static_cast<int>(result.alternatives.size()) >= options.max_alternatives) break;
    result.alternatives.push_back(hypothesis(*p));
  }
  if (best.score < options_.min_score) {
    result.status = LocalizationStatus::kNotLocalized;
  } else if (runner_up && (runner_up->score >= options_.ambiguity_ratio * best.score ||
                           runner_up->fit.inliers.size() >= best.fit.inliers.size())) {
    result.status = LocalizationStatus::kAmbiguous;
  } else {
    // A contradicted place elsewhere within the ratio is a rival too (in a
    // corridor of doors the check drops some aliases of a place, never all;
    // without this, dropping the strongest alias turned an AMBIGUOUS answer
    // into a wrong LOCALIZED one — docs/PERFORMANCE.md "Eighth session").
    // Scored only here, where it can change the answer.
    result.status = LocalizationStatus::kLocalized;
    for (Place& p : rivals) {
      score_place(p);
      if (p.score >= options_.ambiguity_ratio * best.score && elsewhere(p)) {
        result.status = LocalizationStatus::kAmbiguous;
        break;
      }
    }
  }
  return result;
}

}  // namespace oltsm::core
