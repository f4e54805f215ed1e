#pragma once
// Loop-closure and relocalization queries of one map, answered on a thread
// of their own (a ComputeQueue at nice +10; DESIGN §4: the map's writer
// never waits for a localizer query).
//
// The mapper's check builds its query on the strand and hands it over with a
// copy-on-write copy of the graph it was made on; this thread answers it
// against that copy and the walk index the maintainer publishes
// (core/localizer_place_matcher.h, MatchUnframed), and the strand applies the
// answer at a later frame of the session (core/mapper.h SetAsyncPlaceMatcher):
//
//   strand: Submit(ticket, graph, query) ──► worker: MatchUnframed ──►
//   strand (a later frame of that session): Finished() → FrameMatch → apply
//
// The queue is bounded: past `max_queued` queries Submit refuses and the
// mapper asks again at a later frame, so a fleet in new ground cannot pile up
// work faster than one core answers it.

#include <cstdint>
#include <mutex>
#include <utility>
#include <vector>

#include "api/compute_queue.h"
#include "core/graph.h"
#include "core/localizer_place_matcher.h"
#include "core/loop_closure.h"

namespace oltsm::api {

class PlaceWorker : public core::AsyncPlaceMatcher {
 public:
  // Starts the thread. `source` gives the published index, `frames` the
  // published component frames (may be empty: every region solved); both
  // are called on the worker thread and must stay callable until Stop().
  PlaceWorker(core::LocalizerPlaceMatcher::IndexSource source, core::LocalizerPlaceMatcher::FramesSource frames = {},
              core::LocalizerOptions options = {}, std::size_t max_queued = 32);
  ~PlaceWorker() override;  // Stop()s
  PlaceWorker(const PlaceWorker&) = delete;
  PlaceWorker& operator=(const PlaceWorker&) = delete;

  bool Submit(std::uint64_t ticket, const core::Graph& graph, core::PlaceQuery query) override;
  std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> Finished() override;

  // Stops the thread; a query being answered finishes, queued ones are
  // dropped. Idempotent.
  void Stop();

  // Queries answered so far (observability, tests).
  std::size_t answered() const;

 private:
  core::LocalizerPlaceMatcher matcher_;  // with an IndexSource: reads only its arguments
  mutable std::mutex mutex_;
  std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> done_;  // guarded by mutex_
  std::size_t answered_ = 0;                                               // guarded by mutex_
  ComputeQueue queue_;  // last: stopped (joined) before the members its tasks use go
};

}  // namespace oltsm::api
