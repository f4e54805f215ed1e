#pragma once
// The published component frames of one map (DESIGN §1): every node's
// position in its component's frame (core/layout.h ComponentFrames), solved
// on a thread of its own, off every query's path.
//
// Localization cuts its candidate regions from these frames and places its
// answers in them; the export shows them. Without them every candidate
// region is solved around its seed, and every answer solves its anchor's
// whole component: O(component) per query, 60 ms on one 10k-node component.
//
//   reader: Get(revision) ──(older than wanted)──► thread: when due, solve
//           the last committed graph ──► publish
//
// Solves are asked for, never scheduled: a map that is only mapped solves
// nothing. One runs at most every max(interval, 4 × the last solve's time),
// at a lower CPU priority than mapping, so the frames trail the graph by
// about that much. An export solving its own revision offers its frames.
//
// While the map sheds its background work past capacity (MapRuntime), the
// interval is shed_interval instead: at 64 robots × 30 frames/s on a
// 27k-node map a solve took 0.23 s once a second, 8 % of a core, for the
// loop-closure checks that asked; every 4 s it took 0.27 s of CPU in 10 s
// instead of 0.75, and the checks took no more (docs/PERFORMANCE.md
// "Twenty-first session").

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>

#include "core/graph.h"
#include "core/layout.h"

namespace oltsm::api {

class LayoutPublisher {
 public:
  // The graph to solve and its revision: the map's last committed snapshot.
  using Source = std::function<std::pair<std::shared_ptr<const core::Graph>, std::int64_t>()>;

  // `interval` 0: publishes nothing (Get and Current give null, Offer
  // keeps nothing, no thread). `shed_interval` below `interval`: the same.
  LayoutPublisher(Source source, std::chrono::milliseconds interval,
                  std::chrono::milliseconds shed_interval = std::chrono::milliseconds(0));
  ~LayoutPublisher();  // Stop()s
  LayoutPublisher(const LayoutPublisher&) = delete;
  LayoutPublisher& operator=(const LayoutPublisher&) = delete;

  // The newest frames (null before the first solve). When they are older
  // than `revision`, a solve is asked for; returns at once either way.
  std::shared_ptr<const core::ComponentFrames> Get(std::int64_t revision);
  // Frames solved elsewhere (an export's, of its revision); kept if newer.
  void Offer(std::shared_ptr<const core::ComponentFrames> frames);
  // The newest frames, asking for nothing.
  std::shared_ptr<const core::ComponentFrames> Current() const;
  // The graph was replaced wholesale at `revision` (import): node ids may
  // mean other nodes, so the frames are dropped, and frames of an earlier
  // revision (a solve running now, an export's) are not kept.
  void Invalidate(std::int64_t revision);
  // Whether the map sheds its background work: solves at most every
  // shed_interval while it does. When it stops, the next solve is due an
  // interval after the last. Thread-safe.
  void SetShedding(bool shedding);
  // Stops the thread after a solve in progress. Idempotent.
  void Stop();

  std::size_t solves() const;         // solves published (observability, tests)
  double last_solve_seconds() const;  // the last solve's time (0 before one)

 private:
  void Run();

  const Source source_;
  const std::chrono::milliseconds interval_;
  const std::chrono::milliseconds shed_interval_;

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable cv_;
  std::shared_ptr<const core::ComponentFrames> frames_;
  std::int64_t wanted_ = 0;   // the newest revision a reader asked for
  std::int64_t tried_ = 0;    // the newest revision a solve failed at
  std::int64_t floor_ = 0;    // frames of an earlier revision are not kept
  bool stop_ = false;
  bool shedding_ = false;
  std::chrono::steady_clock::time_point last_end_{};  // when the last solve ended
  std::chrono::steady_clock::duration last_took_{};   // how long it took
  std::chrono::steady_clock::time_point next_due_{};
  std::size_t solves_ = 0;
  double last_solve_seconds_ = 0;
  std::thread thread_;
};

}  // namespace oltsm::api
