#include "storage/migrations.h"

#include <sqlite3.h>

#include "storage/sqlite_util.h"

namespace oltsm::storage {
namespace {

const char* SchemaName(Schema schema) { return schema == Schema::kCatalog ? "catalog" : "map"; }
std::int32_t ApplicationId(Schema schema) {
  return schema == Schema::kCatalog ? kCatalogApplicationId : kMapApplicationId;
}

}  // namespace

core::Status ApplyMigrations(sqlite3* db, Schema schema, int target_version) {
  const std::span<const Migration> migrations = Migrations(schema);
  const int latest = static_cast<int>(migrations.size());
  if (target_version < 0) target_version = latest;
  if (target_version > latest) {
    return core::InvalidArgument("target schema version " + std::to_string(target_version) +
                                 " is newer than this binary's " + std::to_string(latest));
  }
  auto app_id = QueryInt(db, "PRAGMA application_id");
  if (!app_id.ok()) return app_id.status();
  auto user_version = QueryInt(db, "PRAGMA user_version");
  if (!user_version.ok()) return user_version.status();
  const auto current = static_cast<int>(*user_version);

  if (*app_id != ApplicationId(schema)) {
    // A fresh file has application_id 0 and user_version 0 and no tables.
    auto tables = QueryInt(db, "SELECT count(*) FROM sqlite_schema");
    if (!tables.ok()) return tables.status();
    if (*app_id != 0 || current != 0 || *tables != 0) {
      return core::FailedPrecondition(std::string("not an OLTSM ") + SchemaName(schema) +
                                      " file (application_id " + std::to_string(*app_id) + ", expected " +
                                      std::to_string(ApplicationId(schema)) + ")");
    }
  }
  if (current > latest) {
    return core::FailedPrecondition(std::string("the ") + SchemaName(schema) + " file has schema version " +
                                    std::to_string(current) + ", newer than this binary supports (" +
                                    std::to_string(latest) + "); upgrade the server");
  }
  for (int v = current + 1; v <= target_version; ++v) {
    const Migration& m = migrations[static_cast<std::size_t>(v - 1)];
    OLTSM_RETURN_IF_ERROR(Exec(db, "BEGIN IMMEDIATE"));
    // PRAGMA application_id / user_version are transactional: they write the
    // database header page inside this transaction.
    std::string sql = m.sql;
    sql += "\n;PRAGMA application_id = " + std::to_string(ApplicationId(schema)) +
           ";\nPRAGMA user_version = " + std::to_string(v) + ";";
    core::Status s = Exec(db, sql.c_str());
    if (s.ok()) s = Exec(db, "COMMIT");
    if (!s.ok()) {
      (void)Exec(db, "ROLLBACK");
      return core::Internal(std::string(SchemaName(schema)) + " migration " + m.name + " failed: " + s.message());
    }
  }
  return core::Status::Ok();
}

}  // namespace oltsm::storage
