#pragma once
// Small RAII helpers over the SQLite C API, private to storage/.

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <string_view>

#include "core/status.h"

namespace oltsm::storage {

// Internal with SQLite's message for `rc` on `db`, prefixed by `what`.
core::Status SqliteError(sqlite3* db, int rc, std::string_view what);

// Runs `sql` (one or more statements, no results); Internal on failure.
core::Status Exec(sqlite3* db, const char* sql);

// Opens `path` read-write (creating it), extended result codes on, with
// `vfs` ("" = default). On failure the handle is closed.
core::Result<sqlite3*> OpenDatabase(const std::string& path, const std::string& vfs, bool create = true);

// A prepared statement; finalizes on destruction. Not thread-safe.
class Stmt {
 public:
  Stmt() = default;
  ~Stmt() { sqlite3_finalize(stmt_); }
  Stmt(Stmt&& o) noexcept : stmt_(o.stmt_) { o.stmt_ = nullptr; }
  Stmt& operator=(Stmt&& o) noexcept {
    if (this != &o) {
      sqlite3_finalize(stmt_);
      stmt_ = o.stmt_;
      o.stmt_ = nullptr;
    }
    return *this;
  }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  // Prepares `sql` on `db` (persistent when `persistent`).
  static core::Result<Stmt> Prepare(sqlite3* db, std::string_view sql, bool persistent = false);

  sqlite3_stmt* get() const { return stmt_; }
  // Resets the statement and clears its bindings.
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  void Bind(int i, std::int64_t v) { sqlite3_bind_int64(stmt_, i, v); }
  void Bind(int i, int v) { sqlite3_bind_int64(stmt_, i, v); }
  void Bind(int i, double v) { sqlite3_bind_double(stmt_, i, v); }
  void Bind(int i, std::string_view v) {
    sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  }
  void BindNull(int i) { sqlite3_bind_null(stmt_, i); }
  // Steps once: SQLITE_ROW or SQLITE_DONE, else the error code.
  int Step() { return sqlite3_step(stmt_); }
  // Steps a statement that returns no row; resets it. Internal on failure.
  core::Status Run(sqlite3* db, std::string_view what);

  std::int64_t Int(int col) const { return sqlite3_column_int64(stmt_, col); }
  double Double(int col) const { return sqlite3_column_double(stmt_, col); }
  bool IsNull(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  std::string Text(int col) const {
    const auto* p = sqlite3_column_text(stmt_, col);
    return p ? std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col)))
             : std::string();
  }

 private:
  explicit Stmt(sqlite3_stmt* s) : stmt_(s) {}
  sqlite3_stmt* stmt_ = nullptr;
};

// Reads one integer from `sql` (e.g. "PRAGMA user_version").
core::Result<std::int64_t> QueryInt(sqlite3* db, const char* sql);

// fsyncs the file at `path`, or the directory when it is one. Internal on failure.
core::Status FsyncPath(const std::string& path);

}  // namespace oltsm::storage
