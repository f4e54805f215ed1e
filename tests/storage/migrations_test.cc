#include "storage/migrations.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <string>

#include "storage/map_store.h"
#include "tests/storage/test_util.h"

namespace oltsm::storage {
namespace {

sqlite3* OpenRaw(const std::string& path) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  return db;
}

std::int64_t Int(sqlite3* db, const char* sql) {
  sqlite3_stmt* s = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql, -1, &s, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
  EXPECT_EQ(sqlite3_step(s), SQLITE_ROW);
  const std::int64_t v = sqlite3_column_int64(s, 0);
  sqlite3_finalize(s);
  return v;
}

void RunSql(sqlite3* db, const char* sql) { ASSERT_EQ(sqlite3_exec(db, sql, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db); }

// Embedded migrations are numbered 1, 2, ... and carry SQL text.
TEST(MigrationsTest, EmbeddedFilesAreNumberedInOrder) {
  for (Schema schema : {Schema::kCatalog, Schema::kMap}) {
    const auto list = Migrations(schema);
    ASSERT_FALSE(list.empty());
    EXPECT_EQ(LatestVersion(schema), static_cast<int>(list.size()));
    for (std::size_t i = 0; i < list.size(); ++i) {
      EXPECT_EQ(list[i].version, static_cast<int>(i + 1));
      const std::string sql = list[i].sql;
      EXPECT_TRUE(sql.find("CREATE") != std::string::npos || sql.find("DROP") != std::string::npos) << list[i].name;
    }
  }
}

// A fresh file gets every migration, the application id and user_version.
TEST(MigrationsTest, FreshFileGetsLatestSchema) {
  const std::string path = testing::FreshDir() + "/m.oltsm";
  sqlite3* db = OpenRaw(path);
  ASSERT_TRUE(ApplyMigrations(db, Schema::kMap).ok());
  EXPECT_EQ(Int(db, "PRAGMA user_version"), LatestVersion(Schema::kMap));
  EXPECT_EQ(Int(db, "PRAGMA application_id"), kMapApplicationId);
  EXPECT_EQ(Int(db, "SELECT count(*) FROM sqlite_schema WHERE name = 'layouts'"), 1);
  EXPECT_EQ(Int(db, "SELECT count(*) FROM sqlite_schema WHERE name = 'nodes_by_last_seen'"), 0);
  EXPECT_EQ(Int(db, "SELECT count(*) FROM sqlite_schema WHERE name = 'nodes_by_class'"), 1);
  // Applying again is a no-op.
  ASSERT_TRUE(ApplyMigrations(db, Schema::kMap).ok());
  EXPECT_EQ(Int(db, "PRAGMA user_version"), LatestVersion(Schema::kMap));
  sqlite3_close(db);
}

// A map file at the previous version, holding rows, opens with the current
// code: migrated to the latest version with its data intact.
TEST(MigrationsTest, UpgradeFromPreviousVersionKeepsData) {
  const int latest = LatestVersion(Schema::kMap);
  ASSERT_GE(latest, 2);
  const std::string path = testing::FreshDir() + "/m.oltsm";
  {
    sqlite3* db = OpenRaw(path);
    ASSERT_TRUE(ApplyMigrations(db, Schema::kMap, latest - 1).ok());
    ASSERT_EQ(Int(db, "PRAGMA user_version"), latest - 1);
    // Rows written with the v1 schema, by hand, as an old binary would.
    RunSql(db, "INSERT INTO classes (id, name) VALUES (0, 'door'), (1, 'sign')");
    RunSql(db,
        "INSERT INTO nodes VALUES (1, 0, 'red', 0.9, 4, 10, 5, 20, 6, 'r1', 'r2', 0.8, 1, 1, 0, '{\"a\":1}'),"
        " (2, 1, '', 0.7, 2, 11, 0, 21, 0, 'r1', 'r1', 1.0, 0, 0, 1, '')");
    RunSql(db, "INSERT INTO edges VALUES (1, 2, 1.5, -2.0, 0.25, 0.1, 0.01, 0.0, 0.2, 0.02, 0.05, 7, 1)");
    RunSql(db, "INSERT INTO robots VALUES ('r1', 'boot-1', 41, 1, 30, 7, '{}')");
    RunSql(db, "UPDATE meta SET value = 12 WHERE key = 'revision'");
    sqlite3_close(db);
  }
  auto store = MapStore::Open(path);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  auto map = (*store)->Load();
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->revision, 12);
  EXPECT_EQ(map->class_table, (std::vector<std::string>{"door", "sign"}));
  ASSERT_EQ(map->graph.node_count(), 2u);
  const core::Node* n1 = map->graph.FindNode(core::NodeId{1});
  ASSERT_NE(n1, nullptr);
  EXPECT_EQ(n1->colour, "red");
  EXPECT_EQ(n1->extra_json, "{\"a\":1}");
  EXPECT_EQ(n1->last_seen.nanosec, 6u);
  EXPECT_EQ(map->graph.FindNode(core::NodeId{2})->state, core::NodeState::kRetired);
  const core::Edge* e = map->graph.FindEdge(core::NodeId{2}, core::NodeId{1});
  ASSERT_NE(e, nullptr);
  EXPECT_DOUBLE_EQ(e->d.y(), -2.0);
  EXPECT_DOUBLE_EQ(e->cov(2, 1), 0.02);
  EXPECT_EQ(e->n_obs, 7);
  ASSERT_EQ(map->robots.size(), 1u);
  EXPECT_EQ(map->robots[0].last_seq, 41);
  EXPECT_TRUE(map->layouts.empty());
  (*store)->Close();
  sqlite3* db = OpenRaw(path);
  EXPECT_EQ(Int(db, "PRAGMA user_version"), latest);
  sqlite3_close(db);
}

// A database written by a newer binary is refused, naming both versions.
TEST(MigrationsTest, NewerSchemaIsRefused) {
  const std::string path = testing::FreshDir() + "/m.oltsm";
  const int latest = LatestVersion(Schema::kMap);
  {
    sqlite3* db = OpenRaw(path);
    ASSERT_TRUE(ApplyMigrations(db, Schema::kMap).ok());
    const std::string bump = "PRAGMA user_version = " + std::to_string(latest + 1);
    RunSql(db, bump.c_str());
    sqlite3_close(db);
  }
  auto store = MapStore::Open(path);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(store.status().message().find(std::to_string(latest + 1)), std::string::npos) << store.status().message();
  std::string known = "(";
  known += std::to_string(latest);
  known += ")";
  EXPECT_NE(store.status().message().find(known), std::string::npos)
      << store.status().message();
  // Refusing wrote nothing: the version is still the newer one.
  sqlite3* db = OpenRaw(path);
  EXPECT_EQ(Int(db, "PRAGMA user_version"), latest + 1);
  sqlite3_close(db);
}

// A catalog file is not a map file, and a foreign SQLite file is neither.
TEST(MigrationsTest, OtherFileKindsAreRefused) {
  const std::string dir = testing::FreshDir();
  {
    sqlite3* db = OpenRaw(dir + "/c.db");
    ASSERT_TRUE(ApplyMigrations(db, Schema::kCatalog).ok());
    sqlite3_close(db);
  }
  auto store = MapStore::Open(dir + "/c.db");
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), core::StatusCode::kFailedPrecondition);
  {
    sqlite3* db = OpenRaw(dir + "/foreign.db");
    RunSql(db, "CREATE TABLE t (x)");
    sqlite3_close(db);
  }
  auto foreign = MapStore::Open(dir + "/foreign.db");
  ASSERT_FALSE(foreign.ok());
  EXPECT_EQ(foreign.status().code(), core::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace oltsm::storage
