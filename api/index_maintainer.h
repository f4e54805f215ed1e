#pragma once
// The walk index of one map, kept off the map's writer strand (DESIGN §4:
// mapping cost per frame must not grow with the map; §5: the index follows
// the graph incrementally).
//
// Recomputing the walks around a new node costs far more than mapping the
// frame that made it (every node within R − 2 hops enumerates its walks), so
// the strand only notes which nodes each frame touched. A thread of its own
// folds the noted changes into the index in rounds, at most one round per
// `refresh` interval, against a copy-on-write copy of the graph the strand
// hands it, and publishes a copy of the index after each round. Frames of a
// burst that touch the same region cost one recomputation of it, and the
// strand never waits for the index.
//
//   strand: Note(delta) … Offer(graph) ──► maintainer: Update(graph, ids),
//           copy ──► publish(index)
//
// The published index may trail the committed graph by up to one round, or
// lead it by frames not yet committed; it holds only keys and node ids, and
// the localizer drops postings of nodes its graph snapshot does not hold.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "core/graph.h"
#include "core/graph_delta.h"
#include "core/localizer_place_matcher.h"
#include "core/status.h"
#include "core/walk_index.h"

namespace oltsm::api {

class IndexMaintainer {
 public:
  using PublishIndex = std::function<void(std::shared_ptr<const core::WalkIndex>)>;

  // Builds the index over `graph` now (on the caller's thread) and starts the
  // maintainer thread. `publish` runs on that thread after each round (and
  // from Rebuild on the caller's); it must not call back into this object.
  // `shed_refresh` (≥ refresh) spaces the rounds instead while the map sheds
  // its background work (Offer's `shedding`).
  static core::Result<std::unique_ptr<IndexMaintainer>> Start(const core::Graph& graph,
                                                              std::chrono::milliseconds refresh,
                                                              PublishIndex publish,
                                                              std::chrono::milliseconds shed_refresh = {});
  ~IndexMaintainer();  // Stop()s
  IndexMaintainer(const IndexMaintainer&) = delete;
  IndexMaintainer& operator=(const IndexMaintainer&) = delete;

  // The index as built by Start or the last Rebuild (for the first snapshot).
  std::shared_ptr<const core::WalkIndex> initial() const { return initial_; }

  // Strand: notes the nodes `delta` touched (cheap: ids appended).
  void Note(const core::GraphDelta& delta);
  // Strand: hands `graph` (the graph the noted deltas were made on) to the
  // maintainer when a round is due and it is idle; otherwise does nothing
  // and costs a lock. Returns when the next round is due if one is pending
  // and not handed over yet (the strand offers again then, even if idle).
  // A round is due `refresh` after the last one ended, or `shed_refresh`
  // after it while `shedding` (the map refuses frames past capacity: the
  // rounds, a large share of a core at a fleet's rate, give their CPU to the
  // frames, and each folds more changes into one recomputation of a region).
  std::optional<std::chrono::steady_clock::time_point> Offer(const core::Graph& graph, bool shedding = false);

  // Strand: replaces the index with one built over `graph` (after the graph
  // was replaced wholesale), waiting for a running round; publishes it.
  core::Status Rebuild(const core::Graph& graph);

  // Stops the thread; a round in progress finishes, what is noted after it is
  // dropped (the index is in memory only). Idempotent.
  void Stop();

  // Whether the published index holds every change noted so far: nothing
  // noted since the last hand-over, nothing handed over and waiting, no round
  // running (a round publishes before it ends).
  bool current() const;

  // Rounds run so far, and nodes they recomputed (observability, tests).
  std::size_t rounds() const;
  std::size_t recomputed_nodes() const;
  // Times a round slept to give the cores away (while shedding).
  std::size_t paced_sleeps() const { return paced_sleeps_.load(std::memory_order_relaxed); }

 private:
  IndexMaintainer(std::chrono::milliseconds refresh, std::chrono::milliseconds shed_refresh, PublishIndex publish)
      : refresh_(refresh), shed_refresh_(std::max(refresh, shed_refresh)), publish_(std::move(publish)) {}
  void Run();

  const std::chrono::milliseconds refresh_;
  const std::chrono::milliseconds shed_refresh_;
  const PublishIndex publish_;
  std::shared_ptr<const core::WalkIndex> initial_;

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable cv_;
  core::LocalizerPlaceMatcher matcher_;  // touched by the thread during a round, else under mutex_
  std::vector<core::NodeId> noted_;       // touched since the last hand-over (may repeat)
  std::optional<core::Graph> handed_;    // the graph of the next round
  std::vector<core::NodeId> handed_ids_;  // its touched ids
  bool busy_ = false;
  bool stop_ = false;
  // The last Offer's `shedding`, and Stop begun: read by the round's pace.
  std::atomic<bool> shedding_{false};
  std::atomic<bool> stopping_{false};
  std::atomic<std::size_t> paced_sleeps_{0};
  std::chrono::steady_clock::time_point slice_start_{};  // the round thread only: when its slice began
  std::chrono::steady_clock::time_point last_round_end_{};
  std::size_t rounds_ = 0;
  std::size_t recomputed_ = 0;
  std::thread thread_;
};

}  // namespace oltsm::api
