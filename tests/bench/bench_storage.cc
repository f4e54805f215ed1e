// bench_storage: the storage numbers of issue 5 (docs/STORAGE.md).
//   bench_storage --dir DIR [--smoke] [--paced-only] [--paced-seconds S]
//                 [--window-us N] [--checkpoint-bytes N]
// A frame writes what mapping writes for a typical frame: 8 node updates, 20
// edge refinements, a new node every 10 frames, and the robot's seq, through
// MapStore::Submit (the call the service uses). Prints: fsync latency of DIR
// (appending and overwriting), acknowledged frames/s with group commit vs one
// commit per frame, p50/p99 acknowledgement latency at a paced 960 frames/s
// for the redo log (default), the pipelined WAL sync and the serial FULL
// commit, with where the time went per commit (MapStoreOptions::
// commit_observer) and the bytes the process wrote per frame, and the bytes of a
// 150-object / 375-edge map after checkpoint and VACUUM (default and 1 KB
// pages) beside its JSON export (api::ExportJson, the body of
// GET /v1/maps/{map}/export?format=json).

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "api/export.h"
#include "core/map_settings.h"
#include "storage/map_store.h"
#include "storage/migrations.h"

namespace {

using Clock = std::chrono::steady_clock;
using oltsm::storage::CommitInfo;
using oltsm::storage::MapStore;
using oltsm::storage::MapStoreOptions;
using oltsm::storage::RobotRecord;
using oltsm::storage::WriteBatch;
namespace core = oltsm::core;

constexpr int kRobots = 32;
int g_window_us = MapStoreOptions{}.group_commit_window_us;
std::int64_t g_checkpoint_bytes = MapStoreOptions{}.checkpoint_wal_bytes;

MapStoreOptions Options(bool pipelined = true, bool redo_log = MapStoreOptions{}.redo_log) {
  MapStoreOptions opt;
  opt.group_commit_window_us = g_window_us;
  opt.checkpoint_wal_bytes = g_checkpoint_bytes;
  opt.pipelined_sync = pipelined;
  opt.redo_log = redo_log;
  return opt;
}

// Bytes this process has caused to be written to storage (/proc/self/io).
long long WriteBytes() {
  long long v = -1;
  if (std::FILE* f = std::fopen("/proc/self/io", "r")) {
    char key[64];
    long long n = 0;
    while (std::fscanf(f, "%63s %lld", key, &n) == 2) {
      if (std::strcmp(key, "write_bytes:") == 0) v = n;
    }
    std::fclose(f);
  }
  return v;
}

void RemoveMapFiles(const std::string& path) {
  for (const char* s : {"", "-wal", "-shm", "-redo0", "-redo1"}) std::filesystem::remove(path + s);
}

// Collects every commit's timings (MapStoreOptions::commit_observer).
struct CommitLog {
  std::mutex mu;
  std::vector<CommitInfo> commits;
  void Attach(MapStoreOptions& opt) {
    opt.commit_observer = [this](const CommitInfo& c) {
      std::lock_guard<std::mutex> lock(mu);
      commits.push_back(c);
    };
  }
};
constexpr int kInitialNodes = 150;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(k, v.size() - 1)];
}

core::Node MakeNode(std::int64_t id, std::int64_t frame) {
  core::Node n;
  n.id = core::NodeId{id};
  n.class_id = core::ClassId{static_cast<std::int32_t>(id % 10)};
  n.colour = "red";
  n.mean_score = 0.8;
  n.observations = frame + 1;
  n.first_seen = core::Stamp{1700000000, 0};
  n.last_seen = core::Stamp{1700000000 + frame / 30, static_cast<std::uint32_t>((frame % 30) * 33333333)};
  n.first_robot = "robot-0";
  n.last_robot = "robot-" + std::to_string(frame % kRobots);
  n.existence_belief = 0.95;
  return n;
}

core::Edge MakeEdge(std::int64_t i, std::int64_t j, std::int64_t frame) {
  core::Edge e;
  e.i = core::NodeId{i};
  e.j = core::NodeId{j};
  e.d = Eigen::Vector3d(0.47 * static_cast<double>(j - i), 1.5, 0.1);
  e.cov = Eigen::Matrix3d::Identity() * (0.01 + 1.0 / static_cast<double>(frame + 10));
  e.n_obs = frame + 1;
  return e;
}

// The hallway: node k joined to k+1, k+2 and, for even k, k+3 — 150 nodes,
// ~375 edges, like 150 objects along 70 m.
WriteBatch InitialMap() {
  WriteBatch b;
  for (int k = 1; k <= kInitialNodes; ++k) b.delta.upserted_nodes.push_back(MakeNode(k, 0));
  for (int k = 1; k <= kInitialNodes; ++k) {
    for (int step : {1, 2, 3}) {
      if (step == 3 && k % 2 && k > 9) continue;
      if (k + step <= kInitialNodes) b.delta.upserted_edges.push_back(MakeEdge(k, k + step, 0));
    }
  }
  return b;
}

// Frame f: 8 node updates and 20 edge refinements in a window that walks the
// hallway, a new node (joined to two neighbours) every 10 frames, the seq.
struct FrameMaker {
  std::int64_t next_id = kInitialNodes + 1;
  WriteBatch Make(std::int64_t f) {
    WriteBatch b;
    const std::int64_t w = 1 + (f / 3) % (kInitialNodes - 12);
    for (int k = 0; k < 8; ++k) b.delta.upserted_nodes.push_back(MakeNode(w + k, f));
    int edges = 0;
    if (f % 10 == 9) {
      const std::int64_t id = next_id++;
      b.delta.upserted_nodes.push_back(MakeNode(id, f));
      b.delta.upserted_edges.push_back(MakeEdge(w, id, f));
      b.delta.upserted_edges.push_back(MakeEdge(w + 1, id, f));
      edges = 2;
    }
    for (std::int64_t i = w; edges < 20; ++i) {
      for (int step = 1; step <= 3 && edges < 20; ++step) {
        b.delta.upserted_edges.push_back(MakeEdge(i, i + step, f));
        ++edges;
      }
    }
    const int robot = static_cast<int>(f % kRobots);
    b.robots.push_back(RobotRecord{"robot-" + std::to_string(robot), "boot-1", f / kRobots, 1,
                                   core::Stamp{1700000000 + f / 30, 0}, R"({"x":1.0,"y":2.0,"yaw":0.5})"});
    return b;
  }
};

std::unique_ptr<MapStore> FreshStore(const std::string& path, MapStoreOptions opt) {
  RemoveMapFiles(path);
  auto store = MapStore::Open(path, opt);
  if (!store.ok()) {
    std::fprintf(stderr, "open %s: %s\n", path.c_str(), store.status().ToString().c_str());
    std::exit(1);
  }
  WriteBatch classes;
  for (int c = 0; c < 10; ++c) classes.new_classes.push_back("class" + std::to_string(c));
  auto r = (*store)->Apply({classes, InitialMap()});
  if (!r.ok()) {
    std::fprintf(stderr, "initial map: %s\n", r.status().ToString().c_str());
    std::exit(1);
  }
  return std::move(*store);
}

// fsync latency of `dir`: 4 KiB written then synced, n times, (a) appending
// (the file grows: metadata too, like a growing WAL) with fsync, and (b)
// overwriting a preallocated file in place with fdatasync (what SQLite's
// unix VFS calls, on a WAL that was reset and is reused).
void MeasureFsync(const std::string& dir, int n) {
  const std::string p = dir + "/fsync_probe";
  char buf[4096];
  std::memset(buf, 'x', sizeof buf);
  for (int overwrite = 0; overwrite < 2; ++overwrite) {
    const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_TRUNC, 0644);
    if (overwrite) {
      for (int i = 0; i < n; ++i) {
        if (::pwrite(fd, buf, sizeof buf, static_cast<off_t>(i) * 4096) != static_cast<ssize_t>(sizeof buf)) break;
      }
      ::fsync(fd);
    }
    std::vector<double> lat;
    for (int i = 0; i < n; ++i) {
      if (::pwrite(fd, buf, sizeof buf, static_cast<off_t>(i) * 4096) != static_cast<ssize_t>(sizeof buf)) break;
      const auto t0 = Clock::now();
      if (overwrite) {
        ::fdatasync(fd);
      } else {
        ::fsync(fd);
      }
      lat.push_back(Ms(Clock::now() - t0));
    }
    ::close(fd);
    std::filesystem::remove(p);
    const char* name = overwrite ? "fdatasync_overwrite" : "fsync_append";
    std::printf("%s_ms_p50: %.2f\n%s_ms_p90: %.2f\n%s_ms_p99: %.2f\n", name, Percentile(lat, 0.5), name,
                Percentile(lat, 0.9), name, Percentile(lat, 0.99));
  }
}

// Percentiles of one CommitInfo field over `log`, printed as prefix_name_*.
template <typename F>
void PrintCommitField(const std::string& prefix, const char* name, const std::vector<CommitInfo>& log, F field) {
  std::vector<double> v;
  v.reserve(log.size());
  for (const CommitInfo& c : log) v.push_back(static_cast<double>(field(c)));
  std::printf("%s_%s_p50: %.2f\n%s_%s_p99: %.2f\n%s_%s_max: %.2f\n", prefix.c_str(), name, Percentile(v, 0.5),
              prefix.c_str(), name, Percentile(v, 0.99), prefix.c_str(), name, Percentile(v, 1.0));
}

void PrintCommits(const std::string& prefix, CommitLog& log) {
  std::lock_guard<std::mutex> lock(log.mu);
  const auto& c = log.commits;
  std::printf("%s_commits: %zu\n", prefix.c_str(), c.size());
  PrintCommitField(prefix, "batches_per_commit", c, [](const CommitInfo& i) { return i.batches; });
  PrintCommitField(prefix, "queue_ms", c, [](const CommitInfo& i) { return i.queue_ms; });
  PrintCommitField(prefix, "write_ms", c, [](const CommitInfo& i) { return i.write_ms; });
  PrintCommitField(prefix, "commit_call_ms", c, [](const CommitInfo& i) { return i.commit_ms; });
  PrintCommitField(prefix, "sync_wait_ms", c, [](const CommitInfo& i) { return i.sync_wait_ms; });
  PrintCommitField(prefix, "sync_ms", c, [](const CommitInfo& i) { return i.sync_ms; });
  PrintCommitField(prefix, "commits_per_sync", c, [](const CommitInfo& i) { return i.commits_per_sync; });
  PrintCommitField(prefix, "wal_kib", c, [](const CommitInfo& i) { return static_cast<double>(i.wal_bytes) / 1024; });
}

// Submits `frames` frames with up to `in_flight` outstanding; returns frames/s.
double Throughput(MapStore& store, int frames, int in_flight) {
  FrameMaker maker;
  std::mutex mu;
  std::condition_variable cv;
  int outstanding = 0;
  std::atomic<int> failed{0};
  const auto t0 = Clock::now();
  for (int f = 0; f < frames; ++f) {
    {
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return outstanding < in_flight; });
      ++outstanding;
    }
    store.Submit(maker.Make(f), [&](core::Status s, std::int64_t) {
      if (!s.ok()) failed.fetch_add(1);
      std::lock_guard<std::mutex> lock(mu);
      --outstanding;
      cv.notify_all();
    });
  }
  std::unique_lock<std::mutex> lock(mu);
  cv.wait(lock, [&] { return outstanding == 0; });
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (failed.load()) std::printf("!! %d frames failed\n", failed.load());
  return frames / s;
}

// Paced open loop: frame f is due at t0 + f / rate; latency is from the due
// time to the acknowledgement. The next frame is built right after a submit,
// before sleeping, so building it is not counted; the submit's lateness
// (the generator's own delay on a busy machine) is printed as send lag.
int Paced(const std::string& prefix, MapStore& store, double rate, double seconds) {
  FrameMaker maker;
  const int frames = static_cast<int>(rate * seconds);
  std::vector<double> lat(static_cast<std::size_t>(frames), -1);
  std::vector<double> lag(static_cast<std::size_t>(frames), 0);
  std::atomic<int> done{0};
  const auto t0 = Clock::now() + std::chrono::milliseconds(5);
  WriteBatch next = maker.Make(0);
  for (int f = 0; f < frames; ++f) {
    const auto due = t0 + std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 * f / rate));
    std::this_thread::sleep_until(due);
    lag[static_cast<std::size_t>(f)] = Ms(Clock::now() - due);
    store.Submit(std::move(next), [&lat, &done, due, f](core::Status s, std::int64_t) {
      lat[static_cast<std::size_t>(f)] = s.ok() ? Ms(Clock::now() - due) : 1e9;
      done.fetch_add(1);
    });
    if (f + 1 < frames) next = maker.Make(f + 1);
  }
  while (done.load() < frames) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const char* p = prefix.c_str();
  std::printf("%s_rate_fps: %.0f\n%s_frames: %d\n%s_ack_ms_p50: %.2f\n%s_ack_ms_p90: %.2f\n%s_ack_ms_p99: %.2f\n"
              "%s_ack_ms_max: %.2f\n%s_send_lag_ms_p99: %.2f\n",
              p, rate, p, frames, p, Percentile(lat, 0.5), p, Percentile(lat, 0.9), p, Percentile(lat, 0.99), p,
              Percentile(lat, 1.0), p, Percentile(lag, 0.99));
  return frames;
}

// One paced run on a fresh store, with its commit log.
void PacedRun(const std::string& prefix, const std::string& path, MapStoreOptions opt, double seconds) {
  CommitLog log;
  log.Attach(opt);
  auto store = FreshStore(path, opt);
  {
    std::lock_guard<std::mutex> lock(log.mu);
    log.commits.clear();  // the initial map's commit
  }
  const long long written_before = WriteBytes();
  const int frames = Paced(prefix, *store, 960.0, seconds);
  auto st = store->Stats();
  std::printf("%s_revisions: %lld\n%s_wal_bytes_at_end: %lld\n", prefix.c_str(), static_cast<long long>(st->revision),
              prefix.c_str(), static_cast<long long>(st->wal_bytes));
  store->Close();
  // Everything the frames cost the disk, up to the close's fold and checkpoint.
  std::printf("%s_disk_bytes_per_frame: %.0f\n", prefix.c_str(),
              static_cast<double>(WriteBytes() - written_before) / std::max(1, frames));
  PrintCommits(prefix, log);
}

std::int64_t FileSize(const std::string& p) {
  std::error_code ec;
  const auto n = std::filesystem::file_size(p, ec);
  return ec ? -1 : static_cast<std::int64_t>(n);
}

void Exec(sqlite3* db, const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::fprintf(stderr, "%s: %s\n", sql, err ? err : "?");
    sqlite3_free(err);
    std::exit(1);
  }
}

void MapBytes(const std::string& dir) {
  const std::string path = dir + "/bytes.oltsm";
  {
    auto store = FreshStore(path, Options());
    auto st = store->Stats();
    std::printf("bytes_map_nodes: %lld\nbytes_map_edges: %lld\n", static_cast<long long>(st->nodes),
                static_cast<long long>(st->edges));
    // The export the service answers GET /v1/maps/{map}/export?format=json
    // with: api::ExportJson over the committed graph and the map's settings.
    auto map = store->Load();
    core::MapSettings settings;
    settings.name = "hallway";
    settings.landmark_classes = map->class_table;
    const oltsm::api::ExportInput in{&settings, &map->graph, map->revision};
    auto json = oltsm::api::ExportJson(in);
    if (json.ok()) {
      std::printf("bytes_export_json: %zu\n", json->size());
    } else {
      std::printf("bytes_export_json: error %s\n", json.status().ToString().c_str());
    }
    store->Close();  // TRUNCATE checkpoint
  }
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  Exec(db, "VACUUM");
  sqlite3_close(db);
  std::printf("bytes_after_checkpoint_vacuum_default_page: %lld\n", static_cast<long long>(FileSize(path)));
  sqlite3_open(path.c_str(), &db);
  // The page size of a WAL database cannot change: leave WAL for the VACUUM.
  Exec(db, "PRAGMA journal_mode = DELETE; PRAGMA page_size = 1024; VACUUM");
  sqlite3_close(db);
  std::printf("bytes_after_checkpoint_vacuum_1k_page: %lld\n", static_cast<long long>(FileSize(path)));
  RemoveMapFiles(path);
}

}  // namespace

int main(int argc, char** argv) {
  std::string dir = "var/bench-storage";
  bool smoke = false;
  bool paced_only = false;
  double paced_seconds = -1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--dir" && i + 1 < argc) {
      dir = argv[++i];
    } else if (a == "--window-us" && i + 1 < argc) {
      g_window_us = std::atoi(argv[++i]);
    } else if (a == "--checkpoint-bytes" && i + 1 < argc) {
      g_checkpoint_bytes = std::atoll(argv[++i]);
    } else if (a == "--paced-seconds" && i + 1 < argc) {
      paced_seconds = std::atof(argv[++i]);
    } else if (a == "--paced-only") {
      paced_only = true;
    } else if (a == "--smoke") {
      smoke = true;
    } else {
      std::fprintf(stderr,
                   "usage: bench_storage [--dir DIR] [--smoke] [--paced-only] [--paced-seconds S] [--window-us N] "
                   "[--checkpoint-bytes N]\n");
      return 2;
    }
  }
  if (paced_seconds <= 0) paced_seconds = smoke ? 3.0 : 20.0;
  std::filesystem::create_directories(dir);
  std::printf("sqlite_version: %s\nmode: %s\ndir: %s\nwindow_us: %d\ncheckpoint_wal_bytes: %lld\n",
              sqlite3_libversion(), smoke ? "smoke" : "full", dir.c_str(), g_window_us,
              static_cast<long long>(g_checkpoint_bytes));
  MeasureFsync(dir, smoke ? 30 : 200);

  const std::string path = dir + "/bench.oltsm";
  if (!paced_only) {
    struct Mode {
      const char* prefix;
      bool pipelined;
      bool redo_log;
    };
    for (const Mode& m : {Mode{"group_commit", true, true}, Mode{"group_commit_wal", true, false},
                          Mode{"group_commit_serial", false, false}}) {
      const std::string prefix = m.prefix;
      auto store = FreshStore(path, Options(m.pipelined, m.redo_log));
      const int frames = smoke ? 3000 : 30000;
      std::printf("%s_frames: %d\n%s_in_flight: 256\n", prefix.c_str(), frames, prefix.c_str());
      std::printf("%s_acked_fps: %.0f\n", prefix.c_str(), Throughput(*store, frames, 256));
      auto st = store->Stats();
      std::printf("%s_revisions: %lld\n", prefix.c_str(), static_cast<long long>(st->revision));
    }
    {
      MapStoreOptions opt = Options(false, false);
      opt.group_commit_window_us = 0;
      auto store = FreshStore(path, opt);
      const int frames = smoke ? 100 : 1000;
      std::printf("single_commit_frames: %d\n", frames);
      std::printf("single_commit_acked_fps: %.0f\n", Throughput(*store, frames, 1));
    }
  }
  // The paced comparison: the default (the redo log) against the pipelined
  // WAL sync (the default before the twentieth session) and the serial FULL
  // commit with its 2 ms window (the store before issue 5's second round) and
  // with no window, in the same run.
  PacedRun("paced", path, Options(true, true), paced_seconds);
  PacedRun("paced_wal", path, Options(true, false), paced_seconds);
  PacedRun("paced_serial", path, Options(false, false), paced_seconds);
  {
    MapStoreOptions opt = Options(false, false);
    opt.group_commit_window_us = 0;
    PacedRun("paced_serial_window0", path, opt, paced_seconds);
  }
  RemoveMapFiles(path);
  if (!paced_only) MapBytes(dir);
  return 0;
}
