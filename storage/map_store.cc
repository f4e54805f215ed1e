#include "storage/map_store.h"

#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <unordered_map>
#include <utility>

#include "storage/batch_codec.h"
#include "storage/migrations.h"
#include "storage/redo_log.h"
#include "storage/sqlite_util.h"
#include "storage/thread_role.h"

namespace oltsm::storage {
namespace {

using Clock = std::chrono::steady_clock;
using Done = MapStore::TimedDone;
using DiskWait = MapStore::DiskWait;

// Retry hint sent with Unavailable once the map is read-only: a restart is
// what brings it back, which takes seconds.
constexpr int kReadOnlyRetryAfterMs = 5000;

// One Submit (one batch) or one Apply (its batches, never split across
// transactions).
struct Job {
  std::vector<WriteBatch> batches;
  Done done;
  Clock::time_point queued;
  double disk_mark_ms = 0;  // the writer's disk clock when it was queued
  double held_ms = 0;       // queued while the writer waited on the disk (DiskWait::held_ms)
};

const char* SynchronousPragma(Durability d) {
  switch (d) {
    case Durability::kFull:
      return "PRAGMA synchronous = FULL";
    case Durability::kNormal:
      return "PRAGMA synchronous = NORMAL";
    case Durability::kOff:
      return "PRAGMA synchronous = OFF";
  }
  return "PRAGMA synchronous = FULL";
}

std::int64_t FileBytes(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return 0;
  return static_cast<std::int64_t>(st.st_size);
}

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

const char* StateName(std::int64_t state) { return state == 1 ? "retired" : "active"; }

constexpr const char* kNodeColumns =
    "id, class_id, colour, mean_score, observations, first_seen_sec, first_seen_nanosec, last_seen_sec, "
    "last_seen_nanosec, first_robot, last_robot, existence_belief, miss_passes, miss_sessions, state, extra_json";

// Reads a row selected with kNodeColumns.
core::Node NodeFromRow(const Stmt& q) {
  core::Node n;
  n.id = core::NodeId{q.Int(0)};
  n.class_id = core::ClassId{static_cast<std::int32_t>(q.Int(1))};
  n.colour = q.Text(2);
  n.mean_score = q.Double(3);
  n.observations = q.Int(4);
  n.first_seen = core::Stamp{q.Int(5), static_cast<std::uint32_t>(q.Int(6))};
  n.last_seen = core::Stamp{q.Int(7), static_cast<std::uint32_t>(q.Int(8))};
  n.first_robot = q.Text(9);
  n.last_robot = q.Text(10);
  n.existence_belief = q.Double(11);
  n.miss_passes = q.Int(12);
  n.miss_sessions = q.Int(13);
  n.state = q.Int(14) == 1 ? core::NodeState::kRetired : core::NodeState::kActive;
  n.extra_json = q.Text(15);
  return n;
}

}  // namespace

struct MapStore::Impl {
  std::string path;
  MapStoreOptions options;

  // Connections. writer_db: the writer thread only (and Close after the join).
  // ckpt_db: the checkpointer thread only. read_db: under read_mutex.
  sqlite3* writer_db = nullptr;
  sqlite3* ckpt_db = nullptr;
  mutable std::mutex read_mutex;  // guards read_db
  sqlite3* read_db = nullptr;

  // Writer-thread state: prepared statements (the folder's with the redo
  // log) and the class table as committed (as appended, with the redo log).
  Stmt update_node, upsert_node, upsert_edge, delete_edge, upsert_alias, delete_node, delete_edges_i, delete_edges_j,
      upsert_robot, insert_class, upsert_layout, delete_layout, bump_revision, set_revision;
  std::set<std::string> class_names;
  std::int64_t class_count = 0;

  // Redo log (options.redo_log). The writer appends; the sync thread (or
  // the writer) hands each synced record's batches to the folder.
  std::unique_ptr<RedoLog> redo;
  std::int64_t appended_revision = 0;  // writer thread: the last record's revision
  std::string redo_payload;            // writer thread: the record being encoded
  std::int64_t fold_class_count = 0;   // folder thread: the class table as folded
  std::mutex fold_mutex;  // guards fold_queue, folded_revision, fold_wanted, fold_stop, fold_failed, fold_rest*
  std::condition_variable fold_cv;       // to the folder: work, a reader waiting, stop
  std::condition_variable folded_cv;     // to readers: a fold ended
  struct Acked {
    std::int64_t revision;
    std::vector<WriteBatch> batches;
    Clock::time_point at;
  };
  std::deque<Acked> fold_queue;
  std::int64_t folded_revision = 0;  // in the map file (durably, with kFull)
  std::int64_t fold_wanted = 0;      // a reader waits for this revision
  std::int64_t fold_rests = 0;       // rests while busy (Rest), and their time
  double fold_rested_ms = 0;
  std::int64_t fold_coalesced = 0;   // row writes a fold left out: a later batch of it wrote the row again
  bool fold_stop = false;
  bool fold_failed = false;
  std::thread folder;

  std::mutex queue_mutex;  // guards queue, queued_batches, closing
  std::condition_variable queue_cv;
  std::deque<Job> queue;
  std::size_t queued_batches = 0;
  bool closing = false;

  // A transaction's outcome on its way to the callbacks: written (COMMIT
  // returned; acknowledged once the WAL is synced) or an error for its jobs.
  struct Committed {
    std::vector<Job> jobs;
    core::Status status;  // !written: what the jobs are answered
    bool written = false;
    Clock::time_point committed;
    Clock::time_point synced;     // pipelined: the WAL sync that covers it returned
    sqlite3_file* wal = nullptr;  // the writer connection's WAL handle, or the redo log file appended to
    CommitInfo info;
    // Redo log: the record's batches, folded once it is synced.
    std::vector<WriteBatch> redo_batches;
  };

  // Pipelined sync (options.pipelined_sync with Durability::kFull).
  bool pipelined = false;
  std::size_t unsynced = 0;  // handed to the sync thread, not yet answered; guarded by queue_mutex
  // The writer holds batches back until the running sync returns (guarded
  // by queue_mutex): only then does a sync's end need to wake it. Woken
  // after every sync, it woke for nothing at nominal load, where the next
  // batch had not come yet: two futex calls and a context switch a request.
  bool writer_awaits_sync = false;
  // The writer's disk clock (guarded by queue_mutex): the time it has spent
  // waiting on the disk — holding batches back for a WAL sync or the group
  // window, and, serial, in COMMIT with its fsync. A batch's DiskWait::held_ms
  // is how far it advanced while the batch was queued.
  double disk_clock_ms = 0;
  std::optional<Clock::time_point> disk_since;  // a wait on the disk in progress
  double DiskClock(Clock::time_point now) const {
    return disk_clock_ms + (disk_since ? Ms(now - *disk_since) : 0.0);
  }
  void DiskWaitBegins(Clock::time_point now) { disk_since = now; }
  void DiskWaitEnds(Clock::time_point now) {
    disk_clock_ms = DiskClock(now);
    disk_since.reset();
  }
  std::mutex sync_mutex;     // guards sync_queue, sync_stop
  std::condition_variable sync_cv;
  std::vector<Committed> sync_queue;
  bool sync_stop = false;

  std::mutex ckpt_mutex;  // guards commits, ckpt_stop
  std::condition_variable ckpt_cv;
  std::uint64_t commits = 0;
  bool ckpt_stop = false;

  // Frames in the WAL since its last restart, from the writer's wal hook
  // (what decides a checkpoint: the -wal file keeps its size after a
  // restart, so its size says nothing), and the page size.
  std::atomic<std::int64_t> wal_frames{0};
  std::int64_t page_size = 4096;

  std::atomic<bool> read_only{false};
  std::atomic<bool> busy{false};  // SetBusy; read by the sync thread
  std::atomic<std::int64_t> revision{0};

  std::mutex close_mutex;  // serializes Close
  bool closed = false;
  std::thread writer;
  std::thread syncer;
  std::thread checkpointer;

  ~Impl() {
    sqlite3_close_v2(writer_db);
    sqlite3_close_v2(ckpt_db);
    sqlite3_close_v2(read_db);
  }

  core::Status Prepare();
  void Enqueue(Job job);
  void WriterLoop();
  void CommitGroup(std::vector<Job>& jobs);
  // Checks `batches` against the class table (`class_count_io`, `names_io`),
  // and on success adds their new classes to both. `names_io` is written
  // only when `adds_classes`.
  core::Status Validate(const std::vector<WriteBatch>& batches, std::int64_t& class_count_io,
                        std::set<std::string>& names_io, bool adds_classes) const;
  // Writes one batch's rows; new classes take ids from `next_class`, and
  // are added to `names` when given.
  // A fold is one transaction: a row that several of its batches write
  // needs only the last of those writes, since each writes the row's whole
  // state or deletes it. The plan holds every row's key with the position
  // of its last write; a first pass over the fold's batches notes them, the
  // second writes only the last of each, in the batches' order (so a write
  // still comes before or after a merge's deletions as it did).
  struct FoldPlan {
    std::unordered_map<std::int64_t, std::uint64_t> nodes;
    std::map<std::pair<std::int64_t, std::int64_t>, std::uint64_t> edges;  // (i, j), i < j
    std::unordered_map<std::string, std::uint64_t> robots;
    std::unordered_map<std::int64_t, std::uint64_t> layouts;
    bool noting = true;
    std::uint64_t position = 0;
    std::int64_t skipped = 0;  // writes left out while writing
    // The next row write, of `key`: noting, records it and returns false;
    // writing, returns whether it is the key's last.
    template <class Map, class Key>
    bool Last(Map& map, const Key& key) {
      ++position;
      if (noting) {
        map[key] = position;
        return false;
      }
      const bool last = map.at(key) == position;
      if (!last) ++skipped;
      return last;
    }
  };
  // With `plan`: noting (no SQL) or writing only each row's last write.
  core::Status WriteOne(const WriteBatch& b, std::int64_t& next_class, std::set<std::string>* names,
                        FoldPlan* plan = nullptr);
  // Redo log: appends the accepted jobs' batches as one record.
  void AppendGroup(std::vector<Job>& accepted, std::size_t batches, Clock::time_point begin,
                   Clock::time_point oldest, std::int64_t class_count_after, std::set<std::string>* names_after);
  // Applies `records` to the map file in one transaction that also sets the
  // revision to the last one's.
  // `paced`: resting after every MapStoreOptions::busy_fold_slice_us of work
  // while the store is busy (the folder thread; recovery folds in one go).
  core::Status Fold(const std::vector<Acked>& records, std::set<std::string>* names, bool paced = false);
  // The rest after a slice of `worked`: until it has passed, or the store
  // stops, or a reader waits for the fold (then false: no more rests).
  bool Rest(std::chrono::steady_clock::duration worked);
  void FolderLoop();
  // Returns once every batch acknowledged before the call is in the map file
  // (or folding failed, or the store closed).
  void FoldNow();
  static Committed Outcome(std::vector<Job> jobs, core::Status status);
  // Answers `c` now (not pipelined) or hands it to the sync thread, which
  // answers every outcome in the order it was handed over.
  void Answer(Committed c);
  // Runs `c`'s callbacks: Ok and its revision if written and `status` ok.
  void Finish(Committed& c, const core::Status& status);
  void SyncLoop();
  void CheckpointLoop();
};

core::Status MapStore::Impl::Prepare() {
  auto prep = [&](Stmt& s, const char* sql) -> core::Status {
    auto r = Stmt::Prepare(writer_db, sql, true);
    if (!r.ok()) return r.status();
    s = std::move(*r);
    return core::Status::Ok();
  };
  // An observed node's row changes in place; the columns of nodes_by_class
  // are left out of the SET, so that SQLite does not rewrite the node's index
  // entry (it rewrites an index whose columns a statement sets, whatever the
  // values). The row matches only while its class and state are the same;
  // otherwise (a new node, a retired one) the upsert below writes it whole.
  OLTSM_RETURN_IF_ERROR(prep(update_node,
                             "UPDATE nodes SET colour = ?3, mean_score = ?4, observations = ?5, first_seen_sec = ?6, "
                             "first_seen_nanosec = ?7, last_seen_sec = ?8, last_seen_nanosec = ?9, first_robot = ?10, "
                             "last_robot = ?11, existence_belief = ?12, miss_passes = ?13, miss_sessions = ?14, "
                             "extra_json = ?16 WHERE id = ?1 AND class_id = ?2 AND state = ?15"));
  OLTSM_RETURN_IF_ERROR(prep(upsert_node,
                             "INSERT INTO nodes (id, class_id, colour, mean_score, observations, first_seen_sec, "
                             "first_seen_nanosec, last_seen_sec, last_seen_nanosec, first_robot, last_robot, "
                             "existence_belief, miss_passes, miss_sessions, state, extra_json) VALUES "
                             "(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16) "
                             "ON CONFLICT (id) DO UPDATE SET class_id = excluded.class_id, colour = excluded.colour, "
                             "mean_score = excluded.mean_score, observations = excluded.observations, "
                             "first_seen_sec = excluded.first_seen_sec, first_seen_nanosec = "
                             "excluded.first_seen_nanosec, last_seen_sec = excluded.last_seen_sec, "
                             "last_seen_nanosec = excluded.last_seen_nanosec, first_robot = excluded.first_robot, "
                             "last_robot = excluded.last_robot, existence_belief = excluded.existence_belief, "
                             "miss_passes = excluded.miss_passes, miss_sessions = excluded.miss_sessions, "
                             "state = excluded.state, extra_json = excluded.extra_json"));
  OLTSM_RETURN_IF_ERROR(prep(upsert_edge,
                             "INSERT INTO edges (i, j, dx, dy, dz, cov_xx, cov_xy, cov_xz, cov_yy, cov_yz, cov_zz, "
                             "n_obs, rejected) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13) "
                             "ON CONFLICT (i, j) DO UPDATE SET dx = excluded.dx, dy = excluded.dy, dz = excluded.dz, "
                             "cov_xx = excluded.cov_xx, cov_xy = excluded.cov_xy, cov_xz = excluded.cov_xz, "
                             "cov_yy = excluded.cov_yy, cov_yz = excluded.cov_yz, cov_zz = excluded.cov_zz, "
                             "n_obs = excluded.n_obs, rejected = excluded.rejected"));
  OLTSM_RETURN_IF_ERROR(prep(delete_edge, "DELETE FROM edges WHERE i = ?1 AND j = ?2"));
  OLTSM_RETURN_IF_ERROR(
      prep(upsert_alias,
           "INSERT INTO node_aliases (alias, survivor) VALUES (?1, ?2) "
           "ON CONFLICT (alias) DO UPDATE SET survivor = excluded.survivor"));
  OLTSM_RETURN_IF_ERROR(prep(delete_node, "DELETE FROM nodes WHERE id = ?1"));
  OLTSM_RETURN_IF_ERROR(prep(delete_edges_i, "DELETE FROM edges WHERE i = ?1"));
  OLTSM_RETURN_IF_ERROR(prep(delete_edges_j, "DELETE FROM edges WHERE j = ?1"));
  OLTSM_RETURN_IF_ERROR(prep(upsert_robot,
                             "INSERT INTO robots (robot_id, boot_id, last_seq, session_state, last_seen_sec, "
                             "last_seen_nanosec, pose_json) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7) "
                             "ON CONFLICT (robot_id) DO UPDATE SET boot_id = excluded.boot_id, "
                             "last_seq = excluded.last_seq, session_state = excluded.session_state, "
                             "last_seen_sec = excluded.last_seen_sec, last_seen_nanosec = excluded.last_seen_nanosec, "
                             "pose_json = excluded.pose_json"));
  OLTSM_RETURN_IF_ERROR(prep(insert_class, "INSERT INTO classes (id, name) VALUES (?1, ?2)"));
  OLTSM_RETURN_IF_ERROR(prep(upsert_layout,
                             "INSERT INTO layouts (component, version) VALUES (?1, ?2) "
                             "ON CONFLICT (component) DO UPDATE SET version = excluded.version"));
  OLTSM_RETURN_IF_ERROR(prep(delete_layout, "DELETE FROM layouts WHERE component = ?1"));
  OLTSM_RETURN_IF_ERROR(
      prep(bump_revision, "UPDATE meta SET value = value + 1 WHERE key = 'revision' RETURNING value"));
  OLTSM_RETURN_IF_ERROR(prep(set_revision, "UPDATE meta SET value = ?1 WHERE key = 'revision'"));
  return core::Status::Ok();
}

core::Status MapStore::Impl::Validate(const std::vector<WriteBatch>& batches, std::int64_t& class_count_io,
                                      std::set<std::string>& names_io, bool adds_classes) const {
  std::int64_t count = class_count_io;
  std::set<std::string> names;
  if (adds_classes) names = names_io;
  for (const WriteBatch& b : batches) {
    for (const std::string& c : b.new_classes) {
      if (c.empty()) return core::InvalidArgument("class name is empty", "new_classes");
      if (!names.insert(c).second) return core::InvalidArgument("class '" + c + "' is already in the class table");
      ++count;
    }
    for (const core::Node& n : b.delta.upserted_nodes) {
      if (!n.id.valid()) return core::InvalidArgument("node id must be > 0", "nodes/id");
      if (!n.class_id.valid() || n.class_id.value >= count) {
        return core::InvalidArgument("node " + std::to_string(n.id.value) + " has class " +
                                         std::to_string(n.class_id.value) + " outside the class table",
                                     "nodes/class_id");
      }
    }
    for (const core::Edge& e : b.delta.upserted_edges) {
      if (!e.i.valid() || !e.j.valid() || e.i == e.j) {
        return core::InvalidArgument("edge endpoints must be distinct ids > 0", "edges");
      }
    }
    for (const auto& [a, c] : b.delta.removed_edges) {
      if (!a.valid() || !c.valid() || a == c) return core::InvalidArgument("removed edge ids invalid", "edges");
    }
    for (const auto& [alias, survivor] : b.delta.aliases) {
      if (!alias.valid() || !survivor.valid() || alias == survivor) {
        return core::InvalidArgument("alias and survivor must be distinct ids > 0", "aliases");
      }
    }
    for (const RobotRecord& r : b.robots) {
      if (r.robot_id.empty()) return core::InvalidArgument("robot_id is empty", "robots/robot_id");
    }
    for (const LayoutRecord& l : b.layouts) {
      if (l.component.value <= 0 || l.version < 0) return core::InvalidArgument("bad layout record", "layouts");
    }
  }
  class_count_io = count;
  if (adds_classes) names_io = std::move(names);
  return core::Status::Ok();
}

namespace {

// ?1..?16 of update_node and upsert_node: a node's columns in table order.
void BindNode(Stmt& s, const core::Node& n) {
  s.Bind(1, n.id.value);
  s.Bind(2, static_cast<std::int64_t>(n.class_id.value));
  s.Bind(3, n.colour);
  s.Bind(4, n.mean_score);
  s.Bind(5, n.observations);
  s.Bind(6, n.first_seen.sec);
  s.Bind(7, static_cast<std::int64_t>(n.first_seen.nanosec));
  s.Bind(8, n.last_seen.sec);
  s.Bind(9, static_cast<std::int64_t>(n.last_seen.nanosec));
  s.Bind(10, n.first_robot);
  s.Bind(11, n.last_robot);
  s.Bind(12, n.existence_belief);
  s.Bind(13, n.miss_passes);
  s.Bind(14, n.miss_sessions);
  s.Bind(15, static_cast<int>(n.state));
  s.Bind(16, n.extra_json);
}

}  // namespace

core::Status MapStore::Impl::WriteOne(const WriteBatch& b, std::int64_t& next_class, std::set<std::string>* names,
                                      FoldPlan* plan) {
  sqlite3* db = writer_db;
  // Without a plan every row write of the batch is made; with one (a fold),
  // only the last of each row's.
  const bool noting = plan != nullptr && plan->noting;
  for (const std::string& c : b.new_classes) {
    if (noting) break;
    insert_class.Bind(1, next_class);
    insert_class.Bind(2, c);
    OLTSM_RETURN_IF_ERROR(insert_class.Run(db, "insert class"));
    ++next_class;
    if (names) names->insert(c);
  }
  for (const core::Node& n : b.delta.upserted_nodes) {
    if (plan != nullptr && !plan->Last(plan->nodes, n.id.value)) continue;
    // Pages written per frame (docs/STORAGE.md "Write volume"): in place when
    // only the observation's columns change, the whole row otherwise.
    BindNode(update_node, n);
    OLTSM_RETURN_IF_ERROR(update_node.Run(db, "update node"));
    if (sqlite3_changes(db) > 0) continue;
    BindNode(upsert_node, n);
    OLTSM_RETURN_IF_ERROR(upsert_node.Run(db, "upsert node"));
  }
  for (auto [a, c] : b.delta.removed_edges) {
    if (c < a) std::swap(a, c);
    if (plan != nullptr && !plan->Last(plan->edges, std::make_pair(a.value, c.value))) continue;
    delete_edge.Bind(1, a.value);
    delete_edge.Bind(2, c.value);
    OLTSM_RETURN_IF_ERROR(delete_edge.Run(db, "delete edge"));
  }
  for (const core::Edge& e : b.delta.upserted_edges) {
    // Stored once with i < j; a reversed edge is flipped (the covariance of
    // −d is the covariance of d).
    const bool flip = e.j < e.i;
    const auto key = flip ? std::make_pair(e.j.value, e.i.value) : std::make_pair(e.i.value, e.j.value);
    if (plan != nullptr && !plan->Last(plan->edges, key)) continue;
    const Eigen::Vector3d d = flip ? Eigen::Vector3d(-e.d) : e.d;
    Stmt& s = upsert_edge;
    s.Bind(1, (flip ? e.j : e.i).value);
    s.Bind(2, (flip ? e.i : e.j).value);
    s.Bind(3, d.x());
    s.Bind(4, d.y());
    s.Bind(5, d.z());
    // The covariance is symmetric: its upper triangle is stored.
    s.Bind(6, e.cov(0, 0));
    s.Bind(7, e.cov(0, 1));
    s.Bind(8, e.cov(0, 2));
    s.Bind(9, e.cov(1, 1));
    s.Bind(10, e.cov(1, 2));
    s.Bind(11, e.cov(2, 2));
    s.Bind(12, e.n_obs);
    s.Bind(13, e.rejected);
    OLTSM_RETURN_IF_ERROR(s.Run(db, "upsert edge"));
  }
  for (const auto& [alias, survivor] : b.delta.aliases) {
    if (noting) break;  // always written, in order
    // The merged-away node's row and any edge still naming it go; the
    // survivor's final state is in upserted_nodes / upserted_edges.
    upsert_alias.Bind(1, alias.value);
    upsert_alias.Bind(2, survivor.value);
    OLTSM_RETURN_IF_ERROR(upsert_alias.Run(db, "upsert alias"));
    delete_node.Bind(1, alias.value);
    OLTSM_RETURN_IF_ERROR(delete_node.Run(db, "delete merged node"));
    delete_edges_i.Bind(1, alias.value);
    OLTSM_RETURN_IF_ERROR(delete_edges_i.Run(db, "delete merged node's edges"));
    delete_edges_j.Bind(1, alias.value);
    OLTSM_RETURN_IF_ERROR(delete_edges_j.Run(db, "delete merged node's edges"));
  }
  for (const RobotRecord& r : b.robots) {
    if (plan != nullptr && !plan->Last(plan->robots, r.robot_id)) continue;
    Stmt& s = upsert_robot;
    s.Bind(1, r.robot_id);
    s.Bind(2, r.boot_id);
    s.Bind(3, r.last_seq);
    s.Bind(4, r.session_state);
    s.Bind(5, r.last_seen.sec);
    s.Bind(6, static_cast<std::int64_t>(r.last_seen.nanosec));
    s.Bind(7, r.pose_json);
    OLTSM_RETURN_IF_ERROR(s.Run(db, "upsert robot"));
  }
  for (const LayoutRecord& l : b.layouts) {
    if (plan != nullptr && !plan->Last(plan->layouts, l.component.value)) continue;
    upsert_layout.Bind(1, l.component.value);
    upsert_layout.Bind(2, l.version);
    OLTSM_RETURN_IF_ERROR(upsert_layout.Run(db, "upsert layout"));
  }
  for (const core::ComponentId& c : b.removed_layouts) {
    if (plan != nullptr && !plan->Last(plan->layouts, c.value)) continue;
    delete_layout.Bind(1, c.value);
    OLTSM_RETURN_IF_ERROR(delete_layout.Run(db, "delete layout"));
  }
  return core::Status::Ok();
}

void MapStore::Impl::Enqueue(Job job) {
  job.queued = Clock::now();
  std::unique_lock<std::mutex> lock(queue_mutex);
  job.disk_mark_ms = DiskClock(Clock::now());
  if (closing) {
    lock.unlock();
    if (job.done) job.done(core::Unavailable("map store is closed", kReadOnlyRetryAfterMs), revision.load(), {});
    return;
  }
  const bool was_empty = queue.empty();
  queued_batches += job.batches.size();
  queue.push_back(std::move(job));
  // The writer sleeps on an empty queue or on the group window; it needs a
  // wake-up only to start a window or when the window is full.
  if (was_empty || queued_batches >= static_cast<std::size_t>(options.max_batches_per_commit)) {
    lock.unlock();
    queue_cv.notify_one();
  }
}

void MapStore::Impl::WriterLoop() {
  SetThreadRole("oltsm-writer", ThreadRole::kRequest);
  const auto window = std::chrono::microseconds(options.group_commit_window_us);
  const auto max_batches = static_cast<std::size_t>(std::max(1, options.max_batches_per_commit));
  std::vector<Job> jobs;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(queue_mutex);
      queue_cv.wait(lock, [&] { return closing || !queue.empty(); });
      if (queue.empty()) return;  // closing, drained
      const Clock::time_point deadline = queue.front().queued + window;
      DiskWaitBegins(Clock::now());
      if (pipelined) {
        // Pipelined: the next sync can start only when the running one
        // returned, so commit at once when none runs; while one runs, commit
        // when it returns or at the window, so the batches are in the WAL
        // (ready for the next sync) without one small commit per batch.
        // Busy, with the redo log, at once: the sync thread's interval
        // groups the appends, and a batch held for the window as well could
        // just miss a sync and wait for the next interval too (at 64 × 60,
        // 9–10 % of the frames spent over 5 ms in the sync stage, against
        // 0.5–1.5 % appended at once). A WAL commit writes whole pages, so
        // there the window still groups them.
        while (!closing && queued_batches < max_batches && unsynced > 0 && Clock::now() < deadline &&
               !(redo && busy.load() && options.busy_sync_interval_us > 0)) {
          writer_awaits_sync = true;
          queue_cv.wait_until(lock, deadline);
        }
        writer_awaits_sync = false;
      } else {
        // Group commit: the transaction waits until `window` after its first
        // batch was queued (batches that queued during the previous commit
        // waited already), or until it is full, or until Close.
        while (!closing && queued_batches < max_batches && Clock::now() < deadline) {
          queue_cv.wait_until(lock, deadline);
        }
      }
      DiskWaitEnds(Clock::now());
      std::size_t taken = 0;
      while (!queue.empty() && (jobs.empty() || taken + queue.front().batches.size() <= max_batches)) {
        taken += queue.front().batches.size();
        // Time queued while the writer was busy writing rows is not the disk's.
        queue.front().held_ms = std::max(0.0, disk_clock_ms - queue.front().disk_mark_ms);
        jobs.push_back(std::move(queue.front()));
        queue.pop_front();
      }
      queued_batches -= taken;
    }
    CommitGroup(jobs);
    jobs.clear();
  }
}

void MapStore::Impl::CommitGroup(std::vector<Job>& jobs) {
  if (read_only.load()) {
    Answer(Outcome(std::move(jobs),
                   core::Unavailable("map is read-only after a failed commit; restart the server to reload it",
                                     kReadOnlyRetryAfterMs)));
    return;
  }
  const Clock::time_point begin = Clock::now();
  // Malformed jobs are answered (in order with the others) and leave the
  // transaction. The class-name set is copied only for a group that adds
  // classes, not once per frame.
  std::int64_t count = class_count;
  std::set<std::string> names;
  bool names_copied = false;
  std::vector<Job> accepted;
  accepted.reserve(jobs.size());
  std::size_t batches = 0;
  Clock::time_point oldest = begin;
  for (Job& j : jobs) {
    const bool adds_classes =
        std::any_of(j.batches.begin(), j.batches.end(), [](const WriteBatch& b) { return !b.new_classes.empty(); });
    if (adds_classes && !names_copied) {
      names = class_names;
      names_copied = true;
    }
    core::Status s = Validate(j.batches, count, names_copied ? names : class_names, adds_classes);
    if (!s.ok()) {
      std::vector<Job> one;
      one.push_back(std::move(j));
      Answer(Outcome(std::move(one), std::move(s)));
      continue;
    }
    batches += j.batches.size();
    oldest = std::min(oldest, j.queued);
    accepted.push_back(std::move(j));
  }
  if (accepted.empty()) return;
  if (redo) {
    AppendGroup(accepted, batches, begin, oldest, count, names_copied ? &names : nullptr);
    return;
  }

  const std::int64_t class_count_before = class_count;
  std::set<std::string> class_names_before;
  if (names_copied) class_names_before = class_names;
  std::int64_t new_revision = 0;
  core::Status s = Exec(writer_db, "BEGIN IMMEDIATE");
  for (std::size_t k = 0; s.ok() && k < accepted.size(); ++k) {
    for (const WriteBatch& b : accepted[k].batches) {
      s = WriteOne(b, class_count, &class_names);
      if (!s.ok()) break;
    }
  }
  if (s.ok()) {
    const int rc = bump_revision.Step();
    if (rc == SQLITE_ROW) {
      new_revision = bump_revision.Int(0);
      sqlite3_reset(bump_revision.get());
    } else {
      s = SqliteError(writer_db, rc, "bump revision");
      sqlite3_reset(bump_revision.get());
    }
  }
  const Clock::time_point written = Clock::now();
  if (!pipelined) {
    std::lock_guard<std::mutex> lock(queue_mutex);
    DiskWaitBegins(written);  // serial: the COMMIT fsyncs
  }
  if (s.ok()) s = Exec(writer_db, "COMMIT");
  const Clock::time_point committed = Clock::now();
  if (!pipelined) {
    std::lock_guard<std::mutex> lock(queue_mutex);
    DiskWaitEnds(committed);
  }
  if (!s.ok()) {
    // Never retried and acknowledged: the in-memory graph of the caller has
    // diverged from the file, so the map turns read-only until a restart
    // reloads what the file holds.
    if (!sqlite3_get_autocommit(writer_db)) (void)Exec(writer_db, "ROLLBACK");
    class_count = class_count_before;
    if (names_copied) class_names = std::move(class_names_before);
    read_only.store(true);
    Answer(Outcome(std::move(accepted),
                   core::Unavailable("commit failed, map is now read-only: " + s.message(), kReadOnlyRetryAfterMs)));
    return;
  }
  Committed c;
  c.jobs = std::move(accepted);
  c.written = true;
  c.committed = committed;
  c.info.batches = static_cast<int>(batches);
  c.info.revision = new_revision;
  c.info.queue_ms = Ms(begin - oldest);
  c.info.write_ms = Ms(written - begin);
  c.info.commit_ms = Ms(committed - written);
  if (options.commit_observer) c.info.wal_bytes = FileBytes(path + "-wal");
  if (pipelined) {
    // The WAL's file handle of the writer connection: the sync thread
    // fsyncs it through the VFS (what SQLite does inside COMMIT with FULL).
    if (sqlite3_file_control(writer_db, "main", SQLITE_FCNTL_JOURNAL_POINTER, &c.wal) != SQLITE_OK) c.wal = nullptr;
  }
  Answer(std::move(c));
}

void MapStore::Impl::AppendGroup(std::vector<Job>& accepted, std::size_t batches, Clock::time_point begin,
                                 Clock::time_point oldest, std::int64_t class_count_after,
                                 std::set<std::string>* names_after) {
  std::vector<WriteBatch> all;
  all.reserve(batches);
  for (Job& j : accepted) {
    for (WriteBatch& b : j.batches) all.push_back(std::move(b));
  }
  std::string& payload = redo_payload;  // reused: no allocation per frame
  payload.clear();
  EncodeBatches(all, payload);
  const std::int64_t rev = appended_revision + 1;
  const Clock::time_point written = Clock::now();
  auto file = redo->Append(rev, payload);
  core::Status s = file.ok() ? core::Status::Ok() : file.status();
  Clock::time_point committed = Clock::now();
  if (s.ok() && !pipelined && options.durability == Durability::kFull) {
    // Serial: the append's own fsync, as COMMIT's with FULL.
    {
      std::lock_guard<std::mutex> lock(queue_mutex);
      DiskWaitBegins(committed);
    }
    const int rc = (*file)->pMethods->xSync(*file, SQLITE_SYNC_NORMAL);
    if (rc != SQLITE_OK) s = core::Internal("sync failed (SQLite error " + std::to_string(rc) + ")");
    committed = Clock::now();
    std::lock_guard<std::mutex> lock(queue_mutex);
    DiskWaitEnds(committed);
  }
  if (!s.ok()) {
    // As after a failed COMMIT: never acknowledged, read-only until a
    // restart (which folds whatever of the log the disk kept).
    read_only.store(true);
    Answer(Outcome(std::move(accepted), core::Unavailable("redo log write failed, map is now read-only: " + s.message(),
                                                          kReadOnlyRetryAfterMs)));
    return;
  }
  appended_revision = rev;
  class_count = class_count_after;
  if (names_after) class_names = std::move(*names_after);
  Committed c;
  c.jobs = std::move(accepted);
  c.written = true;
  c.committed = committed;
  c.wal = *file;
  c.redo_batches = std::move(all);
  c.info.batches = static_cast<int>(batches);
  c.info.revision = rev;
  c.info.queue_ms = Ms(begin - oldest);
  c.info.write_ms = Ms(written - begin);
  c.info.commit_ms = Ms(committed - written);
  if (options.commit_observer) c.info.wal_bytes = redo->bytes();
  Answer(std::move(c));
}

// A fold applies a second of the map's batches: past capacity about 2,300
// frames', 0.1 s of CPU when it wrote every batch's rows (about 20 ms since
// it writes each row's last only: FoldPlan). In one go, a nice-0 thread
// that never blocks, it kept most of a core for tens of milliseconds (29 of
// 30 ms once, in runs of up to 2 ms with little else between them), and the
// request threads woken on that core — I/O, strand, writer, sync — waited
// 2–6 ms behind it once a second (docs/PERFORMANCE.md "Twenty-fifth
// session"). While the map is busy (past its capacity) the folder rests
// after every busy_fold_slice_us of work as long as the work took. The transaction stays open across the
// rests (readers read the WAL's last commit meanwhile, as during any fold);
// a reader waiting for the fold ends them. Not busy, the fold runs in one
// go: at nominal load the rests' wake-ups cost more than they save (p99
// 6.4–7.3 against 6.3–6.9 ms at 32 robots × 30 frames/s).
core::Status MapStore::Impl::Fold(const std::vector<Acked>& records, std::set<std::string>* names, bool paced) {
  if (records.empty()) return core::Status::Ok();
  std::int64_t next_class = fold_class_count;
  const auto slice = std::chrono::microseconds(options.busy_fold_slice_us);
  paced = paced && slice.count() > 0;
  FoldPlan plan;
  for (const Acked& r : records) {
    for (const WriteBatch& b : r.batches) (void)WriteOne(b, next_class, names, &plan);  // notes only: no SQL
  }
  plan.noting = false;
  plan.position = 0;
  core::Status s = Exec(writer_db, "BEGIN IMMEDIATE");
  Clock::time_point slice_start = Clock::now();
  for (const Acked& r : records) {
    for (const WriteBatch& b : r.batches) {
      if (!s.ok()) break;
      s = WriteOne(b, next_class, names, &plan);
      if (!paced) continue;
      const Clock::time_point now = Clock::now();
      if (now - slice_start < slice) continue;
      if (busy.load()) paced = Rest(now - slice_start);
      slice_start = Clock::now();
    }
  }
  if (s.ok()) {
    set_revision.Bind(1, records.back().revision);
    s = set_revision.Run(writer_db, "set revision");
  }
  if (s.ok()) s = Exec(writer_db, "COMMIT");
  if (!s.ok()) {
    if (!sqlite3_get_autocommit(writer_db)) (void)Exec(writer_db, "ROLLBACK");
    return s;
  }
  fold_class_count = next_class;
  {
    std::lock_guard<std::mutex> lock(fold_mutex);
    fold_coalesced += plan.skipped;
  }
  return core::Status::Ok();
}

bool MapStore::Impl::Rest(Clock::duration worked) {
  std::unique_lock<std::mutex> lock(fold_mutex);
  const auto waited_for = [&] { return fold_stop || fold_wanted > folded_revision; };
  if (waited_for()) return false;
  const Clock::time_point start = Clock::now();
  fold_cv.wait_for(lock, worked, waited_for);
  ++fold_rests;
  fold_rested_ms += std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  return !waited_for();
}

void MapStore::Impl::FolderLoop() {
  SetThreadRole("oltsm-fold", ThreadRole::kRequest);
  const auto interval = std::chrono::milliseconds(std::max(0, options.fold_interval_ms));
  std::vector<Acked> take;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(fold_mutex);
      for (;;) {
        if (fold_failed) {
          // What is acknowledged and not folded stays in the log; the next
          // Open folds it.
          fold_cv.wait(lock, [&] { return fold_stop; });
          return;
        }
        if (fold_queue.empty()) {
          if (fold_stop) return;
          fold_cv.wait(lock);
          continue;
        }
        if (fold_stop || fold_wanted > folded_revision) break;
        const Clock::time_point due = fold_queue.front().at + interval;
        if (Clock::now() >= due) break;
        fold_cv.wait_until(lock, due);
      }
      take.assign(std::make_move_iterator(fold_queue.begin()), std::make_move_iterator(fold_queue.end()));
      fold_queue.clear();
    }
    const core::Status s = Fold(take, nullptr, /*paced=*/true);
    const std::int64_t last = take.back().revision;
    take.clear();
    {
      std::lock_guard<std::mutex> lock(fold_mutex);
      if (s.ok()) {
        folded_revision = last;
      } else {
        fold_failed = true;
        read_only.store(true);
      }
    }
    folded_cv.notify_all();
    if (!s.ok()) continue;
    // The fold is durable (its COMMIT synced the WAL with kFull): the log
    // file appended to before it may be emptied.
    redo->Release(last);
    {
      std::lock_guard<std::mutex> lock(ckpt_mutex);
      ++commits;
    }
    ckpt_cv.notify_one();
  }
}

void MapStore::Impl::FoldNow() {
  if (!redo) return;
  const std::int64_t target = revision.load();
  std::unique_lock<std::mutex> lock(fold_mutex);
  if (folded_revision >= target || fold_failed) return;
  fold_wanted = std::max(fold_wanted, target);
  fold_cv.notify_one();
  folded_cv.wait(lock, [&] { return folded_revision >= target || fold_failed; });
}

MapStore::Impl::Committed MapStore::Impl::Outcome(std::vector<Job> jobs, core::Status status) {
  Committed c;
  c.jobs = std::move(jobs);
  c.status = std::move(status);
  return c;
}

void MapStore::Impl::Answer(Committed c) {
  if (!pipelined) {
    Finish(c, c.status);
    return;
  }
  // Everything goes through the sync thread, so answers keep the order of
  // the commits (a failure is not answered before an earlier success).
  {
    std::lock_guard<std::mutex> lock(queue_mutex);
    ++unsynced;
  }
  bool was_empty;
  {
    std::lock_guard<std::mutex> lock(sync_mutex);
    was_empty = sync_queue.empty();
    sync_queue.push_back(std::move(c));
  }
  // The sync thread waits for a first commit only; the later ones of its
  // group (held for the busy interval, or queued during a sync) need no
  // wake-up: it takes them all when it next looks.
  if (was_empty) sync_cv.notify_one();
}

void MapStore::Impl::Finish(Committed& c, const core::Status& status) {
  if (!c.written || !status.ok()) {
    for (Job& j : c.jobs)
      if (j.done) j.done(status, revision.load(), {});
    return;
  }
  if (redo) {
    bool wake_folder = false;
    // Queued for the folder before the revision is published: a reader that
    // sees the revision and waits for its fold finds it queued.
    {
      std::unique_lock<std::mutex> lock(fold_mutex);
      const auto backlog = static_cast<std::size_t>(std::max(1, options.max_fold_backlog));
      if (fold_queue.size() >= backlog) {
        fold_wanted = std::max(fold_wanted, fold_queue.back().revision);
        fold_cv.notify_one();
        folded_cv.wait(lock, [&] { return fold_queue.size() < backlog || fold_failed || fold_stop; });
      }
      fold_queue.push_back({c.info.revision, std::move(c.redo_batches), Clock::now()});
      // The folder waits for the first queued record's due time, which only
      // the first record sets: later ones need not wake it (a thousand
      // wake-ups a second at a fleet's rate, each a context switch).
      wake_folder = fold_queue.size() == 1;
    }
    if (wake_folder) fold_cv.notify_one();
  }
  revision.store(c.info.revision);
  // Activity for the checkpointer (with the redo log the WAL grows at folds,
  // which count too): it truncates the WAL only once writes stop, not in the
  // second between two folds.
  // It wakes on its own every idle_truncate_ms and then sees the count
  // moved; it is woken at once only when the WAL has reached its
  // checkpoint size (with the redo log that happens only after folds).
  {
    std::lock_guard<std::mutex> lock(ckpt_mutex);
    ++commits;
  }
  if (options.checkpoint_wal_bytes <= 0 || wal_frames.load() * page_size >= options.checkpoint_wal_bytes) {
    ckpt_cv.notify_one();
  }
  for (Job& j : c.jobs) {
    if (!j.done) continue;
    // The disk's share of the batch's time in the store: held back for a
    // sync (or the group window), then its transaction's wait for the sync
    // thread and the sync itself (pipelined), or the COMMIT with its fsync.
    DiskWait wait;
    wait.held_ms = j.held_ms;
    wait.sync_ms = pipelined ? c.info.sync_wait_ms + c.info.sync_ms : c.info.commit_ms;
    wait.durable_at = pipelined ? c.synced : c.committed;
    j.done(core::Status::Ok(), c.info.revision, wait);
  }
  if (options.commit_observer) options.commit_observer(c.info);
}

void MapStore::Impl::SyncLoop() {
  SetThreadRole("oltsm-walsync", ThreadRole::kRequest);
  std::vector<Committed> group;
  const auto busy_interval = std::chrono::microseconds(std::max(0, options.busy_sync_interval_us));
  Clock::time_point last_start{};
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(sync_mutex);
      sync_cv.wait(lock, [&] { return sync_stop || !sync_queue.empty(); });
      // Busy: the next sync starts no sooner than busy_interval after the
      // last one began; what is written meanwhile joins it.
      if (busy_interval.count() > 0) {
        sync_cv.wait_until(lock, last_start + busy_interval, [&] { return sync_stop || !busy.load(); });
      }
      if (sync_queue.empty()) return;  // stopping, drained
      group.swap(sync_queue);
    }
    // One fsync covers every commit that returned before it began: their
    // WAL frames were written (to the page cache) before this call.
    // The files to sync: the WAL, or the redo log files the group's records
    // went to (two when the log switched files within the group).
    std::vector<sqlite3_file*> files;
    bool missing = false;
    int written = 0;
    for (const Committed& c : group) {
      if (!c.written) continue;
      ++written;
      if (!c.wal || !c.wal->pMethods) {
        missing = true;
      } else if (std::find(files.begin(), files.end(), c.wal) == files.end()) {
        files.push_back(c.wal);
      }
    }
    const Clock::time_point start = Clock::now();
    last_start = start;
    core::Status synced_status;
    if (written > 0) {
      int rc = missing ? SQLITE_IOERR_FSYNC : SQLITE_OK;
      for (sqlite3_file* f : files) {
        if (rc == SQLITE_OK) rc = f->pMethods->xSync(f, SQLITE_SYNC_NORMAL);
      }
      if (rc != SQLITE_OK) {
        // The commits are in the file but maybe not on disk: never
        // acknowledged; a restart reloads whatever the disk kept.
        read_only.store(true);
        synced_status = core::Unavailable(std::string(redo ? "redo log" : "WAL") + " sync failed (SQLite error " +
                                              std::to_string(rc) + "), map is now read-only",
                                          kReadOnlyRetryAfterMs);
      }
    }
    const Clock::time_point synced = Clock::now();
    for (Committed& c : group) {
      if (!c.written) {
        Finish(c, c.status);
        continue;
      }
      c.synced = synced;
      c.info.sync_wait_ms = Ms(start - c.committed);
      c.info.sync_ms = Ms(synced - start);
      c.info.commits_per_sync = written;
      Finish(c, synced_status);
    }
    const std::size_t n = group.size();
    group.clear();
    bool wake = false;
    {
      std::lock_guard<std::mutex> lock(queue_mutex);
      unsynced -= n;
      wake = writer_awaits_sync;
    }
    if (wake) queue_cv.notify_one();
  }
}

void MapStore::Impl::CheckpointLoop() {
  SetThreadRole("oltsm-ckpt", ThreadRole::kBackground);
  std::uint64_t seen = 0;
  bool truncated = true;
  const auto idle = std::chrono::milliseconds(options.idle_truncate_ms);
  std::unique_lock<std::mutex> lock(ckpt_mutex);
  for (;;) {
    ckpt_cv.wait_for(lock, idle, [&] { return ckpt_stop || commits != seen; });
    if (ckpt_stop) return;
    int mode;
    if (commits != seen) {
      seen = commits;
      truncated = false;
      // A PASSIVE checkpoint that could not copy everything (commits kept
      // coming) runs again after the next commit, copying only the new
      // frames, until it completes and the writer restarts the WAL from its
      // start: the WAL neither grows without bound under steady load nor is
      // checkpointed after every commit once its file reached the limit.
      if (options.checkpoint_wal_bytes > 0 && wal_frames.load() * page_size < options.checkpoint_wal_bytes) continue;
      mode = SQLITE_CHECKPOINT_PASSIVE;
    } else if (!truncated) {
      mode = SQLITE_CHECKPOINT_TRUNCATE;
      truncated = true;
    } else {
      continue;
    }
    lock.unlock();
    // Failures are harmless here: committed frames stay in the WAL until a
    // later checkpoint (or recovery at the next open) copies them.
    (void)sqlite3_wal_checkpoint_v2(ckpt_db, nullptr, mode, nullptr, nullptr);
    lock.lock();
  }
}

MapStore::MapStore(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

MapStore::~MapStore() { Close(); }

core::Result<std::unique_ptr<MapStore>> MapStore::Open(const std::string& path, MapStoreOptions options) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->options = options;
  const std::string& vfs = options.vfs_name;

  auto w = OpenDatabase(path, vfs);
  if (!w.ok()) return w.status();
  impl->writer_db = *w;
  sqlite3* db = impl->writer_db;
  OLTSM_RETURN_IF_ERROR(Exec(db, "PRAGMA busy_timeout = 10000"));
  // Version check and migrations before anything writes to the file.
  OLTSM_RETURN_IF_ERROR(ApplyMigrations(db, Schema::kMap));
  {
    auto mode = Stmt::Prepare(db, "PRAGMA journal_mode = WAL");
    if (!mode.ok()) return mode.status();
    const int rc = mode->Step();
    if (rc != SQLITE_ROW) return SqliteError(db, rc, "PRAGMA journal_mode = WAL");
    if (mode->Text(0) != "wal") return core::Internal("cannot switch " + path + " to WAL: " + mode->Text(0));
  }
  const std::string limit = "PRAGMA journal_size_limit = " + std::to_string(options.journal_size_limit);
  // Pipelined sync: COMMIT writes the WAL without an fsync and the sync
  // thread fsyncs it before any acknowledgement (docs/STORAGE.md).
  impl->pipelined = options.pipelined_sync && options.durability == Durability::kFull;
  // With the redo log the writer connection folds, off the acknowledgement
  // path: its COMMIT is durable (FULL) unless durability is off, since the
  // log records a fold covers are then dropped (with kNormal the log is not
  // synced, so what a power cut may take is what came since the last fold).
  const char* sync_pragma = SynchronousPragma(options.durability);
  if (options.redo_log) {
    sync_pragma = SynchronousPragma(options.durability == Durability::kOff ? Durability::kOff : Durability::kFull);
  } else if (impl->pipelined) {
    sync_pragma = SynchronousPragma(Durability::kNormal);
  }
  OLTSM_RETURN_IF_ERROR(Exec(db, sync_pragma));
  OLTSM_RETURN_IF_ERROR(Exec(db, "PRAGMA wal_autocheckpoint = 0"));
  OLTSM_RETURN_IF_ERROR(Exec(db, limit.c_str()));
  OLTSM_RETURN_IF_ERROR(Exec(db, "PRAGMA cache_size = -16000"));
  {
    auto ps = QueryInt(db, "PRAGMA page_size");
    if (!ps.ok()) return ps.status();
    impl->page_size = *ps;
  }
  // After every commit on the writer connection: the WAL's frame count.
  sqlite3_wal_hook(
      db,
      [](void* arg, sqlite3*, const char*, int frames) {
        static_cast<Impl*>(arg)->wal_frames.store(frames);
        return SQLITE_OK;
      },
      impl.get());

  auto rev = QueryInt(db, "SELECT value FROM meta WHERE key = 'revision'");
  if (!rev.ok()) return rev.status();
  impl->revision.store(*rev);
  {
    auto q = Stmt::Prepare(db, "SELECT id, name FROM classes ORDER BY id");
    if (!q.ok()) return q.status();
    int rc;
    while ((rc = q->Step()) == SQLITE_ROW) {
      if (q->Int(0) != impl->class_count) return core::DataLoss("class table of " + path + " has a gap");
      impl->class_names.insert(q->Text(1));
      ++impl->class_count;
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "read class table");
  }
  OLTSM_RETURN_IF_ERROR(impl->Prepare());
  // A log left by a run with the redo log is folded whatever this run's
  // mode: it may hold acknowledged batches the file lacks.
  bool left_log = false;
  if (!options.redo_log) {
    sqlite3_vfs* v = sqlite3_vfs_find(vfs.empty() ? nullptr : vfs.c_str());
    for (const std::string& name : RedoLog::FileNames(path)) {
      int exists = 0;
      if (v && v->xAccess(v, name.c_str(), SQLITE_ACCESS_EXISTS, &exists) == SQLITE_OK && exists) left_log = true;
    }
  }
  if (options.redo_log || left_log) {
    // Recovery: the records after the map file's revision, folded now.
    std::vector<RedoLog::Record> records;
    auto log = RedoLog::Open(path, vfs, impl->revision.load(), options.redo_rotate_bytes, &records);
    if (!log.ok()) return log.status();
    impl->redo = std::move(*log);
    std::vector<Impl::Acked> acked;
    acked.reserve(records.size());
    for (RedoLog::Record& r : records) {
      auto batches = DecodeBatches(r.payload);
      if (!batches.ok()) {
        return core::DataLoss("redo log record " + std::to_string(r.revision) + " of " + path + ": " +
                              batches.status().message());
      }
      acked.push_back({r.revision, std::move(*batches), Clock::now()});
    }
    impl->fold_class_count = impl->class_count;
    if (!acked.empty()) {
      // Durable before the log is emptied, whatever the writer runs at.
      if (options.durability != Durability::kOff) {
        OLTSM_RETURN_IF_ERROR(Exec(db, SynchronousPragma(Durability::kFull)));
      }
      if (core::Status s = impl->Fold(acked, &impl->class_names); !s.ok()) {
        return core::Internal("folding the redo log of " + path + ": " + s.message());
      }
      OLTSM_RETURN_IF_ERROR(Exec(db, sync_pragma));
      impl->class_count = impl->fold_class_count;
      impl->revision.store(acked.back().revision);
    }
    impl->redo->Reset();
    impl->appended_revision = impl->folded_revision = impl->revision.load();
    if (!options.redo_log) {
      OLTSM_RETURN_IF_ERROR(impl->redo->Remove());
      impl->redo.reset();
    }
  }

  auto c = OpenDatabase(path, vfs, false);
  if (!c.ok()) return c.status();
  impl->ckpt_db = *c;
  OLTSM_RETURN_IF_ERROR(Exec(impl->ckpt_db, "PRAGMA busy_timeout = 1000"));
  OLTSM_RETURN_IF_ERROR(Exec(impl->ckpt_db, SynchronousPragma(options.durability)));
  OLTSM_RETURN_IF_ERROR(Exec(impl->ckpt_db, "PRAGMA wal_autocheckpoint = 0"));
  OLTSM_RETURN_IF_ERROR(Exec(impl->ckpt_db, limit.c_str()));

  auto r = OpenDatabase(path, vfs, false);
  if (!r.ok()) return r.status();
  impl->read_db = *r;
  OLTSM_RETURN_IF_ERROR(Exec(impl->read_db, "PRAGMA busy_timeout = 10000; PRAGMA query_only = 1"));

  Impl* p = impl.get();
  impl->writer = std::thread([p] { p->WriterLoop(); });
  if (impl->pipelined) impl->syncer = std::thread([p] { p->SyncLoop(); });
  impl->checkpointer = std::thread([p] { p->CheckpointLoop(); });
  if (impl->redo) impl->folder = std::thread([p] { p->FolderLoop(); });
  return std::unique_ptr<MapStore>(new MapStore(std::move(impl)));
}

void MapStore::Close() {
  Impl& m = *impl_;
  std::lock_guard<std::mutex> close_lock(m.close_mutex);
  if (m.closed) return;
  m.closed = true;
  {
    std::lock_guard<std::mutex> lock(m.queue_mutex);
    m.closing = true;
  }
  m.queue_cv.notify_all();
  if (m.writer.joinable()) m.writer.join();
  // The writer handed its last commits over; the sync thread answers them.
  {
    std::lock_guard<std::mutex> lock(m.sync_mutex);
    m.sync_stop = true;
  }
  m.sync_cv.notify_all();
  if (m.syncer.joinable()) m.syncer.join();
  // The folder folds what was acknowledged, then stops.
  {
    std::lock_guard<std::mutex> lock(m.fold_mutex);
    m.fold_stop = true;
  }
  m.fold_cv.notify_all();
  if (m.folder.joinable()) m.folder.join();
  {
    std::lock_guard<std::mutex> lock(m.ckpt_mutex);
    m.ckpt_stop = true;
  }
  m.ckpt_cv.notify_all();
  if (m.checkpointer.joinable()) m.checkpointer.join();
  if (!m.read_only.load() && m.writer_db) {
    (void)sqlite3_wal_checkpoint_v2(m.writer_db, nullptr, SQLITE_CHECKPOINT_TRUNCATE, nullptr, nullptr);
  }
  // Everything is in the map file: the log goes (kept after a failure: it
  // may hold acknowledged batches the file lacks).
  if (m.redo) {
    if (!m.read_only.load()) (void)m.redo->Remove();
    m.redo.reset();
  }
  std::lock_guard<std::mutex> lock(m.read_mutex);
  m.upsert_node = Stmt();
  m.upsert_edge = Stmt();
  m.delete_edge = Stmt();
  m.upsert_alias = Stmt();
  m.delete_node = Stmt();
  m.delete_edges_i = Stmt();
  m.delete_edges_j = Stmt();
  m.upsert_robot = Stmt();
  m.insert_class = Stmt();
  m.upsert_layout = Stmt();
  m.delete_layout = Stmt();
  m.bump_revision = Stmt();
  m.set_revision = Stmt();
  sqlite3_close_v2(m.read_db);
  sqlite3_close_v2(m.ckpt_db);
  sqlite3_close_v2(m.writer_db);
  m.read_db = m.ckpt_db = m.writer_db = nullptr;
}

const std::string& MapStore::path() const { return impl_->path; }
bool MapStore::read_only() const { return impl_->read_only.load(); }

bool MapStore::busy() const { return impl_->busy.load(); }

MapStore::FoldProgress MapStore::fold_progress() const {
  std::lock_guard<std::mutex> lock(impl_->fold_mutex);
  return {impl_->folded_revision, impl_->fold_rests, impl_->fold_rested_ms, impl_->fold_coalesced};
}

void MapStore::SetBusy(bool busy) {
  // Both 0: never busy.
  busy = busy && (impl_->options.busy_sync_interval_us > 0 || impl_->options.busy_fold_slice_us > 0);
  if (impl_->busy.exchange(busy) == busy || busy) return;
  // No longer busy: a sync held back for the interval starts now.
  { std::lock_guard<std::mutex> lock(impl_->sync_mutex); }
  impl_->sync_cv.notify_all();
}
std::int64_t MapStore::revision() const { return impl_->revision.load(); }

void MapStore::Submit(WriteBatch batch, std::function<void(core::Status, std::int64_t)> done) {
  SubmitTimed(std::move(batch), [done = std::move(done)](core::Status st, std::int64_t revision, const DiskWait&) {
    if (done) done(std::move(st), revision);
  });
}

void MapStore::SubmitTimed(WriteBatch batch, TimedDone done) {
  Job job;
  job.batches.push_back(std::move(batch));
  job.done = std::move(done);
  impl_->Enqueue(std::move(job));
}

core::Result<std::int64_t> MapStore::Apply(const std::vector<WriteBatch>& batches) {
  std::promise<std::pair<core::Status, std::int64_t>> promise;
  std::future<std::pair<core::Status, std::int64_t>> result = promise.get_future();
  Job job;
  job.batches = batches;
  job.done = [&promise](core::Status s, std::int64_t rev, const DiskWait&) { promise.set_value({std::move(s), rev}); };
  impl_->Enqueue(std::move(job));
  auto [status, rev] = result.get();
  if (!status.ok()) return status;
  return rev;
}

namespace {

// A read transaction on `db` for the lifetime of the object, so every
// statement inside sees one snapshot.
class ReadTxn {
 public:
  explicit ReadTxn(sqlite3* db) : db_(db) { status_ = Exec(db_, "BEGIN"); }
  ~ReadTxn() {
    if (status_.ok()) (void)Exec(db_, "COMMIT");
  }
  ReadTxn(const ReadTxn&) = delete;
  ReadTxn& operator=(const ReadTxn&) = delete;
  const core::Status& status() const { return status_; }

 private:
  sqlite3* db_;
  core::Status status_;
};

}  // namespace

core::Result<LoadedMap> MapStore::Load() const {
  impl_->FoldNow();
  std::lock_guard<std::mutex> lock(impl_->read_mutex);
  sqlite3* db = impl_->read_db;
  if (!db) return core::Unavailable("map store is closed");
  ReadTxn txn(db);
  OLTSM_RETURN_IF_ERROR(txn.status());
  LoadedMap out;
  int rc;
  {
    auto q = Stmt::Prepare(db, "SELECT value FROM meta WHERE key = 'revision'");
    if (!q.ok()) return q.status();
    if ((rc = q->Step()) != SQLITE_ROW) return SqliteError(db, rc, "read revision");
    out.revision = q->Int(0);
  }
  {
    auto q = Stmt::Prepare(db, "SELECT id, name FROM classes ORDER BY id");
    if (!q.ok()) return q.status();
    while ((rc = q->Step()) == SQLITE_ROW) {
      if (q->Int(0) != static_cast<std::int64_t>(out.class_table.size())) {
        return core::DataLoss("class table has a gap at id " + std::to_string(q->Int(0)));
      }
      out.class_table.push_back(q->Text(1));
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "read classes");
  }
  {
    auto q = Stmt::Prepare(db, std::string("SELECT ") + kNodeColumns + " FROM nodes ORDER BY id");
    if (!q.ok()) return q.status();
    while ((rc = q->Step()) == SQLITE_ROW) {
      core::Status s = out.graph.InsertNode(NodeFromRow(*q));
      if (!s.ok()) return core::DataLoss("node row " + std::to_string(q->Int(0)) + ": " + s.message());
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "read nodes");
  }
  {
    auto q = Stmt::Prepare(db, "SELECT alias, survivor FROM node_aliases ORDER BY alias");
    if (!q.ok()) return q.status();
    while ((rc = q->Step()) == SQLITE_ROW) {
      core::Status s = out.graph.InsertAlias(core::NodeId{q->Int(0)}, core::NodeId{q->Int(1)});
      if (!s.ok()) return core::DataLoss("alias row " + std::to_string(q->Int(0)) + ": " + s.message());
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "read aliases");
  }
  {
    auto q = Stmt::Prepare(db,
                           "SELECT i, j, dx, dy, dz, cov_xx, cov_xy, cov_xz, cov_yy, cov_yz, cov_zz, n_obs, "
                           "rejected FROM edges ORDER BY i, j");
    if (!q.ok()) return q.status();
    while ((rc = q->Step()) == SQLITE_ROW) {
      core::Edge e;
      e.i = core::NodeId{q->Int(0)};
      e.j = core::NodeId{q->Int(1)};
      e.d = Eigen::Vector3d(q->Double(2), q->Double(3), q->Double(4));
      e.cov << q->Double(5), q->Double(6), q->Double(7),  //
          q->Double(6), q->Double(8), q->Double(9),       //
          q->Double(7), q->Double(9), q->Double(10);
      e.n_obs = q->Int(11);
      e.rejected = q->Int(12);
      core::Status s = out.graph.SetEdge(std::move(e));
      if (!s.ok()) {
        return core::DataLoss("edge row (" + std::to_string(q->Int(0)) + ", " + std::to_string(q->Int(1)) +
                              "): " + s.message());
      }
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "read edges");
  }
  {
    auto q = Stmt::Prepare(db,
                           "SELECT robot_id, boot_id, last_seq, session_state, last_seen_sec, last_seen_nanosec, "
                           "pose_json FROM robots ORDER BY robot_id");
    if (!q.ok()) return q.status();
    while ((rc = q->Step()) == SQLITE_ROW) {
      RobotRecord r;
      r.robot_id = q->Text(0);
      r.boot_id = q->Text(1);
      r.last_seq = q->Int(2);
      r.session_state = static_cast<int>(q->Int(3));
      r.last_seen = core::Stamp{q->Int(4), static_cast<std::uint32_t>(q->Int(5))};
      r.pose_json = q->Text(6);
      out.robots.push_back(std::move(r));
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "read robots");
  }
  {
    auto q = Stmt::Prepare(db, "SELECT component, version FROM layouts ORDER BY component");
    if (!q.ok()) return q.status();
    while ((rc = q->Step()) == SQLITE_ROW) {
      out.layouts.push_back(LayoutRecord{core::ComponentId{q->Int(0)}, q->Int(1)});
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "read layouts");
  }
  return out;
}

core::Result<MapStats> MapStore::Stats() const {
  impl_->FoldNow();
  std::lock_guard<std::mutex> lock(impl_->read_mutex);
  sqlite3* db = impl_->read_db;
  if (!db) return core::Unavailable("map store is closed");
  MapStats st;
  {
    ReadTxn txn(db);
    OLTSM_RETURN_IF_ERROR(txn.status());
    auto q = Stmt::Prepare(db,
                           "SELECT coalesce(c.name, '#' || n.class_id), n.state, count(*) FROM nodes n "
                           "LEFT JOIN classes c ON c.id = n.class_id GROUP BY n.class_id, n.state");
    if (!q.ok()) return q.status();
    int rc;
    while ((rc = q->Step()) == SQLITE_ROW) {
      st.nodes_by_class_and_state[q->Text(0) + "/" + StateName(q->Int(1))] = q->Int(2);
      st.nodes += q->Int(2);
    }
    if (rc != SQLITE_DONE) return SqliteError(db, rc, "count nodes");
    auto count = [&](const char* sql, std::int64_t& out) -> core::Status {
      auto v = QueryInt(db, sql);
      if (!v.ok()) return v.status();
      out = *v;
      return core::Status::Ok();
    };
    OLTSM_RETURN_IF_ERROR(count("SELECT count(*) FROM edges", st.edges));
    OLTSM_RETURN_IF_ERROR(count("SELECT count(*) FROM node_aliases", st.aliases));
    OLTSM_RETURN_IF_ERROR(count("SELECT count(*) FROM robots", st.robots));
    OLTSM_RETURN_IF_ERROR(count("SELECT value FROM meta WHERE key = 'revision'", st.revision));
  }
  st.file_bytes = FileBytes(impl_->path);
  st.wal_bytes = FileBytes(impl_->path + "-wal");
  if (impl_->redo) st.redo_bytes = impl_->redo->bytes();
  return st;
}

core::Result<std::vector<core::Node>> MapStore::NodesByClass(std::optional<core::ClassId> class_id,
                                                             std::optional<core::NodeState> state,
                                                             core::NodeId after, int limit) const {
  if (limit < 1 || limit > 10000) return core::InvalidArgument("limit must be in [1, 10000]", "limit");
  impl_->FoldNow();
  std::lock_guard<std::mutex> lock(impl_->read_mutex);
  sqlite3* db = impl_->read_db;
  if (!db) return core::Unavailable("map store is closed");
  // One statement per filter combination, so each uses nodes_by_class or
  // the primary key instead of an OR that defeats both.
  std::string sql = std::string("SELECT ") + kNodeColumns + " FROM nodes WHERE id > ?1";
  if (class_id) sql += " AND class_id = ?2";
  if (state) sql += " AND state = ?3";
  sql += " ORDER BY id LIMIT ?4";
  auto q = Stmt::Prepare(db, sql);
  if (!q.ok()) return q.status();
  q->Bind(1, after.value);
  if (class_id) q->Bind(2, static_cast<std::int64_t>(class_id->value));
  if (state) q->Bind(3, static_cast<int>(*state));
  q->Bind(4, limit);
  std::vector<core::Node> out;
  int rc;
  while ((rc = q->Step()) == SQLITE_ROW) out.push_back(NodeFromRow(*q));
  if (rc != SQLITE_DONE) return SqliteError(db, rc, "nodes by class");
  return out;
}

core::Status MapStore::Snapshot(const std::string& dest_path) const {
  const std::string tmp = dest_path + ".tmp";
  ::unlink(tmp.c_str());
  impl_->FoldNow();  // the copy holds every batch acknowledged before the call
  {
    std::lock_guard<std::mutex> lock(impl_->read_mutex);
    sqlite3* db = impl_->read_db;
    if (!db) return core::Unavailable("map store is closed");
    // VACUUM INTO reads one snapshot and writes a compact copy; query_only
    // must be lifted for it (it writes only the new file).
    OLTSM_RETURN_IF_ERROR(Exec(db, "PRAGMA query_only = 0"));
    auto q = Stmt::Prepare(db, "VACUUM INTO ?1");
    core::Status s = q.status();
    if (s.ok()) {
      q->Bind(1, tmp);
      s = q->Run(db, "VACUUM INTO " + tmp);
    }
    (void)Exec(db, "PRAGMA query_only = 1");
    if (!s.ok()) {
      ::unlink(tmp.c_str());
      return s;
    }
  }
  core::Status s = FsyncPath(tmp);
  if (!s.ok()) {
    ::unlink(tmp.c_str());
    return s;
  }
  if (std::rename(tmp.c_str(), dest_path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    return core::Internal("rename " + tmp + " to " + dest_path + " failed");
  }
  std::string dir = ".";
  if (auto slash = dest_path.find_last_of('/'); slash != std::string::npos) dir = dest_path.substr(0, slash);
  if (dir.empty()) dir = "/";
  return FsyncPath(dir);
}

}  // namespace oltsm::storage
