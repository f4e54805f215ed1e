// Process crash (issue 5): a child writes batches and reports each batch id
// over a pipe only after the COMMIT holding it returned; the parent SIGKILLs
// it at random moments and checks, after each kill, that every reported id is
// on disk, no batch is partly visible, and integrity_check is ok.
// Iterations: OLTSM_CRASH_ITERATIONS (default 50; `make bench` runs 1000).

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <random>
#include <set>
#include <string>

#include "storage/catalog.h"
#include "storage/map_store.h"
#include "tests/storage/test_util.h"

namespace oltsm::storage {
namespace {

// Batch k writes node k (observations = k), edges (k−1, k) and (k−2, k),
// and the robot row with last_seq = k: a partial batch would show as a node
// without its edges or a robot seq that disagrees with the node count.
WriteBatch BatchFor(std::int64_t k) {
  WriteBatch b;
  core::Node n = testing::MakeNode(k, static_cast<int>(k % 3));
  n.observations = k;
  b.delta.upserted_nodes.push_back(n);
  if (k > 1) b.delta.upserted_edges.push_back(testing::MakeEdge(k - 1, k));
  if (k > 2) b.delta.upserted_edges.push_back(testing::MakeEdge(k - 2, k));
  b.robots.push_back(RobotRecord{"child", "boot", k, 1, core::Stamp{k, 0}, ""});
  return b;
}

// The child: continue after the last committed batch, forever; report ids
// after their commit. Never returns.
[[noreturn]] void ChildMain(const std::string& path, int report_fd, bool redo_log) {
  MapStoreOptions opt;
  opt.group_commit_window_us = 500;
  opt.redo_log = redo_log;
  opt.fold_interval_ms = 20;  // folds, and the log emptied, between kills
  auto store = MapStore::Open(path, opt);
  if (!store.ok()) _exit(3);
  auto map = (*store)->Load();
  if (!map.ok()) _exit(4);
  std::int64_t next = map->robots.empty() ? 1 : map->robots[0].last_seq + 1;
  for (;;) {
    // A few batches in flight at once so they share commits.
    for (int k = 0; k < 4; ++k, ++next) {
      const std::int64_t id = next;
      (*store)->Submit(BatchFor(id), [report_fd, id](core::Status s, std::int64_t) {
        if (!s.ok()) _exit(5);
        // Written after COMMIT returned; 8 bytes are atomic on a pipe.
        if (::write(report_fd, &id, sizeof id) != static_cast<ssize_t>(sizeof id)) _exit(6);
      });
    }
    usleep(200);
  }
}

int Iterations() {
  const char* env = std::getenv("OLTSM_CRASH_ITERATIONS");
  return env ? std::max(1, std::atoi(env)) : 50;
}

class CrashTest : public ::testing::TestWithParam<bool> {};  // the redo log on or off

// Every acknowledged batch survives SIGKILL at random moments, whole.
TEST_P(CrashTest, AcknowledgedBatchesSurviveSigkill) {
  const std::string dir = testing::FreshDir();
  std::string path;
  {
    auto cat = Catalog::Open(dir);
    ASSERT_TRUE(cat.ok());
    core::MapSettings s;
    s.name = "crash";
    s.landmark_classes = {"a", "b", "c"};
    auto rec = (*cat)->CreateMap(s, 1);
    ASSERT_TRUE(rec.ok());
    path = rec->file_path;
  }
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> kill_after_us(10000, 120000);
  std::int64_t max_reported = 0;
  std::int64_t total_reported = 0;
  const int iterations = Iterations();
  for (int it = 0; it < iterations; ++it) {
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(fds[0]);
      ChildMain(path, fds[1], GetParam());
    }
    ::close(fds[1]);
    ::usleep(static_cast<useconds_t>(kill_after_us(rng)));
    ASSERT_EQ(::kill(pid, SIGKILL), 0);
    int wstatus = 0;
    ASSERT_EQ(::waitpid(pid, &wstatus, 0), pid);
    ASSERT_TRUE(WIFSIGNALED(wstatus)) << "child exited early with " << WEXITSTATUS(wstatus) << " at iteration " << it;
    std::set<std::int64_t> reported;
    std::int64_t id;
    while (::read(fds[0], &id, sizeof id) == static_cast<ssize_t>(sizeof id)) reported.insert(id);
    ::close(fds[0]);
    total_reported += static_cast<std::int64_t>(reported.size());
    if (!reported.empty()) max_reported = std::max(max_reported, *reported.rbegin());

    ASSERT_EQ(testing::IntegrityCheck(path), "ok") << "iteration " << it;
    MapStoreOptions reopen;
    reopen.redo_log = GetParam();
    auto store = MapStore::Open(path, reopen);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    auto map = (*store)->Load();
    ASSERT_TRUE(map.ok()) << map.status().ToString();
    const auto n = static_cast<std::int64_t>(map->graph.node_count());
    // Commits are ordered, so the batches on disk are exactly 1..n.
    ASSERT_GE(n, max_reported) << "acknowledged batch lost at iteration " << it;
    ASSERT_EQ(map->graph.max_id().value, n);
    ASSERT_EQ(map->robots.size(), n > 0 ? 1u : 0u);
    if (n > 0) {
      ASSERT_EQ(map->robots[0].last_seq, n) << "robot row and nodes disagree: partial batch";
    }
    const std::int64_t want_edges = n >= 2 ? (n - 1) + (n - 2) : 0;
    ASSERT_EQ(static_cast<std::int64_t>(map->graph.edge_count()), want_edges) << "partial batch at iteration " << it;
    for (std::int64_t k : reported) {
      const core::Node* node = map->graph.FindNode(core::NodeId{k});
      ASSERT_NE(node, nullptr) << "acknowledged batch " << k << " lost";
      ASSERT_EQ(node->observations, k);
    }
  }
  // The test must have exercised acknowledged writes.
  EXPECT_GT(total_reported, iterations);
  RecordProperty("acknowledged_batches", static_cast<int>(total_reported));
}

INSTANTIATE_TEST_SUITE_P(Store, CrashTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "RedoLog" : "Wal"; });

}  // namespace
}  // namespace oltsm::storage
