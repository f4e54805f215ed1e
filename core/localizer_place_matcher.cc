#include "core/localizer_place_matcher.h"

#include <algorithm>
#include <unordered_set>

#include "core/query_graph.h"

namespace oltsm::core {

Result<PlaceMatch> LocalizerPlaceMatcher::Match(const Graph& graph, const ComponentLayouts& layouts,
                                                const PlaceQuery& query) {
  Result<PlaceMatch> m = MatchUnframed(graph, query);
  if (!m.ok()) return m.status();
  return FrameMatch(graph, layouts, query, std::move(*m));
}

Result<PlaceMatch> LocalizerPlaceMatcher::MatchUnframed(const Graph& graph, const PlaceQuery& query) {
  std::shared_ptr<const WalkIndex> published;
  const WalkIndex* index = nullptr;
  if (source_) {
    published = source_();
    if (!published) return PlaceMatch{};  // nothing published yet: not localized
    index = published.get();
  } else {
    Result<const WalkIndex*> own = Index(graph);
    if (!own.ok()) return own.status();
    index = *own;
  }
  // The query frame M_q has its origin at the robot.
  std::vector<QueryNode> nodes;
  for (const PlaceQueryItem& item : query.items) {
    QueryNode n;
    n.class_id = item.class_id;
    n.colour = item.colour;
    n.position = item.position - query.robot_p;
    n.source = item.source;
    nodes.push_back(n);
  }
  Result<QueryGraph> q = QueryGraph::Build(std::move(nodes));
  if (!q.ok()) return q.status();
  const std::unordered_set<NodeId> excluded(query.excluded.begin(), query.excluded.end());
  LocalizeOptions lo;
  lo.query_yaw_enu_rad = query.robot_yaw_enu_rad;
  const std::shared_ptr<const ComponentFrames> frames = frames_ ? frames_() : nullptr;
  Localizer localizer(graph, *index, frames.get(), options_);
  localizer.SetAnswersRelativeToAnchor();  // placed later by FrameMatch
  Result<LocalizationResult> r = localizer.MatchAgainstMap(*q, excluded, lo);
  if (!r.ok()) return r.status();
  PlaceMatch m;
  switch (r->status) {
    case LocalizationStatus::kLocalized:
      m.outcome = PlaceOutcome::kLocalized;
      break;
    case LocalizationStatus::kAmbiguous:
      m.outcome = PlaceOutcome::kAmbiguous;
      break;
    case LocalizationStatus::kNotLocalized:
      m.outcome = PlaceOutcome::kNotLocalized;
      break;
  }
  m.score = r->score;
  for (const MatchedPair& p : r->pairs) m.pairs.emplace_back(static_cast<std::size_t>(p.query_index), p.node);
  m.anchor = r->anchor;
  m.anchor_p_robot = r->anchor_p_robot;
  return m;
}

Result<const WalkIndex*> LocalizerPlaceMatcher::Index(const Graph& graph) {
  Flush(graph);
  if (!index_) {
    Result<WalkIndex> built = WalkIndex::Build(graph, index_options_);
    if (!built.ok()) return built.status();
    index_ = std::move(built).value();
  }
  return &*index_;
}

void AppendTouchedNodes(const GraphDelta& delta, std::vector<NodeId>* out) {
  for (const Node& n : delta.upserted_nodes) out->push_back(n.id);
  for (const Edge& e : delta.upserted_edges) {
    out->push_back(e.i);
    out->push_back(e.j);
  }
  for (auto [a, b] : delta.removed_edges) {
    out->push_back(a);
    out->push_back(b);
  }
  for (auto [merged, survivor] : delta.aliases) {
    out->push_back(merged);
    out->push_back(survivor);
  }
}

void LocalizerPlaceMatcher::OnGraphChanged(const Graph& graph, const GraphDelta& delta) {
  (void)graph;  // read at the flush: the deferred ids are resolved against the graph then
  if (source_ || !index_) return;  // built on first use, from the graph as it is then
  AppendTouchedNodes(delta, &deferred_);
}

void LocalizerPlaceMatcher::Note(const std::vector<NodeId>& ids) {
  if (!index_) return;
  deferred_.insert(deferred_.end(), ids.begin(), ids.end());
}

void LocalizerPlaceMatcher::Flush(const Graph& graph) {
  if (deferred_.empty()) return;
  std::sort(deferred_.begin(), deferred_.end());
  deferred_.erase(std::unique(deferred_.begin(), deferred_.end()), deferred_.end());
  // WalkIndex::Update resolves each id against the graph as it is now, so a
  // node merged away after it was noted loses its postings, and one noted
  // twice is recomputed once.
  if (index_ && !index_->Update(graph, deferred_, &pace_).ok()) index_.reset();
  deferred_.clear();
}

}  // namespace oltsm::core
