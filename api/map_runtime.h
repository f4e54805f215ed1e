#pragma once
// One open map (DESIGN §4, §6): its store, its writer strand (one thread that
// owns the Mapper — the mutable long-term graph and every robot's session —
// and runs mapping in arrival order), and the immutable snapshot that readers
// and localization take without waiting.
//
//   request ──validate──► strand: idempotency, Mapper::ProcessFrame, index
//           update ──► MapStore::Submit (group commit) ──► commit callback:
//           publish the snapshot taken with that batch, answer the caller.
//
// A frame is answered only after the COMMIT that holds it; a duplicate
// (boot_id, seq) is answered with duplicate: true once the original is
// committed, and changes nothing.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api/events.h"
#include "core/frame.h"
#include "core/graph.h"
#include "core/map_settings.h"
#include "core/localizer_place_matcher.h"
#include "core/mapper.h"
#include "core/status.h"
#include "core/walk_index.h"
#include "storage/catalog.h"
#include "storage/map_store.h"

namespace oltsm::api {

// A robot as readers see it (committed state).
struct RobotView {
  std::string robot_id;
  std::string boot_id;
  std::int64_t last_seq = -1;  // last committed seq of this boot
  core::SessionState state = core::SessionState::kNew;
  core::Stamp last_seen;
  std::optional<core::RobotPose> pose;
};

// What readers see: the last committed state. Immutable once published.
struct MapSnapshot {
  core::Graph graph;
  std::shared_ptr<const core::WalkIndex> index;
  std::int64_t revision = 0;
  std::map<std::string, RobotView> robots;
};

// The outcome of one frame, as answered.
struct FrameOutcome {
  bool duplicate = false;
  std::string robot_id;
  std::string boot_id;
  std::int64_t seq = 0;
  std::int64_t revision = 0;
  core::SessionState state = core::SessionState::kNew;
  std::optional<core::MappingResult> result;  // absent for a duplicate
};

using FramesDone = std::function<void(core::Result<std::vector<FrameOutcome>>)>;

struct MapRuntimeOptions {
  std::size_t max_queued_frames = 4096;  // beyond: Unavailable (503) at once
  // Loop closure and relocalization through the localizer (DESIGN §3.5–3.6).
  // Off by default until the matcher stops fusing look-alike places of a
  // repetitive corridor (docs/MAPPING.md "Known gaps"); the walk index is
  // kept for readers either way.
  bool loop_closure = false;
  storage::MapStoreOptions store;
};

class MapRuntime {
 public:
  // Opens the map's file, loads it, rebuilds the sessions (LOST) and the
  // index, starts the strand. Errors from storage pass through.
  static core::Result<std::unique_ptr<MapRuntime>> Open(const storage::MapRecord& record,
                                                        MapRuntimeOptions options = {});
  ~MapRuntime();
  MapRuntime(const MapRuntime&) = delete;
  MapRuntime& operator=(const MapRuntime&) = delete;

  const core::MapSettings& settings() const { return record_.settings; }
  const storage::MapRecord& record() const { return record_; }
  // The last published snapshot. Thread-safe, never waits for the writer.
  std::shared_ptr<const MapSnapshot> snapshot() const;
  storage::MapStore& store() { return *store_; }
  // Operator events of this map (published after each commit).
  EventHub& events() { return events_; }

  // Applies validated frames in order on the strand and answers once they
  // are committed (one WriteBatch, so one transaction). Unavailable at once
  // when the queue is full, the store is read-only or the map is closing.
  void SubmitFrames(std::vector<core::Frame> frames, FramesDone done);

  // Edits the long-term graph outside mapping (import): on the strand, `edit`
  // changes a copy of the graph and returns the delta it made (use
  // core::DeltaRecorder); the copy replaces the mapper's graph (sessions come
  // back LOST), the index is rebuilt, the delta is committed as one batch and
  // the snapshot published; `done` gets the new revision. An error from
  // `edit` changes nothing.
  using GraphEdit = std::function<core::Result<core::GraphDelta>(core::Graph& graph)>;
  void EditGraph(GraphEdit edit, std::function<void(core::Result<std::int64_t>)> done);

  // Runs `task` on the strand (serialized with mapping), e.g. resuming a
  // session. Unavailable if closing.
  core::Status Post(std::function<void(core::Mapper&)> task);

  // Stops the strand after the queued work, commits what was accepted and
  // closes the store. Idempotent.
  void Close();

 private:
  struct Pending;
  MapRuntime(storage::MapRecord record, MapRuntimeOptions options, std::unique_ptr<storage::MapStore> store,
             std::unique_ptr<core::Mapper> mapper);
  void RunStrand();
  void ProcessOnStrand(std::shared_ptr<Pending> pending);
  void Publish(std::shared_ptr<const MapSnapshot> snapshot);
  std::map<std::string, RobotView> RobotViews() const;  // strand only

  const storage::MapRecord record_;
  const MapRuntimeOptions options_;
  EventHub events_;
  std::unique_ptr<storage::MapStore> store_;

  // Strand state: touched only by the strand thread.
  std::unique_ptr<core::Mapper> mapper_;
  // Owned by mapper_: loop closure's matcher, whose walk index readers share.
  core::LocalizerPlaceMatcher* matcher_ = nullptr;
  // Set when loop closure is off: the runtime keeps the matcher (and so the
  // index) itself and feeds it each frame's delta.
  std::unique_ptr<core::LocalizerPlaceMatcher> own_matcher_;
  // A copy of the matcher's index for the next snapshot (strand only).
  std::shared_ptr<const core::WalkIndex> IndexCopy();
  struct RobotSeq {
    std::string boot_id;
    std::int64_t applied_seq = -1;
  };
  std::map<std::string, RobotSeq> applied_;

  // Committed-seq bookkeeping, shared by the strand and commit callbacks.
  std::mutex committed_mutex_;  // guards committed_, parked_
  std::map<std::string, RobotSeq> committed_;
  struct Parked {
    std::string robot_id;
    std::string boot_id;
    std::int64_t seq;
    std::function<void(bool ok)> release;
  };
  std::vector<Parked> parked_;

  std::mutex queue_mutex_;  // guards queue_, queued_frames_, closing_
  std::condition_variable queue_cv_;
  std::deque<std::function<void()>> queue_;
  std::size_t queued_frames_ = 0;
  bool closing_ = false;
  std::thread strand_;

  std::shared_ptr<const MapSnapshot> snapshot_;  // std::atomic_load / atomic_store
  std::int64_t published_revision_ = 0;          // guarded by publish_mutex_
  std::mutex publish_mutex_;
};

}  // namespace oltsm::api
