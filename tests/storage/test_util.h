#pragma once
// Helpers shared by the storage tests: a fresh directory per test inside the
// build tree (real files on the real disk; never tmpfs), and map contents.

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>
#include <string>

#include "core/graph.h"
#include "storage/map_store.h"

namespace oltsm::storage::testing {

// A new empty directory for the running test:
// <build>/tests/storage/tmp/<Suite>.<Test>[suffix].
inline std::string FreshDir(const std::string& suffix = "") {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = std::string(info->test_suite_name()) + "." + info->name() + suffix;
  for (char& c : name)
    if (c == '/') c = '_';
  const std::filesystem::path dir = std::filesystem::path(OLTSM_STORAGE_TEST_TMP) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// PRAGMA integrity_check of the file at `path` opened with the default VFS
// ("ok" when sound).
inline std::string IntegrityCheck(const std::string& path) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    return "cannot open";
  }
  std::string out;
  sqlite3_stmt* s = nullptr;
  if (sqlite3_prepare_v2(db, "PRAGMA integrity_check", -1, &s, nullptr) == SQLITE_OK) {
    while (sqlite3_step(s) == SQLITE_ROW) {
      if (!out.empty()) out += "; ";
      out += reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
    }
  } else {
    out = sqlite3_errmsg(db);
  }
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

// A node of class `cls` with every field set to values derived from `id`.
inline core::Node MakeNode(std::int64_t id, int cls) {
  core::Node n;
  n.id = core::NodeId{id};
  n.class_id = core::ClassId{cls};
  n.colour = id % 2 ? "red" : "";
  n.mean_score = 0.5 + 0.001 * static_cast<double>(id);
  n.observations = 3 * id;
  n.first_seen = core::Stamp{1700000000 + id, static_cast<std::uint32_t>(id * 1000)};
  n.last_seen = core::Stamp{1700000100 + id, 999999999};
  n.first_robot = "robot-a";
  n.last_robot = "robot-" + std::to_string(id % 3);
  n.existence_belief = 1.0 / static_cast<double>(id + 1);
  n.miss_passes = id % 5;
  n.miss_sessions = id % 2;
  n.state = id % 7 == 0 ? core::NodeState::kRetired : core::NodeState::kActive;
  n.extra_json = id % 3 ? R"({"pose":[1,2,3],"note":"caf\u00e9 \"q\""})" : "";
  return n;
}

// An edge i < j with a full symmetric covariance derived from the ids.
inline core::Edge MakeEdge(std::int64_t i, std::int64_t j) {
  core::Edge e;
  e.i = core::NodeId{i};
  e.j = core::NodeId{j};
  e.d = Eigen::Vector3d(0.1 * static_cast<double>(j - i), -1.25 + 0.01 * static_cast<double>(i), 0.3);
  e.cov << 0.04, 0.001 * static_cast<double>(i), -0.002, 0.001 * static_cast<double>(i), 0.05, 0.003, -0.002, 0.003,
      0.01;
  e.n_obs = i + j;
  e.rejected = i % 3;
  return e;
}

}  // namespace oltsm::storage::testing
