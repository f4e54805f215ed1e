#include "storage/sqlite_util.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace oltsm::storage {

core::Status SqliteError(sqlite3* db, int rc, std::string_view what) {
  std::string msg(what);
  msg += ": ";
  msg += db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  msg += " (sqlite " + std::to_string(rc) + ")";
  return core::Internal(std::move(msg));
}

core::Status Exec(sqlite3* db, const char* sql) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql, nullptr, nullptr, &err);
  if (rc == SQLITE_OK) return core::Status::Ok();
  std::string msg = std::string("sql failed: ") + (err ? err : sqlite3_errstr(rc)) + " (sqlite " +
                    std::to_string(rc) + ") in: " + std::string(sql).substr(0, 80);
  sqlite3_free(err);
  return core::Internal(std::move(msg));
}

core::Result<sqlite3*> OpenDatabase(const std::string& path, const std::string& vfs, bool create) {
  sqlite3* db = nullptr;
  int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX;
  if (create) flags |= SQLITE_OPEN_CREATE;
  const int rc = sqlite3_open_v2(path.c_str(), &db, flags, vfs.empty() ? nullptr : vfs.c_str());
  if (rc != SQLITE_OK) {
    core::Status s = SqliteError(db, rc, "open " + path);
    sqlite3_close_v2(db);
    return s;
  }
  sqlite3_extended_result_codes(db, 1);
  return db;
}

core::Result<Stmt> Stmt::Prepare(sqlite3* db, std::string_view sql, bool persistent) {
  sqlite3_stmt* s = nullptr;
  const int rc = sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()),
                                    persistent ? SQLITE_PREPARE_PERSISTENT : 0, &s, nullptr);
  if (rc != SQLITE_OK) return SqliteError(db, rc, "prepare " + std::string(sql.substr(0, 60)));
  return Stmt(s);
}

core::Status Stmt::Run(sqlite3* db, std::string_view what) {
  const int rc = sqlite3_step(stmt_);
  sqlite3_reset(stmt_);
  if (rc != SQLITE_DONE && rc != SQLITE_ROW) return SqliteError(db, rc, what);
  return core::Status::Ok();
}

core::Result<std::int64_t> QueryInt(sqlite3* db, const char* sql) {
  auto stmt = Stmt::Prepare(db, sql);
  if (!stmt.ok()) return stmt.status();
  const int rc = stmt->Step();
  if (rc != SQLITE_ROW) return SqliteError(db, rc, sql);
  return stmt->Int(0);
}

core::Status FsyncPath(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return core::Internal("open " + path + " for fsync: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) return core::Internal("fsync " + path + ": " + std::strerror(err));
  return core::Status::Ok();
}

}  // namespace oltsm::storage
