// Power loss and I/O faults (issue 5), through the FaultVfs shim: at every
// write to the map file or its WAL a power-cut image is built (pending
// writes since the last xSync dropped, all kept, a random subset in random
// order, or a torn prefix) and checked with the default VFS. With FULL no
// acknowledged batch may be missing; NORMAL's loss is measured. A failed
// xWrite/xSync of the WAL must never be acknowledged and turns the store
// read-only.

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "storage/catalog.h"
#include "storage/map_store.h"
#include "tests/storage/fault_vfs.h"
#include "tests/storage/test_util.h"

namespace oltsm::storage {
namespace {

using testing::CrashMode;
using testing::FaultVfs;
using Clock = std::chrono::steady_clock;

// Batch k: node k (observations = k), edge (k−1, k), robot last_seq = k.
WriteBatch BatchFor(std::int64_t k) {
  WriteBatch b;
  core::Node n = testing::MakeNode(k, 0);
  n.observations = k;
  b.delta.upserted_nodes.push_back(n);
  if (k > 1) b.delta.upserted_edges.push_back(testing::MakeEdge(k - 1, k));
  b.robots.push_back(RobotRecord{"r", "boot", k, 1, {}, ""});
  return b;
}

std::string NewMapFile(const std::string& dir) {
  auto cat = Catalog::Open(dir);
  EXPECT_TRUE(cat.ok());
  core::MapSettings s;
  s.name = "pl";
  s.landmark_classes = {"a"};
  auto rec = (*cat)->CreateMap(s, 1);
  EXPECT_TRUE(rec.ok());
  return std::filesystem::absolute(rec->file_path).string();
}

// What a crash image holds: n batches (1..n, whole) or an error message.
struct ImageCheck {
  std::int64_t batches = 0;
  std::string error;
};

std::int64_t QueryInt(sqlite3* db, const char* sql, bool* ok) {
  sqlite3_stmt* s = nullptr;
  std::int64_t v = -1;
  if (sqlite3_prepare_v2(db, sql, -1, &s, nullptr) == SQLITE_OK && sqlite3_step(s) == SQLITE_ROW) {
    v = sqlite3_column_int64(s, 0);
  } else {
    *ok = false;
  }
  sqlite3_finalize(s);
  return v;
}

// Opens the image with the default VFS (running WAL recovery; with the redo
// log, a MapStore first folds the log into the file as a restart would),
// checks integrity and that it holds batches 1..n whole.
ImageCheck CheckImage(const std::string& path, bool redo_log) {
  ImageCheck out;
  if (redo_log) {
    MapStoreOptions opt;
    opt.redo_log = true;
    opt.durability = Durability::kOff;  // the image is scratch
    auto store = MapStore::Open(path, opt);
    if (!store.ok()) {
      out.error = "open with the redo log: " + store.status().ToString();
      return out;
    }
    (*store)->Close();
  }
  sqlite3* db = nullptr;
  sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr);
  // The image is scratch: no fsync when closing checkpoints it.
  sqlite3_exec(db, "PRAGMA synchronous = OFF", nullptr, nullptr, nullptr);
  std::string integrity;
  {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db, "PRAGMA integrity_check", -1, &s, nullptr) == SQLITE_OK) {
      while (sqlite3_step(s) == SQLITE_ROW) integrity += reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
    } else {
      integrity = sqlite3_errmsg(db);
    }
    sqlite3_finalize(s);
  }
  if (integrity != "ok") {
    sqlite3_close(db);
    out.error = "integrity_check: " + integrity;
    return out;
  }
  bool ok = true;
  const std::int64_t nodes = QueryInt(db, "SELECT count(*) FROM nodes", &ok);
  const std::int64_t max_id = QueryInt(db, "SELECT coalesce(max(id), 0) FROM nodes", &ok);
  const std::int64_t edges = QueryInt(db, "SELECT count(*) FROM edges", &ok);
  const std::int64_t seq = QueryInt(db, "SELECT coalesce(max(last_seq), 0) FROM robots", &ok);
  const std::int64_t obs = QueryInt(db, "SELECT count(*) FROM nodes WHERE observations <> id", &ok);
  sqlite3_close(db);
  if (!ok) {
    out.error = "queries failed";
  } else if (nodes != max_id || seq != nodes || edges != std::max<std::int64_t>(0, nodes - 1) || obs != 0) {
    out.error = "partial batch: nodes " + std::to_string(nodes) + " max " + std::to_string(max_id) + " seq " +
                std::to_string(seq) + " edges " + std::to_string(edges);
  }
  out.batches = nodes;
  return out;
}

struct PowerLossResult {
  std::int64_t crash_points = 0;
  std::int64_t submitted = 0;
  std::int64_t acked = 0;
  std::int64_t lost_points = 0;      // crash points where an acknowledged batch was missing
  std::int64_t max_lost_batches = 0;
  double max_lost_ms = 0;            // age of the oldest lost acknowledgement at the cut
  std::vector<std::string> errors;   // integrity or partial-batch failures
};

// Runs batches (in waves of 1–4 in flight) on a store over the shim until
// `min_points` tracked writes were cut (or `max_batches` ran); at every
// tracked write builds and checks a crash image. How many writes a batch
// makes depends on the timing of group commits and folds.
PowerLossResult RunPowerLoss(Durability durability, std::int64_t min_points, int max_batches, const std::string& dir,
                             bool redo_log) {
  std::atomic<std::int64_t> points{0};
  const std::string path = NewMapFile(dir);
  const std::string image = dir + "/image.oltsm";
  FaultVfs& vfs = FaultVfs::Get();
  vfs.Reset();
  PowerLossResult res;
  std::vector<Clock::time_point> ack_time(static_cast<std::size_t>(max_batches) + 2);
  std::atomic<std::int64_t> acked{0};
  std::mt19937 rng(777);
  vfs.SetCrashHook([&](std::int64_t index) {
    const std::int64_t acked_now = acked.load();
    vfs.WriteCrashImageLocked(path, image, static_cast<CrashMode>(index % 4), rng);
    const ImageCheck c = CheckImage(image, redo_log);
    ++res.crash_points;
    points.store(res.crash_points);
    if (!c.error.empty()) {
      if (res.errors.size() < 5) res.errors.push_back("write " + std::to_string(index) + ": " + c.error);
      return;
    }
    if (c.batches < acked_now) {
      ++res.lost_points;
      res.max_lost_batches = std::max(res.max_lost_batches, acked_now - c.batches);
      const double ms =
          std::chrono::duration<double, std::milli>(Clock::now() - ack_time[static_cast<std::size_t>(c.batches + 1)])
              .count();
      res.max_lost_ms = std::max(res.max_lost_ms, ms);
    }
  });
  MapStoreOptions opt;
  opt.durability = durability;
  opt.vfs_name = FaultVfs::kName;
  opt.redo_log = redo_log;
  opt.fold_interval_ms = 15;  // folds (db-file and WAL writes) happen within the run
  opt.redo_rotate_bytes = 4 << 10;  // and the log switches files and empties them
  opt.group_commit_window_us = 200;
  opt.checkpoint_wal_bytes = 48 << 10;  // checkpoints (db-file writes) happen within the run
  opt.journal_size_limit = 32 << 10;
  opt.idle_truncate_ms = 30;
  {
    auto store = MapStore::Open(path, opt);
    EXPECT_TRUE(store.ok()) << store.status().ToString();
    if (!store.ok()) return res;
    std::mt19937 wave_rng(5);
    std::int64_t next = 1;
    while (next <= max_batches && points.load() < min_points) {
      const int wave = 1 + static_cast<int>(wave_rng() % 4);
      std::vector<std::int64_t> ids;
      std::atomic<int> pending{0};
      for (int k = 0; k < wave && next <= max_batches; ++k, ++next) {
        pending.fetch_add(1);
        const std::int64_t id = next;
        (*store)->Submit(BatchFor(id), [&, id](core::Status s, std::int64_t) {
          EXPECT_TRUE(s.ok()) << s.ToString();
          ack_time[static_cast<std::size_t>(id)] = Clock::now();
          // Commits are ordered: acknowledged = 1..acked.
          std::int64_t cur = acked.load();
          while (cur < id && !acked.compare_exchange_weak(cur, id)) {
          }
          pending.fetch_sub(1);
        });
      }
      while (pending.load() > 0) std::this_thread::yield();
      if (wave_rng() % 8 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(40));  // idle: TRUNCATE
    }
    (*store)->Close();
    res.submitted = next - 1;
  }
  vfs.SetCrashHook(nullptr);
  res.acked = acked.load();
  return res;
}

class PowerLossTest : public ::testing::TestWithParam<bool> {};  // the redo log on or off

// With synchronous = FULL no acknowledged batch is lost at any of >= 1000
// power-cut points, and every image is sound with whole batches only.
TEST_P(PowerLossTest, FullDurabilityLosesNoAcknowledgedBatch) {
  const PowerLossResult r = RunPowerLoss(Durability::kFull, 1000, 2000, testing::FreshDir(), GetParam());
  EXPECT_TRUE(r.errors.empty()) << r.errors.front();
  EXPECT_GE(r.crash_points, 1000);
  EXPECT_EQ(r.acked, r.submitted);
  EXPECT_EQ(r.lost_points, 0) << "max lost " << r.max_lost_batches;
  std::printf("FULL: %lld crash points, %lld acked, %lld points with loss\n",
              static_cast<long long>(r.crash_points), static_cast<long long>(r.acked),
              static_cast<long long>(r.lost_points));
}

// NORMAL keeps every image sound and whole; acknowledged batches since the
// last WAL sync may be lost — measured and reported (docs/STORAGE.md).
TEST_P(PowerLossTest, NormalDurabilityLossWindowIsMeasured) {
  const PowerLossResult r = RunPowerLoss(Durability::kNormal, 500, 2000, testing::FreshDir(), GetParam());
  EXPECT_TRUE(r.errors.empty()) << r.errors.front();
  EXPECT_GE(r.crash_points, 500);
  std::printf("NORMAL: %lld crash points, %lld acked, %lld points with loss, max %lld batches, max %.1f ms\n",
              static_cast<long long>(r.crash_points), static_cast<long long>(r.acked),
              static_cast<long long>(r.lost_points), static_cast<long long>(r.max_lost_batches), r.max_lost_ms);
  RecordProperty("normal_lost_points", static_cast<int>(r.lost_points));
  RecordProperty("normal_max_lost_batches", static_cast<int>(r.max_lost_batches));
  RecordProperty("normal_max_lost_ms", static_cast<int>(r.max_lost_ms));
}

// Failing the Nth WAL xWrite or xSync: that batch is never acknowledged,
// the store turns read-only and refuses later writes, and after a restart
// the file is sound with every acknowledged batch.
TEST_P(PowerLossTest, FailedWriteOrSyncTurnsReadOnlyNeverAcknowledges) {
  struct Fault {
    bool sync;
    std::int64_t n;
  };
  const std::vector<Fault> faults = {{false, 1}, {false, 7}, {false, 30}, {true, 1}, {true, 4}, {true, 15}};
  for (const Fault& f : faults) {
    SCOPED_TRACE(std::string(f.sync ? "xSync " : "xWrite ") + std::to_string(f.n));
    const std::string dir = testing::FreshDir(std::string(f.sync ? "_sync" : "_write") + std::to_string(f.n));
    const std::string path = NewMapFile(dir);
    FaultVfs& vfs = FaultVfs::Get();
    vfs.Reset();
    MapStoreOptions opt;
    opt.vfs_name = FaultVfs::kName;
    opt.redo_log = GetParam();
    opt.fold_interval_ms = 1000000;  // no fold writes the WAL during the run: the faults hit the log
    opt.group_commit_window_us = 0;
    opt.checkpoint_wal_bytes = 1ll << 40;  // no checkpoint syncs the WAL during the run
    opt.idle_truncate_ms = 1000000;
    std::int64_t acked = 0;
    std::int64_t failed_at = 0;
    {
      auto store = MapStore::Open(path, opt);
      ASSERT_TRUE(store.ok()) << store.status().ToString();
      // The Nth of the run's writes or syncs (opening the redo log syncs its
      // new files first).
      if (f.sync) {
        vfs.FailWalSyncAt(vfs.wal_syncs() + f.n);
      } else {
        vfs.FailWalWriteAt(vfs.wal_writes() + f.n);
      }
      for (std::int64_t k = 1; k <= 60; ++k) {
        auto rev = (*store)->Apply({BatchFor(k)});
        if (rev.ok()) {
          ASSERT_EQ(failed_at, 0) << "acknowledged after a failed commit";
          acked = k;
          continue;
        }
        EXPECT_EQ(rev.status().code(), core::StatusCode::kUnavailable) << rev.status().ToString();
        EXPECT_GT(rev.status().retry_after_ms(), 0);
        if (failed_at == 0) failed_at = k;
        EXPECT_TRUE((*store)->read_only());
      }
      ASSERT_GT(failed_at, 0) << "the fault was never hit";
      EXPECT_EQ(vfs.faults_injected(), 1);
      EXPECT_EQ(acked, failed_at - 1);
      // Readers keep the last committed state.
      auto st = (*store)->Stats();
      ASSERT_TRUE(st.ok());
      EXPECT_GE(st->nodes, acked);
      (*store)->Close();
    }
    vfs.Reset();
    EXPECT_EQ(testing::IntegrityCheck(path), "ok");
    MapStoreOptions reopen;
    reopen.redo_log = GetParam();
    auto store = MapStore::Open(path, reopen);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    EXPECT_FALSE((*store)->read_only());
    auto map = (*store)->Load();
    ASSERT_TRUE(map.ok()) << map.status().ToString();
    const auto n = static_cast<std::int64_t>(map->graph.node_count());
    // The failed batch may or may not have reached the file; never a part.
    EXPECT_GE(n, acked);
    EXPECT_LE(n, failed_at);
    EXPECT_EQ(map->robots.empty() ? 0 : map->robots[0].last_seq, n);
    // The restarted store takes writes again.
    EXPECT_TRUE((*store)->Apply({BatchFor(n + 1)}).ok());
  }
}

INSTANTIATE_TEST_SUITE_P(Store, PowerLossTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "RedoLog" : "Wal"; });

}  // namespace
}  // namespace oltsm::storage
