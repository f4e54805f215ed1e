#include "storage/map_store.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <future>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "storage/catalog.h"
#include "tests/storage/fault_vfs.h"
#include "tests/storage/test_util.h"

namespace oltsm::storage {
namespace {

using testing::MakeEdge;
using testing::MakeNode;

// A map file created the way the service creates one (catalog, 3 classes).
std::string NewMap(const std::string& dir) {
  auto cat = Catalog::Open(dir);
  EXPECT_TRUE(cat.ok());
  core::MapSettings s;
  s.name = "m";
  s.landmark_classes = {"door", "sign", "pillar"};
  auto rec = (*cat)->CreateMap(s, 1);
  EXPECT_TRUE(rec.ok()) << rec.status().ToString();
  return rec->file_path;
}

void ExpectNodeEq(const core::Node& a, const core::Node& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.class_id, b.class_id);
  EXPECT_EQ(a.colour, b.colour);
  EXPECT_EQ(a.mean_score, b.mean_score);
  EXPECT_EQ(a.observations, b.observations);
  EXPECT_EQ(a.first_seen, b.first_seen);
  EXPECT_EQ(a.last_seen, b.last_seen);
  EXPECT_EQ(a.first_robot, b.first_robot);
  EXPECT_EQ(a.last_robot, b.last_robot);
  EXPECT_EQ(a.existence_belief, b.existence_belief);
  EXPECT_EQ(a.miss_passes, b.miss_passes);
  EXPECT_EQ(a.miss_sessions, b.miss_sessions);
  EXPECT_EQ(a.state, b.state);
  EXPECT_EQ(a.extra_json, b.extra_json);
}

// A map with every kind of row (nodes with every field, edges with full
// covariance, a merge alias, robots, new classes, layouts) reads back equal
// after a restart, with the revision counting commits.
TEST(MapStoreTest, RoundTripEveryField) {
  const std::string path = NewMap(testing::FreshDir());
  core::Graph expected;
  {
    auto store = MapStore::Open(path);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    WriteBatch b1;
    b1.new_classes = {"bench", "billboard"};
    for (int id = 1; id <= 8; ++id) b1.delta.upserted_nodes.push_back(MakeNode(id, id % 5));
    for (int id = 1; id < 8; ++id) b1.delta.upserted_edges.push_back(MakeEdge(id, id + 1));
    b1.delta.upserted_edges.push_back(MakeEdge(1, 8));
    RobotRecord r1{"robot-a", "boot-7", 17, 2, core::Stamp{1700000500, 123456789}, R"({"x":1.5})"};
    RobotRecord r2{"robot-b", "boot-1", 3, 1, core::Stamp{1700000400, 1}, ""};
    b1.robots = {r1, r2};
    b1.layouts = {LayoutRecord{core::ComponentId{1}, 4}, LayoutRecord{core::ComponentId{9}, 1}};
    auto rev1 = (*store)->Apply({b1});
    ASSERT_TRUE(rev1.ok()) << rev1.status().ToString();
    EXPECT_EQ(*rev1, 1);

    // Merge 8 into 1: 8 becomes an alias, its edge to 7 moves to 1, 1–8 drops.
    WriteBatch b2;
    core::Node n1 = MakeNode(1, 1);
    n1.observations = 99;
    b2.delta.upserted_nodes.push_back(n1);
    b2.delta.removed_edges = {{core::NodeId{7}, core::NodeId{8}}, {core::NodeId{1}, core::NodeId{8}}};
    core::Edge moved = MakeEdge(1, 7);
    b2.delta.upserted_edges.push_back(moved);
    b2.delta.aliases.push_back({core::NodeId{8}, core::NodeId{1}});
    b2.robots = {RobotRecord{"robot-a", "boot-7", 18, 2, core::Stamp{1700000501, 5}, "{}"}};
    b2.removed_layouts = {core::ComponentId{9}};
    // Given reversed, stored flipped.
    core::Edge reversed = MakeEdge(2, 5);
    std::swap(reversed.i, reversed.j);
    reversed.d = -reversed.d;
    b2.delta.upserted_edges.push_back(reversed);
    auto rev2 = (*store)->Apply({b2});
    ASSERT_TRUE(rev2.ok()) << rev2.status().ToString();
    EXPECT_EQ(*rev2, 2);

    for (int id = 1; id <= 8; ++id) ASSERT_TRUE(expected.InsertNode(MakeNode(id, id % 5)).ok());
    for (int id = 1; id < 8; ++id) ASSERT_TRUE(expected.SetEdge(MakeEdge(id, id + 1)).ok());
    ASSERT_TRUE(expected.SetEdge(MakeEdge(1, 8)).ok());
    *expected.MutableNode(core::NodeId{1}) = n1;
    ASSERT_TRUE(expected.RemoveEdge(core::NodeId{7}, core::NodeId{8}).ok());
    ASSERT_TRUE(expected.RemoveEdge(core::NodeId{1}, core::NodeId{8}).ok());
    ASSERT_TRUE(expected.SetEdge(moved).ok());
    ASSERT_TRUE(expected.SetEdge(MakeEdge(2, 5)).ok());
    (*store)->Close();
  }
  auto store = MapStore::Open(path);
  ASSERT_TRUE(store.ok());
  auto map = (*store)->Load();
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->revision, 2);
  EXPECT_EQ((*store)->revision(), 2);
  EXPECT_EQ(map->class_table, (std::vector<std::string>{"door", "sign", "pillar", "bench", "billboard"}));
  ASSERT_EQ(map->graph.node_count(), 7u);
  EXPECT_EQ(map->graph.alias_count(), 1u);
  EXPECT_TRUE(map->graph.IsAlias(core::NodeId{8}));
  EXPECT_EQ(map->graph.Resolve(core::NodeId{8}), core::NodeId{1});
  for (core::NodeId id : expected.NodeIds()) {
    if (id == core::NodeId{8}) continue;  // merged away (the expected graph keeps it)
    const core::Node* got = map->graph.FindNode(id);
    ASSERT_NE(got, nullptr) << id.value;
    ExpectNodeEq(*got, *expected.FindNode(id));
  }
  ASSERT_EQ(map->graph.edge_count(), expected.edge_count());
  for (const core::Edge& e : expected.Edges()) {
    const core::Edge* got = map->graph.FindEdge(e.i, e.j);
    ASSERT_NE(got, nullptr) << e.i.value << "-" << e.j.value;
    EXPECT_EQ(got->i, e.i);
    EXPECT_EQ(got->j, e.j);
    EXPECT_EQ(got->d, e.d);
    EXPECT_EQ(got->cov, e.cov);
    EXPECT_EQ(got->n_obs, e.n_obs);
    EXPECT_EQ(got->rejected, e.rejected);
  }
  ASSERT_EQ(map->robots.size(), 2u);
  EXPECT_EQ(map->robots[0].robot_id, "robot-a");
  EXPECT_EQ(map->robots[0].boot_id, "boot-7");
  EXPECT_EQ(map->robots[0].last_seq, 18);
  EXPECT_EQ(map->robots[0].session_state, 2);
  EXPECT_EQ(map->robots[0].last_seen, (core::Stamp{1700000501, 5}));
  EXPECT_EQ(map->robots[0].pose_json, "{}");
  EXPECT_EQ(map->robots[1].last_seen, (core::Stamp{1700000400, 1}));
  EXPECT_EQ(map->robots[1].pose_json, "");
  ASSERT_EQ(map->layouts.size(), 1u);
  EXPECT_EQ(map->layouts[0].component, core::ComponentId{1});
  EXPECT_EQ(map->layouts[0].version, 4);
  EXPECT_EQ(testing::IntegrityCheck(path), "ok");
}

// Malformed batches are refused without writing anything and without
// turning the store read-only.
TEST(MapStoreTest, MalformedBatchIsRejectedAndNothingWritten) {
  auto store = MapStore::Open(NewMap(testing::FreshDir()));
  ASSERT_TRUE(store.ok());
  WriteBatch bad_class;
  bad_class.delta.upserted_nodes.push_back(MakeNode(1, 3));  // only 0..2 exist
  EXPECT_EQ((*store)->Apply({bad_class}).status().code(), core::StatusCode::kInvalidArgument);
  WriteBatch self_loop;
  self_loop.delta.upserted_edges.push_back(MakeEdge(2, 2));
  WriteBatch good;
  good.delta.upserted_nodes.push_back(MakeNode(1, 0));
  // One bad batch in an Apply fails the whole call.
  EXPECT_EQ((*store)->Apply({good, self_loop}).status().code(), core::StatusCode::kInvalidArgument);
  WriteBatch dup_class;
  dup_class.new_classes = {"door"};
  EXPECT_EQ((*store)->Apply({dup_class}).status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_FALSE((*store)->read_only());
  EXPECT_EQ((*store)->Load()->graph.node_count(), 0u);
  EXPECT_EQ((*store)->revision(), 0);
  // A batch may use a class it adds itself.
  WriteBatch with_class;
  with_class.new_classes = {"bench"};
  with_class.delta.upserted_nodes.push_back(MakeNode(1, 3));
  EXPECT_TRUE((*store)->Apply({with_class}).ok());
}

// Pages by class and state follow the id cursor and see every matching node
// exactly once even when nodes are added between pages.
TEST(MapStoreTest, NodesByClassPagesWithStableCursor) {
  auto store = MapStore::Open(NewMap(testing::FreshDir()));
  ASSERT_TRUE(store.ok());
  WriteBatch b;
  for (int id = 1; id <= 50; ++id) b.delta.upserted_nodes.push_back(MakeNode(id, id % 3));
  ASSERT_TRUE((*store)->Apply({b}).ok());
  std::vector<std::int64_t> seen;
  core::NodeId cursor;
  bool added = false;
  for (;;) {
    auto page = (*store)->NodesByClass(core::ClassId{1}, core::NodeState::kActive, cursor, 4);
    ASSERT_TRUE(page.ok());
    if (page->empty()) break;
    for (const core::Node& n : *page) {
      EXPECT_EQ(n.class_id, core::ClassId{1});
      EXPECT_EQ(n.state, core::NodeState::kActive);
      seen.push_back(n.id.value);
    }
    cursor = page->back().id;
    if (!added) {
      WriteBatch more;
      more.delta.upserted_nodes.push_back(MakeNode(52, 1));
      ASSERT_TRUE((*store)->Apply({more}).ok());
      added = true;
    }
  }
  std::vector<std::int64_t> want;
  for (int id = 1; id <= 52; ++id) {
    if (id == 51) continue;
    if (id % 3 == 1 && id % 7 != 0) want.push_back(id);
  }
  EXPECT_EQ(seen, want);
  auto all = (*store)->NodesByClass(std::nullopt, std::nullopt, core::NodeId{}, 10000);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->size(), 51u);
  auto retired = (*store)->NodesByClass(std::nullopt, core::NodeState::kRetired, core::NodeId{}, 100);
  ASSERT_TRUE(retired.ok());
  EXPECT_EQ(retired->size(), 7u);  // 7, 14, ..., 49
  EXPECT_EQ((*store)->NodesByClass(std::nullopt, std::nullopt, core::NodeId{}, 0).status().code(),
            core::StatusCode::kInvalidArgument);
}

// Stats count nodes by class name and state, edges, aliases, robots, and
// report the file's and the WAL's bytes.
TEST(MapStoreTest, StatsCountByClassAndState) {
  auto store = MapStore::Open(NewMap(testing::FreshDir()));
  ASSERT_TRUE(store.ok());
  WriteBatch b;
  for (int id = 1; id <= 14; ++id) b.delta.upserted_nodes.push_back(MakeNode(id, id % 2));
  b.delta.upserted_edges = {MakeEdge(1, 2), MakeEdge(2, 3)};
  b.delta.aliases = {{core::NodeId{14}, core::NodeId{2}}};
  b.robots = {RobotRecord{"r", "b", 1, 0, {}, ""}};
  ASSERT_TRUE((*store)->Apply({b}).ok());
  auto st = (*store)->Stats();
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(st->nodes, 13);  // 14 merged away
  EXPECT_EQ(st->edges, 2);
  EXPECT_EQ(st->aliases, 1);
  EXPECT_EQ(st->robots, 1);
  EXPECT_EQ(st->revision, 1);
  // Ids 1..13: odd → sign (class 1), even → door; 7 is retired.
  EXPECT_EQ(st->nodes_by_class_and_state["sign/active"], 6);
  EXPECT_EQ(st->nodes_by_class_and_state["sign/retired"], 1);
  EXPECT_EQ(st->nodes_by_class_and_state["door/active"], 6);
  EXPECT_EQ(st->nodes_by_class_and_state.count("door/retired"), 0u);
  EXPECT_GT(st->file_bytes, 0);
  EXPECT_GT(st->file_bytes + st->wal_bytes, 4096);
}

// The b-trees (tables and indexes, by name) whose pages the map file's WAL
// holds, a count per page written: what the commits since the WAL was last
// empty wrote (docs/STORAGE.md "Write volume").
std::map<std::string, int> WalPagesByTree(const std::string& path) {
  std::map<std::string, int> out;
  std::FILE* f = std::fopen((path + "-wal").c_str(), "rb");
  if (!f) return out;
  unsigned char header[32];
  if (std::fread(header, 1, sizeof header, f) != sizeof header) {
    std::fclose(f);
    return out;
  }
  const auto be32 = [](const unsigned char* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
  };
  const std::uint32_t page_size = be32(header + 8);
  std::vector<std::uint32_t> pages;
  std::vector<unsigned char> frame(24 + page_size);
  while (std::fread(frame.data(), 1, frame.size(), f) == frame.size()) pages.push_back(be32(frame.data()));
  std::fclose(f);
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, "SELECT name FROM dbstat WHERE pageno = ?1", -1, &s, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
  for (std::uint32_t page : pages) {
    sqlite3_bind_int64(s, 1, page);
    out[sqlite3_step(s) == SQLITE_ROW ? reinterpret_cast<const char*>(sqlite3_column_text(s, 0)) : "?"]++;
    sqlite3_reset(s);
  }
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

// A map of 600 nodes of three classes, written, closed (checkpointed, the
// WAL emptied) and opened again with `options`.
std::unique_ptr<MapStore> ReopenedWith600Nodes(const std::string& path, const MapStoreOptions& options) {
  {
    auto store = MapStore::Open(path, options);
    EXPECT_TRUE(store.ok());
    WriteBatch b;
    for (int id = 1; id <= 600; ++id) b.delta.upserted_nodes.push_back(MakeNode(id, id % 3));
    EXPECT_TRUE((*store)->Apply({b}).ok());
  }
  auto store = MapStore::Open(path, options);
  EXPECT_TRUE(store.ok());
  return store.ok() ? std::move(*store) : nullptr;
}

// A frame's observations change a node in place: its row is written, not
// its entry in nodes_by_class (SQLite rewrites an index whose columns an
// UPDATE sets, whatever their values). A change of class or state still
// moves the node in the index, and the file has no index by last_seen.
TEST(MapStoreTest, ObservationsRewriteTheNodeRowNotItsIndexEntry) {
  const std::string path = NewMap(testing::FreshDir());
  MapStoreOptions options;
  options.idle_truncate_ms = 60'000;  // the WAL is read below
  auto store = ReopenedWith600Nodes(path, options);
  ASSERT_TRUE(store);
  // Nodes of every class, far apart in the index; seen again.
  std::vector<core::Node> seen;
  for (int id : {3, 100, 200, 301, 400, 502}) {
    core::Node n = MakeNode(id, id % 3);
    n.observations += 1;
    n.mean_score += 0.01;
    n.last_seen.sec += 60;
    n.last_robot = "r9";
    seen.push_back(n);
  }
  WriteBatch observe;
  observe.delta.upserted_nodes = seen;
  ASSERT_TRUE(store->Apply({observe}).ok());
  ASSERT_TRUE(store->Stats().ok());  // with the redo log: folded into the file (through its WAL) first
  const auto pages = WalPagesByTree(path);
  EXPECT_GT(pages.count("nodes") ? pages.at("nodes") : 0, 0);
  EXPECT_EQ(pages.count("nodes_by_class"), 0u) << "an observation rewrote index pages";
  auto map = store->Load();
  ASSERT_TRUE(map.ok());
  for (const core::Node& n : seen) ExpectNodeEq(*map->graph.FindNode(n.id), n);

  // A class change and a retirement reach the index.
  core::Node moved = MakeNode(100, 2);  // class 100 % 3 = 1 before
  core::Node retired = MakeNode(200, 200 % 3);
  retired.state = core::NodeState::kRetired;
  WriteBatch change;
  change.delta.upserted_nodes = {moved, retired};
  ASSERT_TRUE(store->Apply({change}).ok());
  const auto ids = [&](std::optional<core::ClassId> cls, core::NodeState state) {
    std::set<std::int64_t> out;
    auto page = store->NodesByClass(cls, state, core::NodeId{}, 10000);
    EXPECT_TRUE(page.ok());
    for (const core::Node& n : *page) out.insert(n.id.value);
    return out;
  };
  EXPECT_EQ(ids(core::ClassId{2}, core::NodeState::kActive).count(100), 1u);
  EXPECT_EQ(ids(core::ClassId{1}, core::NodeState::kActive).count(100), 0u);
  EXPECT_EQ(ids(core::ClassId{200 % 3}, core::NodeState::kRetired).count(200), 1u);
  EXPECT_EQ(ids(core::ClassId{200 % 3}, core::NodeState::kActive).count(200), 0u);
  store->Close();
  auto reopened = MapStore::Open(path);
  ASSERT_TRUE(reopened.ok());
  auto again = (*reopened)->Load();
  ASSERT_TRUE(again.ok());
  ExpectNodeEq(*again->graph.FindNode(core::NodeId{100}), moved);
  ExpectNodeEq(*again->graph.FindNode(core::NodeId{200}), retired);
  ExpectNodeEq(*again->graph.FindNode(core::NodeId{301}), seen[3]);
  EXPECT_EQ(testing::IntegrityCheck(path), "ok");
}

// The redo log: batches that observe the same nodes again and again reach
// the map file in one fold, each page once, where committing each batch to
// SQLite wrote the pages every time (docs/STORAGE.md "Redo log").
TEST(MapStoreTest, TheRedoLogFoldsRepeatedRowsIntoOneWriteOfTheirPages) {
  auto node_pages = [](bool redo_log) {
    const std::string path = NewMap(testing::FreshDir(redo_log ? "_redo" : "_wal"));
    MapStoreOptions options;
    options.idle_truncate_ms = 60'000;  // the WAL is read below
    options.redo_log = redo_log;
    options.fold_interval_ms = 60'000;  // folded when Stats asks
    auto store = ReopenedWith600Nodes(path, options);
    if (!store) return -1;
    for (int k = 1; k <= 50; ++k) {
      WriteBatch observe;
      for (int id : {3, 100, 200, 301, 400, 502}) {
        core::Node n = MakeNode(id, id % 3);
        n.observations += k;
        observe.delta.upserted_nodes.push_back(n);
      }
      EXPECT_TRUE(store->Apply({observe}).ok());  // acknowledged one at a time
    }
    auto st = store->Stats();
    EXPECT_TRUE(st.ok());
    EXPECT_EQ(st->redo_bytes > 0, redo_log);  // the log is emptied only when the other file fills
    const auto pages = WalPagesByTree(path);
    auto map = store->Load();
    EXPECT_TRUE(map.ok());
    EXPECT_EQ(map->graph.FindNode(core::NodeId{301})->observations, MakeNode(301, 1).observations + 50);
    return pages.count("nodes") ? pages.at("nodes") : 0;
  };
  const int wal = node_pages(false);
  const int redo = node_pages(true);
  // Six nodes far apart: six leaf pages (and an interior one) per write.
  EXPECT_GE(wal, 50 * 6);
  EXPECT_GT(redo, 0);
  EXPECT_LE(redo, 8);
  std::printf("node pages written for 50 batches: WAL %d, redo log %d\n", wal, redo);
}

// A folder that has not caught up holds acknowledgements back once its
// backlog is full, and folds at once: nothing waits for the fold interval.
TEST(MapStoreTest, AFullFoldBacklogFoldsAtOnceAndHoldsAcknowledgementsBack) {
  const std::string path = NewMap(testing::FreshDir());
  MapStoreOptions options;
  options.redo_log = true;
  options.fold_interval_ms = 600'000;
  options.max_fold_backlog = 3;
  options.group_commit_window_us = 0;
  auto store = MapStore::Open(path, options);
  ASSERT_TRUE(store.ok());
  const auto start = std::chrono::steady_clock::now();
  for (int k = 1; k <= 12; ++k) {
    WriteBatch b;
    b.delta.upserted_nodes.push_back(MakeNode(k, 0));
    ASSERT_TRUE((*store)->Apply({b}).ok());
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(60));
  // At most the backlog is left to fold: the file already holds the rest.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* q = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, "SELECT count(*) FROM nodes", -1, &q, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(q), SQLITE_ROW);
  EXPECT_GE(sqlite3_column_int64(q, 0), 12 - 3);
  sqlite3_finalize(q);
  sqlite3_close(db);
  auto st = (*store)->Stats();
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(st->nodes, 12);
}

// Many threads submitting at once: every callback runs after a commit with
// a revision, batches share transactions, and all rows are there after a
// restart.
TEST(MapStoreTest, GroupCommitUnderConcurrentSubmitters) {
  const std::string path = NewMap(testing::FreshDir());
  constexpr int kThreads = 8;
  constexpr int kPerThread = 60;
  std::mutex mu;
  std::set<std::int64_t> revisions;
  std::atomic<int> acked{0};
  {
    MapStoreOptions opt;
    opt.group_commit_window_us = 1000;
    auto store = MapStore::Open(path, opt);
    ASSERT_TRUE(store.ok());
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        for (int k = 0; k < kPerThread; ++k) {
          const std::int64_t id = 1 + t * kPerThread + k;
          WriteBatch b;
          b.delta.upserted_nodes.push_back(MakeNode(id, 0));
          b.robots.push_back(RobotRecord{"robot-" + std::to_string(t), "boot", k, 1, {}, ""});
          (*store)->Submit(std::move(b), [&](core::Status s, std::int64_t rev) {
            EXPECT_TRUE(s.ok()) << s.ToString();
            std::lock_guard<std::mutex> lock(mu);
            revisions.insert(rev);
            acked.fetch_add(1);
          });
          if (k % 10 == 0) std::this_thread::sleep_for(std::chrono::microseconds(300));
        }
      });
    }
    for (auto& th : threads) th.join();
    (*store)->Close();  // drains and commits the queue
    EXPECT_EQ(acked.load(), kThreads * kPerThread);
    // Each commit bumps the revision once; batches shared commits.
    EXPECT_LT(static_cast<int>(revisions.size()), kThreads * kPerThread);
    EXPECT_EQ(*revisions.rbegin(), static_cast<std::int64_t>(revisions.size()));
  }
  auto store = MapStore::Open(path);
  ASSERT_TRUE(store.ok());
  auto map = (*store)->Load();
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->graph.node_count(), static_cast<std::size_t>(kThreads * kPerThread));
  ASSERT_EQ(map->robots.size(), static_cast<std::size_t>(kThreads));
  for (const RobotRecord& r : map->robots) EXPECT_EQ(r.last_seq, kPerThread - 1);
  EXPECT_EQ(map->revision, static_cast<std::int64_t>(revisions.size()));
  // Close checkpointed with TRUNCATE: the WAL is empty.
  EXPECT_EQ(std::filesystem::file_size(path + "-wal"), 0u);
}

// In both sync modes (pipelined WAL sync, serial FULL commit) callbacks run
// one at a time in commit order, each after its commit was synced, and the
// commit observer accounts for every batch.
TEST(MapStoreTest, AcknowledgementsFollowCommitOrderInBothSyncModes) {
  for (const bool pipelined : {true, false}) {
    SCOPED_TRACE(pipelined ? "pipelined" : "serial");
    const std::string path = NewMap(testing::FreshDir(pipelined ? "_pipelined" : "_serial"));
    constexpr int kBatches = 300;
    std::mutex mu;
    std::vector<CommitInfo> commits;
    std::vector<std::int64_t> ack_revisions;
    std::atomic<bool> concurrent_callback{false};
    std::atomic<int> in_callback{0};
    MapStoreOptions opt;
    opt.pipelined_sync = pipelined;
    opt.group_commit_window_us = 500;
    opt.commit_observer = [&](const CommitInfo& c) {
      std::lock_guard<std::mutex> lock(mu);
      commits.push_back(c);
    };
    {
      auto store = MapStore::Open(path, opt);
      ASSERT_TRUE(store.ok());
      MapStore* raw = store->get();
      std::vector<std::thread> threads;
      for (int t = 0; t < 2; ++t) {
        threads.emplace_back([&, t] {
          for (int k = 0; k < kBatches / 2; ++k) {
            WriteBatch b;
            b.delta.upserted_nodes.push_back(MakeNode(1 + t * (kBatches / 2) + k, 0));
            raw->Submit(std::move(b), [&](core::Status s, std::int64_t rev) {
              if (in_callback.fetch_add(1) != 0) concurrent_callback = true;
              EXPECT_TRUE(s.ok()) << s.ToString();
              // The acknowledged revision is already the store's revision.
              EXPECT_GE(raw->revision(), rev);
              {
                std::lock_guard<std::mutex> lock(mu);
                ack_revisions.push_back(rev);
              }
              in_callback.fetch_sub(1);
            });
            if (k % 25 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
          }
        });
      }
      for (auto& th : threads) th.join();
      (*store)->Close();
    }
    EXPECT_FALSE(concurrent_callback);
    ASSERT_EQ(ack_revisions.size(), static_cast<std::size_t>(kBatches));
    EXPECT_TRUE(std::is_sorted(ack_revisions.begin(), ack_revisions.end()));
    int observed = 0;
    for (const CommitInfo& c : commits) {
      observed += c.batches;
      if (pipelined) {
        EXPECT_GE(c.commits_per_sync, 1);
      } else {
        EXPECT_EQ(c.commits_per_sync, 0);
      }
    }
    EXPECT_EQ(observed, kBatches);
    EXPECT_EQ(static_cast<std::int64_t>(commits.size()), ack_revisions.back());
    auto store = MapStore::Open(path);
    ASSERT_TRUE(store.ok());
    auto map = (*store)->Load();
    ASSERT_TRUE(map.ok());
    EXPECT_EQ(map->graph.node_count(), static_cast<std::size_t>(kBatches));
  }
}

// SubmitTimed reports the disk's share of each batch's time in the store
// (what admission by sojourn discounts). On a disk whose WAL sync takes
// 60 ms, in both sync modes: every batch's share covers its sync (≥ 60 ms)
// and never exceeds the batch's whole time from Submit to its callback; a
// batch submitted while another's sync runs waits on the disk before its
// own transaction (pipelined: held back for that sync, up to the group
// window; serial: behind the COMMIT that fsyncs).
TEST(MapStoreTest, SubmitTimedReportsTheDisksShare) {
  testing::FaultVfs& vfs = testing::FaultVfs::Get();
  vfs.Reset();
  constexpr auto kSync = std::chrono::milliseconds(60);
  for (const bool pipelined : {true, false}) {
    SCOPED_TRACE(pipelined ? "pipelined" : "serial");
    const std::string path = NewMap(testing::FreshDir(pipelined ? "_dw_pipelined" : "_dw_serial"));
    MapStoreOptions opt;
    opt.pipelined_sync = pipelined;
    opt.group_commit_window_us = 2000;
    opt.vfs_name = testing::FaultVfs::kName;
    auto store = MapStore::Open(path, opt);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    {  // the WAL's first commit (SQLite syncs its header inside that COMMIT)
      WriteBatch first;
      first.delta.upserted_nodes.push_back(MakeNode(100, 0));
      ASSERT_TRUE((*store)->Apply({first}).ok());
    }
    vfs.SetWalSyncDelay(kSync);
    struct Seen {
      double sojourn_ms = -1;
      MapStore::DiskWait disk;
      bool ok = false;
      bool durable_in_order = false;
    };
    constexpr int kBatches = 4;
    std::mutex mu;
    std::vector<Seen> seen(kBatches);
    for (int k = 0; k < kBatches; ++k) {
      WriteBatch b;
      b.delta.upserted_nodes.push_back(MakeNode(1 + k, 0));
      const auto submitted = std::chrono::steady_clock::now();
      (*store)->SubmitTimed(std::move(b), [&, k, submitted](core::Status st, std::int64_t, const MapStore::DiskWait& d) {
        std::lock_guard<std::mutex> lock(mu);
        seen[k].ok = st.ok();
        seen[k].disk = d;
        const auto now = std::chrono::steady_clock::now();
        seen[k].sojourn_ms = std::chrono::duration<double, std::milli>(now - submitted).count();
        // Durable after its sync, before its callback.
        seen[k].durable_in_order = d.durable_at - submitted >= std::chrono::milliseconds(60) && d.durable_at <= now;
      });
      // The next batch arrives while this one's sync runs.
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    (*store)->Close();
    vfs.SetWalSyncDelay(std::chrono::microseconds(0));
    for (int k = 0; k < kBatches; ++k) {
      SCOPED_TRACE(k);
      ASSERT_TRUE(seen[k].ok);
      EXPECT_GE(seen[k].disk.sync_ms, 60.0);
      EXPECT_LE(seen[k].disk.total_ms(), seen[k].sojourn_ms + 0.01);
      EXPECT_TRUE(seen[k].durable_in_order);
    }
    // The second batch queued 10 ms into the first one's 60 ms sync.
    EXPECT_GT(seen[1].disk.held_ms, 0.5);
  }
  vfs.Reset();
}

// Busy (past the map's capacity), a sync starts no sooner than
// busy_sync_interval_us after the last one began: batches written meanwhile
// wait and share one fsync. No longer busy, the held sync starts at once;
// Close does not wait for the interval either. In both durable modes (the
// redo log's sync, the pipelined WAL sync). The interval here is 10 min, so
// a batch acknowledged within the test was released, never timed out.
TEST(MapStoreTest, BusySyncsWaitForTheIntervalAndShareOneFsync) {
  for (const bool redo : {true, false}) {
    SCOPED_TRACE(redo ? "redo log" : "pipelined WAL");
    MapStoreOptions opt;
    opt.redo_log = redo;
    opt.busy_sync_interval_us = 600'000'000;
    auto store = MapStore::Open(NewMap(testing::FreshDir(redo ? "_busy_redo" : "_busy_wal")), opt);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    MapStore& s = **store;
    std::mutex mu;
    std::vector<std::promise<std::chrono::steady_clock::time_point>> durable(7);
    auto submit = [&](int k) {
      WriteBatch b;
      b.delta.upserted_nodes.push_back(MakeNode(1 + k, 0));
      s.SubmitTimed(std::move(b), [&, k](core::Status st, std::int64_t, const MapStore::DiskWait& d) {
        EXPECT_TRUE(st.ok()) << st.ToString();
        std::lock_guard<std::mutex> lock(mu);
        durable[k].set_value(d.durable_at);
      });
    };
    std::vector<std::future<std::chrono::steady_clock::time_point>> at;
    for (auto& p : durable) at.push_back(p.get_future());
    // Not busy: synced and acknowledged at once, one after the other.
    EXPECT_FALSE(s.busy());
    submit(0);
    ASSERT_EQ(at[0].wait_for(std::chrono::seconds(30)), std::future_status::ready);
    submit(1);
    ASSERT_EQ(at[1].wait_for(std::chrono::seconds(30)), std::future_status::ready);
    // Busy, within the interval of the last sync: held.
    s.SetBusy(true);
    EXPECT_TRUE(s.busy());
    for (int k = 2; k < 6; ++k) {
      submit(k);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    for (int k = 2; k < 6; ++k) EXPECT_EQ(at[k].wait_for(std::chrono::seconds(0)), std::future_status::timeout) << k;
    // Released: the four share one sync.
    s.SetBusy(false);
    for (int k = 2; k < 6; ++k) ASSERT_EQ(at[k].wait_for(std::chrono::seconds(30)), std::future_status::ready) << k;
    const auto shared = at[2].get();
    for (int k = 3; k < 6; ++k) EXPECT_EQ(at[k].get(), shared) << k;
    // Busy again, then closed: the held batch is synced and acknowledged.
    s.SetBusy(true);
    submit(6);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    EXPECT_EQ(at[6].wait_for(std::chrono::seconds(0)), std::future_status::timeout);
    s.Close();
    ASSERT_EQ(at[6].wait_for(std::chrono::seconds(0)), std::future_status::ready);
    at[6].get();
    auto reopened = MapStore::Open(s.path());
    ASSERT_TRUE(reopened.ok());
    auto map = (*reopened)->Load();
    ASSERT_TRUE(map.ok());
    EXPECT_EQ(map->graph.node_count(), 7u);
  }
}

// While busy the folder rests between slices of its work (here a slice is
// 1 µs: it rests after every batch); not busy, it folds in one go. Either
// way every acknowledged batch reaches the map file, and a reader that waits
// for the fold gets everything acknowledged before it.
TEST(MapStoreTest, BusyFoldsRestBetweenSlicesAndLoseNothing) {
  MapStoreOptions opt;
  opt.fold_interval_ms = 0;  // fold whatever is acknowledged, at once
  opt.busy_fold_slice_us = 1;
  opt.busy_sync_interval_us = 0;  // the syncs as when not busy: only the fold differs
  auto store = MapStore::Open(NewMap(testing::FreshDir("_busy_fold")), opt);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  MapStore& s = **store;
  auto submit_all = [&](int from, int to) {
    std::vector<std::future<void>> acked;
    for (int k = from; k < to; ++k) {
      auto done = std::make_shared<std::promise<void>>();
      acked.push_back(done->get_future());
      WriteBatch b;
      for (int n = 0; n < 4; ++n) b.delta.upserted_nodes.push_back(MakeNode(1 + 4 * k + n, 0));
      s.Submit(std::move(b), [done](core::Status st, std::int64_t) {
        EXPECT_TRUE(st.ok()) << st.ToString();
        done->set_value();
      });
    }
    for (auto& f : acked) ASSERT_EQ(f.wait_for(std::chrono::seconds(60)), std::future_status::ready);
  };
  // Folded without a reader asking: the folder's own pace.
  auto wait_folded = [&] {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (s.fold_progress().folded_revision < s.revision() && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_EQ(s.fold_progress().folded_revision, s.revision());
  };
  submit_all(0, 100);
  wait_folded();
  EXPECT_EQ(s.fold_progress().rests, 0);  // not busy: no rest
  s.SetBusy(true);
  ASSERT_TRUE(s.busy());
  submit_all(100, 200);
  wait_folded();
  const MapStore::FoldProgress busy = s.fold_progress();
  EXPECT_GT(busy.rests, 0);
  EXPECT_GT(busy.rested_ms, 0.0);
  // A reader waits for the fold of everything acknowledged before it.
  submit_all(200, 300);
  auto stats = s.Stats();
  ASSERT_TRUE(stats.ok()) << stats.status().ToString();
  EXPECT_GE(s.fold_progress().folded_revision, s.revision());
  s.SetBusy(false);
  const std::int64_t rests = s.fold_progress().rests;
  submit_all(300, 400);
  wait_folded();
  EXPECT_EQ(s.fold_progress().rests, rests);
  s.Close();
  auto reopened = MapStore::Open(s.path());
  ASSERT_TRUE(reopened.ok());
  auto map = (*reopened)->Load();
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->graph.node_count(), 1600u);
}

// A fold applies only each row's last write of its batches (one
// transaction): the same batches folded together and committed one by one
// (no redo log) read back the same — rows written many times, an edge
// removed and written again, a merge after an edge to the merged node was
// written, a layout written and removed, robots and a new class.
TEST(MapStoreTest, AFoldWritesEachRowsLastStateOnly) {
  std::vector<WriteBatch> batches(6);
  for (int id = 1; id <= 6; ++id) batches[0].delta.upserted_nodes.push_back(MakeNode(id, id % 3));
  for (int id = 1; id < 6; ++id) batches[0].delta.upserted_edges.push_back(MakeEdge(id, id + 1));
  batches[0].robots = {RobotRecord{"r1", "b1", 1, 1, core::Stamp{100, 0}, ""}};
  batches[0].layouts = {LayoutRecord{core::ComponentId{1}, 1}};
  core::Node two = MakeNode(2, 2 % 3);
  two.observations = 5;
  batches[1].delta.upserted_nodes.push_back(two);
  core::Node three = MakeNode(3, 0);
  three.state = core::NodeState::kRetired;
  batches[1].delta.upserted_nodes.push_back(three);
  core::Edge back = MakeEdge(1, 2);  // given reversed, with a new vector
  std::swap(back.i, back.j);
  back.d = Eigen::Vector3d(-0.5, 0.25, 0);
  back.n_obs = 4;
  batches[1].delta.upserted_edges.push_back(back);
  batches[1].robots = {RobotRecord{"r1", "b1", 2, 2, core::Stamp{101, 0}, "{}"}};
  batches[2].delta.removed_edges = {{core::NodeId{4}, core::NodeId{3}}};
  core::Edge four_five = MakeEdge(4, 5);
  four_five.n_obs = 3;
  batches[2].delta.upserted_edges.push_back(four_five);
  batches[2].layouts = {LayoutRecord{core::ComponentId{1}, 2}, LayoutRecord{core::ComponentId{2}, 1}};
  // Merge 6 into 5: the edge 5–6 written in the first batch goes with it.
  core::Node five = MakeNode(5, 5 % 3);
  five.observations = 11;
  batches[3].delta.upserted_nodes.push_back(five);
  batches[3].delta.aliases.push_back({core::NodeId{6}, core::NodeId{5}});
  batches[3].robots = {RobotRecord{"r2", "b7", 1, 1, core::Stamp{102, 0}, ""}};
  core::Edge three_four = MakeEdge(3, 4);  // written again after its removal
  three_four.n_obs = 9;
  batches[4].delta.upserted_edges.push_back(three_four);
  batches[4].removed_layouts = {core::ComponentId{2}};
  batches[4].robots = {RobotRecord{"r1", "b1", 3, 2, core::Stamp{103, 0}, R"({"x":1})"}};
  two.observations = 9;
  batches[4].delta.upserted_nodes.push_back(two);
  batches[5].new_classes = {"hydrant"};
  batches[5].delta.upserted_nodes.push_back(MakeNode(7, 3));
  batches[5].delta.upserted_edges.push_back(MakeEdge(5, 7));

  auto write = [&](bool redo, const std::string& suffix) {
    MapStoreOptions opt;
    opt.redo_log = redo;
    opt.fold_interval_ms = 600'000;  // with the redo log: one fold, at Close
    const std::string path = NewMap(testing::FreshDir(suffix));
    auto store = MapStore::Open(path, opt);
    EXPECT_TRUE(store.ok()) << store.status().ToString();
    for (const WriteBatch& b : batches) {
      auto rev = (*store)->Apply({b});
      EXPECT_TRUE(rev.ok()) << rev.status().ToString();
    }
    (*store)->Close();
    if (redo) {
      EXPECT_GT((*store)->fold_progress().coalesced, 0);
    }
    auto reopened = MapStore::Open(path);
    EXPECT_TRUE(reopened.ok());
    auto map = (*reopened)->Load();
    EXPECT_TRUE(map.ok()) << map.status().ToString();
    return std::move(*map);
  };
  const LoadedMap folded = write(true, "_fold_last");
  const LoadedMap each = write(false, "_fold_each");
  EXPECT_EQ(folded.revision, each.revision);
  EXPECT_EQ(folded.class_table, each.class_table);
  ASSERT_EQ(folded.graph.node_count(), each.graph.node_count());
  ASSERT_EQ(folded.graph.node_count(), 6u);
  for (core::NodeId id : each.graph.NodeIds()) {
    const core::Node* got = folded.graph.FindNode(id);
    ASSERT_NE(got, nullptr) << id.value;
    ExpectNodeEq(*got, *each.graph.FindNode(id));
  }
  EXPECT_EQ(folded.graph.FindNode(core::NodeId{2})->observations, 9);
  EXPECT_TRUE(folded.graph.IsAlias(core::NodeId{6}));
  ASSERT_EQ(folded.graph.edge_count(), each.graph.edge_count());
  EXPECT_EQ(folded.graph.edge_count(), 5u);  // 1–2, 2–3, 3–4 (again), 4–5, 5–7
  for (const core::Edge& e : each.graph.Edges()) {
    const core::Edge* got = folded.graph.FindEdge(e.i, e.j);
    ASSERT_NE(got, nullptr) << e.i.value << "-" << e.j.value;
    EXPECT_EQ(got->d, e.d);
    EXPECT_EQ(got->cov, e.cov);
    EXPECT_EQ(got->n_obs, e.n_obs);
  }
  ASSERT_EQ(folded.robots.size(), each.robots.size());
  for (std::size_t k = 0; k < each.robots.size(); ++k) {
    EXPECT_EQ(folded.robots[k].robot_id, each.robots[k].robot_id);
    EXPECT_EQ(folded.robots[k].last_seq, each.robots[k].last_seq);
    EXPECT_EQ(folded.robots[k].pose_json, each.robots[k].pose_json);
  }
  ASSERT_EQ(folded.layouts.size(), each.layouts.size());
  ASSERT_EQ(folded.layouts.size(), 1u);
  EXPECT_EQ(folded.layouts[0].version, 2);
}

// Submit after Close answers Unavailable at once on the caller's thread.
TEST(MapStoreTest, SubmitAfterCloseIsUnavailable) {
  auto store = MapStore::Open(NewMap(testing::FreshDir()));
  ASSERT_TRUE(store.ok());
  (*store)->Close();
  bool called = false;
  WriteBatch b;
  b.delta.upserted_nodes.push_back(MakeNode(1, 0));
  (*store)->Submit(b, [&](core::Status s, std::int64_t) {
    called = true;
    EXPECT_EQ(s.code(), core::StatusCode::kUnavailable);
    EXPECT_GT(s.retry_after_ms(), 0);
  });
  EXPECT_TRUE(called);
  EXPECT_EQ((*store)->Load().status().code(), core::StatusCode::kUnavailable);
}

// A snapshot is a complete, compact map file holding the committed state,
// with no .tmp left behind.
TEST(MapStoreTest, SnapshotIsACompleteCopy) {
  const std::string dir = testing::FreshDir();
  auto store = MapStore::Open(NewMap(dir));
  ASSERT_TRUE(store.ok());
  WriteBatch b;
  for (int id = 1; id <= 20; ++id) b.delta.upserted_nodes.push_back(MakeNode(id, 2));
  b.delta.upserted_edges = {MakeEdge(3, 4)};
  ASSERT_TRUE((*store)->Apply({b}).ok());
  const std::string snap = dir + "/snap.oltsm";
  ASSERT_TRUE((*store)->Snapshot(snap).ok());
  EXPECT_FALSE(std::filesystem::exists(snap + ".tmp"));
  // Writes after the snapshot are not in it.
  WriteBatch later;
  later.delta.upserted_nodes.push_back(MakeNode(21, 0));
  ASSERT_TRUE((*store)->Apply({later}).ok());
  EXPECT_EQ(testing::IntegrityCheck(snap), "ok");
  auto copy = MapStore::Open(snap);
  ASSERT_TRUE(copy.ok()) << copy.status().ToString();
  auto map = (*copy)->Load();
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->graph.node_count(), 20u);
  EXPECT_EQ(map->graph.edge_count(), 1u);
  EXPECT_EQ(map->revision, 1);
  // Snapshotting over an existing file replaces it.
  ASSERT_TRUE((*store)->Snapshot(snap).ok());
}

}  // namespace
}  // namespace oltsm::storage
