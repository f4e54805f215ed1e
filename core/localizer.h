#pragma once
// Global localization by semantic scene-graph matching (DESIGN §5): the whole
// pipeline from a query graph to an answer.
//
//   1. walks of the query (R = 5, Algorithm 2);
//   2. candidates: each query walk probes the inverted index with its keys
//      under the allowed yaw offsets; a node's keys are read rarest first
//      (document frequency, no postings read) up to a postings budget, stop
//      words skipped; IDF-weighted votes per (query node, map node) of the
//      same class and compatible colour; top-C per node;
//   3. scoring: eq. 6 for each candidate pair, map walks read from the
//      snapshot;
//   4. verification per place: a local layout of the region around a seed
//      candidate (the published component layout re-centred on the seed, or
//      SolveLayout anchored at it), vector-consistency over the candidate
//      pairs inside it, RANSAC (or max clique), least-squares pose; then
//      guided matching: under that pose every query node takes the nearest
//      region node of its class within τ/2 (not only its top-C candidates),
//      and the pose is refit — so every place is judged on all the objects
//      it explains, not on which of them happened to win the vote;
//   5. the best place elsewhere, searched explicitly: candidates that the
//      best pose does not explain (> 2τ_0 + 1 m from where it puts their
//      query node) re-seed verification in their own region (1-point pose
//      per yaw hypothesis, guided matching, refit) — a repeated place one
//      period away is found even when none of its pairs made the top-C;
//      A place whose pose puts query nodes where the region has objects
//      (within contradiction_cover_m of one) but none of their class within
//      τ — negative evidence, e.g. a sign where the map has only doors —
//      cannot be the answer when those contradictions are ≥ min_contradictions
//      and more than max_contradiction_ratio × its inliers: in a corridor of
//      identical doors a place one period away explains the doors and
//      contradicts everything else. It stays a rival for step 6;
//   6. answer: best place vs best place elsewhere (another component, or an
//      anchor > 2τ_0 + 1 m away sharing no inlier) within the margin (score
//      ratio, or at least as many inliers) → AMBIGUOUS, and likewise when a
//      contradicted place elsewhere scores within the ratio (the check
//      removes aliases one by one; the aliases left are no surer for it),
//      else LOCALIZED; NOT_LOCALIZED below min_score or 3 inliers.

#include <unordered_set>
#include <vector>

#include "core/graph.h"
#include "core/lanes.h"
#include "core/layout.h"
#include "core/place_recognizer.h"
#include "core/query_graph.h"
#include "core/similarity.h"
#include "core/verification.h"
#include "core/walk_index.h"

namespace oltsm::core {

struct LocalizerOptions {
  SimilarityOptions similarity;
  VerificationOptions verification;
  int probe_walks_per_node = 64;      // query walks (bottom-k) that probe the index
  int postings_per_query_node = 256;  // postings read per query node, rarest keys first
  double probe_step_deg = 5.0;        // yaw offsets probed across the window
  int candidates_per_query_node = 4;  // top-C map nodes by votes (was 6: docs/PERFORMANCE.md "Seventh session")
  int max_places = 8;                 // regions verified
  int region_hops = 6;                // local layout radius around a seed
  double min_similarity = 0.02;       // pairs below are dropped
  double min_score = 0.02;            // LOCALIZED needs at least this
  double ambiguity_ratio = 0.8;       // runner-up ≥ ratio × best → AMBIGUOUS
                                      // (or runner-up inliers ≥ best − 1)
  int places_per_region = 4;          // disjoint inlier sets tried per region
  int elsewhere_seeds = 8;            // candidates re-seeding the search elsewhere
  double contradiction_cover_m = 2.5;     // a posed query node this close to a region node is "covered"
  int min_contradictions = 3;             // fewer never drop a place
  double max_contradiction_ratio = 0.5;   // contradictions > ratio × inliers drop it
};

class PairScorer;  // per-query eq. 6 scorer (localizer.cc)

// A candidate pair after voting and scoring (stages 2–3).
struct RankedCandidate {
  int query_index = 0;
  NodeId node;
  double votes = 0.0;         // IDF-weighted index votes
  NodeSimilarity similarity;  // eq. 6 with the metric term
};

// Our recognizer over one snapshot. `graph`, `index` and `layout` (the
// published component layout: every node's position in its component frame;
// may be null, then the anchor's component is laid out per answer — O(size of
// the component)) must outlive it. Immutable; Localize is thread-safe.
class Localizer : public PlaceRecognizer {
 public:
  Localizer(const Graph& graph, const WalkIndex& index, const Positions* layout = nullptr,
            LocalizerOptions options = {});
  // Over published component frames (core/layout.h ComponentFrames), which
  // may trail `graph`: a region is cut from them when every node of it is in
  // them and in its seed's component, else solved around its seed; an answer
  // is placed in the frame of its anchor's component, through the region's
  // nodes the frames hold when the anchor is newer than them. `frames` may
  // be null (then as with no layout).
  Localizer(const Graph& graph, const WalkIndex& index, const ComponentFrames* frames, LocalizerOptions options = {});

  std::string Name() const override { return "oltsm"; }
  ParameterList Parameters() const override;
  Result<LocalizationResult> Localize(const QueryGraph& query,
                                      const LocalizeOptions& options) const override;

  // Loop closure (DESIGN §3.6): matches a session's STG against the map,
  // never matching a node in `excluded` (the session's WG).
  Result<LocalizationResult> MatchAgainstMap(const QueryGraph& stg,
                                             const std::unordered_set<NodeId>& excluded,
                                             LocalizeOptions options = {}) const;

  // Stages 1–3 only: the candidate pairs (top-C per query node by votes)
  // with their node scores, best score first; pairs below min_similarity are
  // kept (callers filter). Adds postings read to `counters` when non-null.
  Result<std::vector<RankedCandidate>> RankCandidates(const QueryGraph& query,
                                                      const LocalizeOptions& options,
                                                      LocalizationResult* counters = nullptr) const;

  const LocalizerOptions& options() const { return options_; }

  // Scores candidate pairs on `lanes` (core/lanes.h; null: on the caller's
  // thread alone). The answer is the same either way. `lanes` must outlive
  // the localizer's calls.
  void SetLanes(Lanes* lanes) { lanes_ = lanes; }

  // Answers placed by their anchor only: `position` (and each alternative's)
  // is left as anchor_p_robot, relative to the anchor, and the anchor's
  // component is not solved. For callers that place answers in frames of
  // their own (the mapper's layouts: core/loop_closure.h FrameMatch); without
  // this and without a published layout holding the anchor, the anchor's
  // whole component is solved per answer, which costs O(component).
  // (Candidate regions are still solved per seed: regions cut from the
  // mapper's incremental layouts gave 10 duplicates on the hospital's H0
  // where solved regions gave none.)
  void SetAnswersRelativeToAnchor() { relative_to_anchor_ = true; }

 private:
  // RankCandidates scoring through `scorer` (kept for later pair scores).
  Result<std::vector<RankedCandidate>> Rank(const QueryGraph& query, const LocalizeOptions& options,
                                            LocalizationResult* counters, PairScorer& scorer) const;

  const Graph& graph_;
  const WalkIndex& index_;
  const Positions* layout_;
  // The component of each node of layout_, when it holds several frames
  // (null: layout_ is one frame).
  const std::unordered_map<NodeId, ComponentId>* layout_component_ = nullptr;
  LocalizerOptions options_;
  bool relative_to_anchor_ = false;
  Lanes* lanes_ = nullptr;
};

// Free-function form of Localizer::MatchAgainstMap for mapping code that
// holds a mutable graph and its index (no layout: positions come relative to
// the anchor node and from a layout of its component).
Result<LocalizationResult> MatchAgainstMap(const Graph& graph, const WalkIndex& index,
                                           const QueryGraph& stg,
                                           const std::unordered_set<NodeId>& excluded,
                                           const LocalizeOptions& options = {},
                                           const LocalizerOptions& localizer_options = {});

}  // namespace oltsm::core
