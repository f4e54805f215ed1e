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

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api/admission.h"
#include "api/events.h"
#include "api/index_maintainer.h"
#include "api/layout_publisher.h"
#include "api/place_worker.h"
#include "api/robot_table.h"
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

// What readers see: the last committed state. Immutable once published.
struct MapSnapshot {
  core::Graph graph;
  // May trail `graph` by up to MapRuntimeOptions::index_refresh_ms, or lead
  // it by frames not yet committed: it holds only keys and node ids, and the
  // localizer drops postings of nodes the graph does not hold (yet).
  std::shared_ptr<const core::WalkIndex> index;
  std::uint64_t index_generation = 0;  // grows with each index copy
  std::int64_t revision = 0;
  RobotTable robots;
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

// Where one admitted request's time went on its way to durable, in ms, the
// five parts in order (they add up to admission → answer handed back):
//   queue  admission → the strand takes it (frames queued ahead, a busy core)
//   map    the strand's own time on its frames
//   write  the strand's hand-over → durable, less `sync`: the writer's queue
//          and its append
//   sync   held back while a WAL sync ran, then its own sync (the disk's share:
//          storage::MapStore::DiskWait)
//   ack    durable → its answer handed back: the callbacks of the sync's
//          earlier commits, the snapshot and the events published first
struct FrameStages {
  double queue_ms = 0, map_ms = 0, write_ms = 0, sync_ms = 0, ack_ms = 0;
};

struct MapRuntimeOptions {
  std::size_t max_queued_frames = 4096;  // beyond: Unavailable (503) at once
  // Admission by queued work: a frame is refused at once (503, Retry-After)
  // when the frames queued ahead of it would take longer than this to map,
  // at the strand's measured cost per frame. Past capacity, admitted frames
  // keep their latency and the excess is told to come back (DESIGN §8).
  // Fewer than 64 queued frames are always admitted (a burst is not a
  // backlog). 0 = only max_queued_frames bounds the queue.
  int max_queue_delay_ms = 20;
  // Admission by the queue's age: a request is refused at once (503,
  // Retry-After) when the oldest request waiting for the strand has already
  // waited longer than this, with at least 16 frames queued (fewer are
  // always admitted). Whatever holds the strand back — frames queued ahead,
  // or a core taken by other threads — a request admitted now would wait at
  // least as long. The estimate above counts only the strand's own time per
  // frame: on two cores past capacity the strand, runnable but waiting for a
  // core, drained at half its speed and admitted frames queued 20–50 ms at
  // p99 under it (docs/PERFORMANCE.md, "Twenty-third session").
  // With admission by sojourn on, the rule applies only while that refuses
  // (the map is past its capacity): at nominal load a hiccup of the strand
  // (a long merge, a stalled core) queues a few frames behind it but is not
  // a backlog — ungated, 2–3 of 57,600 frames of a 60 s run at 32 robots ×
  // 30 frames/s were refused; gated by one slow 100 ms interval, 5 of
  // 12,800 at 32 × 40 and 12–522 of 19,200 at 64 × 30. 0 = off.
  int max_queue_wait_ms = 5;
  // Admission by sojourn (api/admission.h, Offer): a fraction of the frames
  // offered is refused while admitted requests' 75th-percentile time from admission
  // to durable commit, less their wait on the WAL sync and their own mapping
  // (the delay d of api/admission.h), over an interval exceeds
  // admission.target_ms. target_ms 0 = off (here; the server turns
  // it on, --admission-target-ms 0.8). A client that keeps several frames in
  // flight must expect a refused frame's successors to commit before it is
  // re-sent (the re-sent frame is then a duplicate: docs/API.md).
  SojournAdmissionOptions admission{0.0};
  // Loop closure and relocalization through the localizer (DESIGN §3.5–3.6),
  // against the index the maintainer publishes (it may trail the graph by a
  // round). Loop-closure checks are answered on the map's PlaceWorker;
  // relocalization of NEW/LOST sessions asks on the strand unless
  // async_relocalization. Off here (the
  // library default, for tests); oltsm-server turns it on unless
  // --no-loop-closure (docs/PERFORMANCE.md has what it costs).
  bool loop_closure = false;
  // With loop closure: relocalization asks the PlaceWorker too, and the
  // strand never waits for a localizer query (core/mapper.h
  // SetAsyncPlaceMatcher). Off here (the library default, for tests);
  // oltsm-server turns it on unless --no-async-relocalization
  // (docs/MAPPING.md "Relocalization off the strand").
  bool async_relocalization = false;
  // The walk index readers localize against follows the graph at most this
  // late (ms): index updates of a burst of frames are folded into one, and
  // the index is copied into a snapshot at most this often (DESIGN §4:
  // mapping cost per frame must not grow with the map). 0 = every snapshot.
  int index_refresh_ms = 500;
  // Shedding (DESIGN §8): once the map refuses a frame past capacity (by
  // admission or by queued work), or admission sees its delay over target
  // two intervals in a row (it refuses after five), its background work
  // gives way to the frames until shed_hold_ms after the last such sign:
  // index rounds at most every index_shed_refresh_ms (the index then trails
  // the graph by up to that), layout solves at most every
  // layout_shed_refresh_ms, the log's syncs at most every
  // store.busy_sync_interval_us (storage::MapStore::SetBusy), each
  // session's loop-closure checks at most every
  // core::MapperOptions::loop_closure_shed_interval_s (2 s) of its stamps.
  // Relocalization, localization and exports are not shed.
  // shed_hold_ms 0 = never shed.
  int index_shed_refresh_ms = 4000;
  int shed_hold_ms = 5000;
  // The published component frames (api/layout_publisher.h) are solved at
  // most this often (ms), and only when a reader asks for newer ones.
  // 0 = none published: every query solves its regions and its anchor's
  // component, every export its components (the side-by-side baseline).
  int layout_refresh_ms = 1000;
  // While the map sheds, at most this often (ms; not below
  // layout_refresh_ms).
  int layout_shed_refresh_ms = 4000;
  storage::MapStoreOptions store;
  // Called on the commit's thread, before the answer, with each committed
  // request's stages (the service's metrics: oltsm_frame_stage_seconds).
  // Must not block. Empty: not measured.
  std::function<void(const std::string& map, const FrameStages& stages)> on_stages;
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
  // The published component frames that localization answers and exports
  // are placed in (they may trail the snapshot). Thread-safe.
  LayoutPublisher& layout() { return *layout_; }
  // Whether the walk index readers localize against holds every change of
  // the frames mapped so far (it trails them by up to index_refresh_ms, more
  // on a busy machine: its thread runs at nice +10). Thread-safe.
  bool index_current() const { return maintainer_->current(); }

  // Admission by sojourn for a request of frames about to be parsed
  // (options.admission; ok when it is off): Unavailable with Retry-After
  // for the share p of offers it refuses. Asked before the body is parsed,
  // so a refusal past capacity costs little; SubmitFrames does not ask
  // again. Thread-safe.
  core::Status Offer();
  // What admission does (for /metrics): the share p of offers it refuses
  // now, the offers it refused since the map was opened, the delay d_q
  // it last saw and the frames queued for the strand.
  // Thread-safe.
  double admission_refuse_fraction() { return admission_.RefuseFractionAt(std::chrono::steady_clock::now()); }
  std::uint64_t admission_refused() const { return admission_refused_.load(std::memory_order_relaxed); }
  // Whether the map sheds its background work now (MapRuntimeOptions::
  // shed_hold_ms), and how often it began to since it was opened.
  bool shedding() const { return shedding_.load(std::memory_order_relaxed); }
  std::uint64_t shed_episodes() const { return shed_entered_.load(std::memory_order_relaxed); }
  double admission_delay_ms() const { return admission_.last_delay_ms(); }
  std::size_t queued_frames() const;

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
  // A sign of overload: a frame refused past capacity, or admission's delay
  // over target two intervals in a row (any thread).
  void NoteOverload();
  // Strand: whether the map sheds as of now (within shed_hold_ms of the last
  // sign of overload), passed on to the mapper.
  void UpdateShedding();
  void Publish(std::shared_ptr<MapSnapshot> snapshot);
  // The maintainer's newest index replaces the published one (any thread).
  void PublishIndex(std::shared_ptr<const core::WalkIndex> index);
  // The maintainer's initial index for the first snapshot (Open).
  void AttachIndex(MapSnapshot& snapshot);
  // Strand only: the view of one robot from its session (a robot with
  // frames applied but no session: LOST); robots_ from every robot's
  // (O(robots of the map): at Open, after an edit or a posted task), or
  // from those of one batch.
  RobotView ViewOf(const std::string& robot_id) const;
  void RebuildRobots();
  void UpdateRobots(const std::map<std::string, storage::RobotRecord>& batch_robots);

  const storage::MapRecord record_;
  const MapRuntimeOptions options_;
  EventHub events_;
  std::unique_ptr<storage::MapStore> store_;

  // Strand state: touched only by the strand thread.
  std::unique_ptr<core::Mapper> mapper_;
  // The walk index, on a thread of its own; it publishes copies that readers
  // and the mapper's loop closure (when on) share.
  std::unique_ptr<IndexMaintainer> maintainer_;
  // The component frames, solved on a thread of their own from snapshots.
  std::unique_ptr<LayoutPublisher> layout_;
  // With loop closure: the thread answering its queries (owned by mapper_).
  PlaceWorker* place_worker_ = nullptr;
  // When the maintainer wants the graph next though the strand is idle.
  std::optional<std::chrono::steady_clock::time_point> index_due_;  // strand only
  std::uint64_t index_generation_ = 0;                  // strand only
  std::chrono::steady_clock::time_point snapshot_taken_at_;  // strand only
  struct RobotSeq {
    std::string boot_id;
    std::int64_t applied_seq = -1;
    core::Stamp last_seen{};  // applied_ only: the stamp of its last frame applied
  };
  std::map<std::string, RobotSeq> applied_;
  // The robots the next snapshot shares (strand only), and whether a task
  // posted to the strand may have changed any session since they were set.
  RobotTable robots_;
  bool robots_stale_ = true;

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

  mutable std::mutex queue_mutex_;  // guards queue_, queued_frames_, closing_
  std::condition_variable queue_cv_;
  struct StrandTask {
    std::function<void()> run;
    std::chrono::steady_clock::time_point queued;
  };
  std::deque<StrandTask> queue_;
  std::size_t queued_frames_ = 0;
  bool closing_ = false;
  // Strand time per frame (µs), an exponential average over batches.
  double frame_cost_us_ = 500.0;
  SojournAdmission admission_;
  std::atomic<std::uint64_t> admission_refused_{0};
  std::string admission_refusal_;  // Offer's problem detail
  // The last sign of overload (steady-clock ticks; I/O threads and the
  // commit callbacks write it), and whether the map sheds (the strand writes
  // it, /metrics reads it).
  std::atomic<std::int64_t> last_overload_{std::numeric_limits<std::int64_t>::min()};
  std::atomic<bool> shedding_{false};
  std::atomic<std::uint64_t> shed_entered_{0};  // times shedding began
  std::thread strand_;

  std::shared_ptr<const MapSnapshot> snapshot_;  // std::atomic_load / atomic_store
  std::int64_t published_revision_ = 0;          // guarded by publish_mutex_
  std::uint64_t published_index_generation_ = 0;  // guarded by publish_mutex_
  std::shared_ptr<const core::WalkIndex> published_index_;  // guarded by publish_mutex_
  std::mutex publish_mutex_;
};

}  // namespace oltsm::api
