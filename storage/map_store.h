#pragma once
// One map's SQLite file (DESIGN §6): load the long-term graph, apply mapping
// results with group commit, read pages and stats, take online snapshots.
//
// Threads and connections (docs/STORAGE.md):
//   - one writer thread owns the write connection (WAL, wal_autocheckpoint =
//     0, journal_size_limit) and commits whatever is queued as soon as the
//     previous commit's WAL sync has returned (or group_commit_window_us after
//     the oldest queued batch while that sync still runs);
//   - with pipelined_sync (the default for Durability::kFull) one sync thread
//     fsyncs the WAL (through the VFS) for every commit that returned since
//     its last sync, while the writer already builds the next transaction;
//     each batch's callback runs after the sync that covers its COMMIT;
//   - one checkpointer thread with its own connection runs PASSIVE checkpoints
//     after commits, off the commit path, and TRUNCATE when the map is idle;
//   - one read connection (guarded by a mutex) for Load, Stats, NodesByClass
//     and Snapshot; WAL lets it read the last committed state while the
//     writer's transaction is open.
//   - with the redo log (MapStoreOptions::redo_log, storage/redo_log.h) the
//     writer appends each group to the log instead of committing it, the
//     sync thread syncs the log, and a folder thread commits acknowledged
//     groups to the file on the writer connection; "COMMIT" in the rules
//     below is then the record's append and "WAL sync" the log's sync.
//
// Data-loss rules: a batch is acknowledged (done(Ok, revision)) only after
// the COMMIT holding it returned SQLITE_OK and the WAL holding that COMMIT
// was fsynced (by SQLite inside COMMIT with synchronous = FULL, or by the sync
// thread after it); after any failed transaction or WAL sync the
// store is read-only (every later write fails with Unavailable and a
// retry-after) and nothing is retried; a restart (Open + Load) reloads the
// committed state from disk.

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/graph.h"
#include "core/graph_delta.h"
#include "core/ids.h"
#include "core/status.h"
#include "storage/write_batch.h"

namespace oltsm::storage {

struct LoadedMap {
  core::Graph graph;
  std::vector<RobotRecord> robots;        // ordered by robot_id
  std::int64_t revision = 0;              // 0 for a map never written
  std::vector<std::string> class_table;   // index = ClassId
  std::vector<LayoutRecord> layouts;      // ordered by component
};

struct MapStats {
  std::map<std::string, std::int64_t> nodes_by_class_and_state;  // key "door/active", "door/retired"
  std::int64_t nodes = 0;
  std::int64_t edges = 0;
  std::int64_t aliases = 0;
  std::int64_t robots = 0;
  std::int64_t revision = 0;
  std::int64_t file_bytes = 0;  // the main database file
  std::int64_t wal_bytes = 0;   // its -wal file (0 if absent)
  std::int64_t redo_bytes = 0;  // its redo log files (0 without the redo log)
};

// Never renumber: maps to PRAGMA synchronous = FULL / NORMAL / OFF. kFull
// means "acknowledged only once fsynced"; with pipelined_sync the writer
// connection runs NORMAL and the store fsyncs the WAL itself before the
// acknowledgement (docs/STORAGE.md), which is what FULL does in WAL mode.
enum class Durability { kFull, kNormal, kOff };

// Timings of one transaction, for benchmarks and metrics (milliseconds,
// steady clock).
// With the redo log, "transaction" below is the log record and COMMIT its
// append; folds are not reported here.
struct CommitInfo {
  int batches = 0;               // batches in the transaction
  std::int64_t revision = 0;     // the revision it committed
  double queue_ms = 0;           // oldest batch: queued -> BEGIN
  double write_ms = 0;           // BEGIN -> COMMIT called (rows written)
  double commit_ms = 0;          // the COMMIT call (with FULL, SQLite's fsync is inside)
  double sync_wait_ms = 0;       // pipelined: COMMIT returned -> our WAL sync began
  double sync_ms = 0;            // pipelined: the WAL sync that covers it (0 otherwise)
  int commits_per_sync = 0;      // pipelined: commits that sync covered (0 otherwise)
  std::int64_t wal_bytes = 0;    // the -wal file's size after the COMMIT
};

struct MapStoreOptions {
  Durability durability = Durability::kFull;
  // Without pipelined_sync: a transaction waits this long after its first
  // batch was queued for more batches to join it (0 = commit whatever is
  // queued at once). With pipelined_sync: a batch that finds no WAL sync
  // running commits at once; while a sync runs, queued batches are committed
  // when the sync returns or this long after the oldest was queued,
  // whichever is first (so they are ready for the next sync).
  int group_commit_window_us = 2000;
  // Durability::kFull only: the writer connection runs synchronous = NORMAL
  // and a sync thread fsyncs the WAL file (through the same VFS, so fault
  // shims see it) once per group of commits, acknowledging only after it
  // returned; the next transaction is written while the fsync runs. false =
  // synchronous = FULL, one fsync inside every COMMIT on the writer thread.
  bool pipelined_sync = true;
  // Most batches in one transaction.
  int max_batches_per_commit = 1024;
  // Bytes the WAL is truncated to when it is reset (PRAGMA journal_size_limit).
  std::int64_t journal_size_limit = 64ll << 20;
  // The checkpointer runs a PASSIVE checkpoint after a commit once the WAL
  // holds at least this many bytes (0 = after every commit). Fewer
  // checkpoints mean fewer fsyncs competing with the commits' own, and a
  // page the fleet rewrites many times is copied to the file once per
  // checkpoint: at 32 robots × 30 frames/s the disk took 105 MB/s at 4 MiB,
  // 66 at 16 (docs/STORAGE.md "Write volume"). Recovery after a crash reads
  // at most about this much WAL.
  std::int64_t checkpoint_wal_bytes = 16ll << 20;
  // Idle time after the last commit before the checkpointer runs TRUNCATE.
  int idle_truncate_ms = 200;
  // The redo log (storage/redo_log.h, docs/STORAGE.md "Redo log"): a batch
  // is acknowledged once its encoded rows are appended to the log and synced
  // (Durability decides the sync as it does the WAL's); the folder thread
  // applies the acknowledged batches to the map file in one transaction at
  // most every fold_interval_ms (at once when a reader — Load, Stats,
  // NodesByClass, Snapshot — waits for them). false = every group of batches
  // is one SQLite transaction on the writer thread, acknowledged after it.
  bool redo_log = true;
  int fold_interval_ms = 1000;
  // While the map is past its capacity (SetBusy(true)), the folder rests
  // after every this many µs of work as long as the work took. A fold — a
  // second of the map's batches, at 2,300 frames/s about 20 ms of CPU (a
  // tenth of a second before a fold wrote each row's last state only) —
  // then takes at most half a core, never more than this of it at a time,
  // and the request threads woken on its core do not wait behind it. Not
  // busy, each fold runs in one go. 0 = in one go always.
  int busy_fold_slice_us = 1000;
  // The log file appended to switches once it holds this many bytes and the
  // other is empty (a fold empties a file whose records it holds).
  std::int64_t redo_rotate_bytes = 8ll << 20;
  // Most acknowledged records waiting for a fold: past it, acknowledgements
  // wait for the folder (the map's admission then sees the delay), so a
  // folder that cannot keep up does not grow memory without bound.
  int max_fold_backlog = 5000;
  // Syncs while the map is past its capacity (SetBusy(true); the map's
  // runtime sets it while it sheds): the sync thread starts a sync at most
  // once per this many µs, so that one fsync covers the batches of several
  // requests. On this 2-vCPU guest an fsync costs 27–64 µs of CPU and two
  // context switches, and without the wait the syncs follow the frames
  // one for one or two (1,340 syncs/s at 1,700 frames/s): 3 ms let the same
  // machine admit 16–26 % more frames past capacity (docs/PERFORMANCE.md
  // "Twenty-fourth session"). A batch waits at most this long more for its
  // sync; not busy, a sync starts as soon as there is something to sync.
  // Busy, with the redo log, the writer also appends every batch at once
  // instead of holding it for group_commit_window_us while a sync runs:
  // the interval does the grouping (a WAL commit, which writes whole pages,
  // still waits for the window).
  // Applies to the redo log's and the pipelined WAL's sync. 0 = never wait.
  int busy_sync_interval_us = 3000;
  // SQLite VFS to open every connection with ("" = default); tests plug a
  // fault-injecting VFS in here.
  std::string vfs_name;
  // Called after every successful commit, once its batches' callbacks ran,
  // on the thread that ran them. Must be cheap and must not call back into
  // the store. Empty = none.
  std::function<void(const CommitInfo&)> commit_observer;
};

// Thread-safe: every public method may be called from any thread.
class MapStore {
 public:
  // Opens (creating if needed) the map file at `path`, migrates it and
  // starts the writer and checkpointer threads. FailedPrecondition if the file
  // is newer than this binary or not a map file; Internal on I/O errors.
  static core::Result<std::unique_ptr<MapStore>> Open(const std::string& path, MapStoreOptions options = {});
  // Close()s.
  ~MapStore();
  MapStore(const MapStore&) = delete;
  MapStore& operator=(const MapStore&) = delete;

  // Reads the whole committed map (graph with aliases, robots, revision,
  // class table, layouts). DataLoss if rows contradict each other (an edge
  // to a missing node, ...).
  core::Result<LoadedMap> Load() const;

  // Commits all `batches` in one transaction (which may also hold batches
  // submitted concurrently) and bumps the revision once for that
  // transaction; returns the new revision. Blocks until the COMMIT returned.
  // InvalidArgument (nothing written) for a malformed batch: ids not > 0,
  // an edge or alias joining an id to itself, a node of a class outside the
  // class table, a new class already in it. An edge given with i > j is
  // stored flipped (d negated). Unavailable (with retry-after) when read-only
  // or closed. Endpoints are not checked against the nodes: deltas come from
  // a core::Graph, and Load reports DataLoss for an edge to a missing node.
  core::Result<std::int64_t> Apply(const std::vector<WriteBatch>& batches);

  // Group commit: queues `batch`; `done(status, revision)` runs on one of
  // the store's threads (the writer, or the sync thread with pipelined_sync)
  // after the COMMIT that holds the batch returned and was fsynced (Ok and
  // the new revision), or when the batch is rejected (InvalidArgument,
  // nothing written) or its transaction or WAL sync failed (Unavailable; the
  // store is then read-only). Callbacks of successful commits run in commit
  // order, one at a time; a slow `done` delays later acknowledgements (not
  // the next transaction, with pipelined_sync). After Close(), `done` runs at
  // once on the caller's thread with Unavailable. `done` must not call back
  // into this MapStore's Apply/Close (it would deadlock the store); Submit
  // from `done` is fine.
  void Submit(WriteBatch batch, std::function<void(core::Status, std::int64_t revision)> done);

  // Submit, with what of the batch's time in the store was the disk's:
  // admission by sojourn (api/admission.h) discounts it, so its target does
  // not depend on how fast the disk syncs. Zero unless the commit succeeded.
  struct DiskWait {
    double held_ms = 0;  // held back while a WAL sync ran (or for the group window)
    double sync_ms = 0;  // then: waiting for and in the WAL sync (pipelined), or the COMMIT with its fsync
    // When the batch was durable (the sync, or the COMMIT, returned): its
    // callback may run later, after those of earlier batches of the sync.
    std::chrono::steady_clock::time_point durable_at{};
    double total_ms() const { return held_ms + sync_ms; }
  };
  using TimedDone = std::function<void(core::Status, std::int64_t revision, const DiskWait& disk)>;
  void SubmitTimed(WriteBatch batch, TimedDone done);

  // True after a failed transaction: writes are refused until a restart.
  bool read_only() const;
  // Whether the map is past its capacity: see
  // MapStoreOptions::busy_sync_interval_us and busy_fold_slice_us (with
  // both 0, never busy). Any thread; false by default.
  void SetBusy(bool busy);
  bool busy() const;
  // The revision of the last acknowledged commit. Without the redo log and
  // with pipelined_sync, Load/Stats/NodesByClass may already see the next
  // commit(s) while their WAL sync runs (at most the commits of one sync
  // ahead); with the redo log they see what was folded, which is only
  // acknowledged batches, and at least those acknowledged before the call.
  std::int64_t revision() const;

  // The folder's progress (with the redo log): the last revision folded into
  // the map file, how often and how long it rested while busy
  // (busy_fold_slice_us), and how many row writes its folds left out
  // because a later batch of the same fold wrote the row again (a fold is
  // one transaction: only a row's last write is applied).
  struct FoldProgress {
    std::int64_t folded_revision = 0;
    std::int64_t rests = 0;
    double rested_ms = 0;
    std::int64_t coalesced = 0;
  };
  FoldProgress fold_progress() const;

  // Online snapshot of the committed state to `dest_path`: VACUUM INTO
  // dest_path + ".tmp", fsync of that file, rename over dest_path, fsync of
  // its directory. The copy is a compact, self-contained map file.
  core::Status Snapshot(const std::string& dest_path) const;

  // Counts by class and state, totals, file and WAL bytes.
  core::Result<MapStats> Stats() const;

  // Live nodes with id > `after`, ordered by id, of `class_id` and `state`
  // when given, at most `limit` (1..10000, else InvalidArgument). The last
  // id returned is the cursor of the next page: stable under inserts.
  core::Result<std::vector<core::Node>> NodesByClass(std::optional<core::ClassId> class_id,
                                                     std::optional<core::NodeState> state, core::NodeId after,
                                                     int limit) const;

  // Stops taking batches, commits everything queued, joins the threads,
  // checkpoints with TRUNCATE (the -wal file is left empty) and closes the
  // connections. Idempotent.
  void Close();

  const std::string& path() const;

 private:
  struct Impl;
  explicit MapStore(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace oltsm::storage
