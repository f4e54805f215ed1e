#pragma once
// The real PlaceMatcher: loop closure and relocalization (DESIGN §3.5–3.6)
// through the localization engine (core/localizer.h, DESIGN §5). Keeps a
// WalkIndex over the mapper's live graph, built on first use and updated
// incrementally from each frame's GraphDelta. Not thread-safe (the map's
// writer calls it).

#include <memory>
#include <optional>

#include "core/localizer.h"
#include "core/loop_closure.h"
#include "core/walk_index.h"

namespace oltsm::core {

class LocalizerPlaceMatcher : public PlaceMatcher {
 public:
  explicit LocalizerPlaceMatcher(LocalizerOptions options = {}, WalkIndexOptions index_options = {})
      : options_(options), index_options_(index_options) {}

  // Matches the query (items in the session frame W) with
  // core::MatchAgainstMap, excluding query.excluded; maps its answer to a
  // PlaceMatch (q_to_component = robot in the component − robot in W).
  Result<PlaceMatch> Match(const Graph& graph, const ComponentLayouts& layouts, const PlaceQuery& query) override;
  // Updates the walk index for the nodes the delta touched.
  void OnGraphChanged(const Graph& graph, const GraphDelta& delta) override;

  // The walk index kept over `graph`, built now if not yet. The map's
  // readers publish copies of it, so a map holds one index, not two.
  Result<const WalkIndex*> Index(const Graph& graph);
  // Forgets the index (after the graph was replaced wholesale).
  void Reset() { index_.reset(); }

 private:
  LocalizerOptions options_;
  WalkIndexOptions index_options_;
  std::optional<WalkIndex> index_;
};

}  // namespace oltsm::core
