#pragma once
// The real PlaceMatcher: loop closure and relocalization (DESIGN §3.5–3.6)
// through the localization engine (core/localizer.h, DESIGN §5). Keeps a
// WalkIndex over the mapper's live graph, built on first use and updated
// incrementally from the frames' GraphDeltas. Updates are deferred: the ids a
// delta touched are collected, and the index recomputes their regions once,
// when it is next read (Match, Index, Flush). Consecutive frames of a robot
// touch the same region, so a burst of frames costs one recomputation of it
// instead of one per frame. Not thread-safe (the map's writer calls it).

#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "core/localizer.h"
#include "core/loop_closure.h"
#include "core/walk_index.h"

namespace oltsm::core {

// The ids of the nodes a delta touched (upserted nodes, both ends of upserted
// and removed edges, both sides of aliases), appended to `out`: what the
// walk index must revisit. May repeat ids.
void AppendTouchedNodes(const GraphDelta& delta, std::vector<NodeId>* out);

class LocalizerPlaceMatcher : public PlaceMatcher {
 public:
  // The index a map's readers share, as published by a maintainer off the
  // writer (api/index_maintainer.h); null when none is published yet.
  using IndexSource = std::function<std::shared_ptr<const WalkIndex>()>;
  // The component frames a map's readers share (api/layout_publisher.h);
  // null when none is published yet.
  using FramesSource = std::function<std::shared_ptr<const ComponentFrames>()>;

  // Keeps its own index, updated on the caller's thread before each match.
  explicit LocalizerPlaceMatcher(LocalizerOptions options = {}, WalkIndexOptions index_options = {})
      : options_(options), index_options_(index_options) {}
  // Matches against the published index instead: the writer never
  // recomputes walks. That index may trail the graph by one maintainer
  // round: the localizer drops postings of nodes merged or retired since,
  // and a node added since is found from the next round on (a loop closure
  // is checked again every few frames, and must be confirmed anyway).
  explicit LocalizerPlaceMatcher(IndexSource source, LocalizerOptions options = {})
      : options_(options), source_(std::move(source)) {}
  // The same, with candidate regions cut from the published component frames
  // where they hold the region (as POST /localize does) instead of solved
  // per region: a query verifies up to 16 regions, and their solves were
  // half of what this thread spent relocalizing a fleet on a 10k-node map
  // (docs/PERFORMANCE.md "Twelfth session"). The frames may trail the graph:
  // a region they do not hold in one frame is solved as before.
  LocalizerPlaceMatcher(IndexSource source, FramesSource frames, LocalizerOptions options = {})
      : options_(options), source_(std::move(source)), frames_(std::move(frames)) {}

  // Matches the query (items in the session frame W) against the map,
  // excluding query.excluded; maps its answer to a PlaceMatch in the frames
  // of `layouts` (q_to_component = robot in the component − robot in W, the
  // anchor's position in `layouts` plus the robot's offset from it: O(1),
  // no solve of the component).
  Result<PlaceMatch> Match(const Graph& graph, const ComponentLayouts& layouts, const PlaceQuery& query) override;
  // The same answer without a frame (component, q_to_component unset; anchor
  // and anchor_p_robot set): what a worker off the writer computes, framed
  // later with FrameMatch. Thread-safe with an IndexSource (it reads only
  // `graph` and the published index); with an index of its own it is not.
  Result<PlaceMatch> MatchUnframed(const Graph& graph, const PlaceQuery& query);
  // Notes the nodes the delta touched; the index follows at the next read.
  void OnGraphChanged(const Graph& graph, const GraphDelta& delta) override;
  // Notes ids collected with AppendTouchedNodes (possibly elsewhere).
  void Note(const std::vector<NodeId>& ids);
  // True when changes are noted that the index does not reflect yet.
  bool has_deferred() const { return !deferred_.empty(); }
  // Brings the index up to date with `graph` (the graph the deltas were made
  // on). A failed update drops the index; the next read rebuilds it.
  void Flush(const Graph& graph);
  // Called while Flush recomputes walks (WalkIndex::Update's `pace`).
  void SetPace(std::function<void()> pace) { pace_ = std::move(pace); }

  // The walk index kept over `graph`, flushed, built now if not yet. The
  // map's readers publish copies of it, so a map holds one index, not two.
  Result<const WalkIndex*> Index(const Graph& graph);
  // Takes `index`, built over the graph as it is now (WalkIndex::Builder on
  // a caller's threads), in place of any index and what was deferred.
  void Adopt(WalkIndex index) {
    index_ = std::move(index);
    deferred_.clear();
  }
  const WalkIndexOptions& index_options() const { return index_options_; }
  // Forgets the index and what was deferred (after the graph was replaced
  // wholesale).
  void Reset() {
    index_.reset();
    deferred_.clear();
  }

 private:
  LocalizerOptions options_;
  WalkIndexOptions index_options_;
  IndexSource source_;  // set: the published index, never index_
  FramesSource frames_;  // set: regions from the published frames
  std::optional<WalkIndex> index_;
  std::vector<NodeId> deferred_;  // touched since the last flush (may repeat)
  std::function<void()> pace_;
};

}  // namespace oltsm::core
