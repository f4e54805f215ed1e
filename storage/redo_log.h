#pragma once
// The map's redo log (docs/STORAGE.md "Redo log"): what makes a write
// durable before its rows reach the map file.
//
// A frame changes ~8 node rows and ~23 edge rows spread over ~12 b-tree
// pages; committing each frame to SQLite wrote those whole pages to the WAL
// (48 KB per frame, and as much again at checkpoints). The redo log instead
// appends the batch's rows, encoded (storage/batch_codec.h, ~4 KB), and
// fsyncs that: the acknowledgement waits only for this. The folder thread
// of MapStore then applies many acknowledged batches in one SQLite
// transaction, where a page the fleet rewrites 30 times a second is written
// once, and records the last revision it folded in the same transaction.
// Recovery replays the records after that revision.
//
// Two files, <map>-redo0 and <map>-redo1, opened through the SQLite VFS the
// store uses (so fault-injecting shims see them as they see the WAL). The
// writer appends to one; once that holds rotate_bytes and the other is empty
// it switches; a file whose every record is folded (and the fold durable) is
// emptied in place, and appends overwrite it from its start. A record:
//
//   u32 magic "ORL1" | u32 payload bytes | i64 revision | u32 CRC-32C of the
//   12 bytes before it and the payload | payload
//
// Records of one file have consecutive revisions, and the two files' records
// follow each other. Reading stops at the first record that is torn, fails
// its CRC or does not continue the revisions: nothing after it was ever
// acknowledged (a record is acknowledged only once it and every record before
// it were synced).

#include <sqlite3.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::storage {

class RedoLog {
 public:
  struct Record {
    std::int64_t revision = 0;
    std::string payload;
  };

  // Opens (creating when absent) both files of `db_path` through `vfs` ("" =
  // the default) and returns the log with `recovered` set to the records
  // with revision > `after` that continue after+1, in order. The files are
  // left as they are: call Reset() once those records are folded.
  static core::Result<std::unique_ptr<RedoLog>> Open(const std::string& db_path, const std::string& vfs,
                                                     std::int64_t after, std::int64_t rotate_bytes,
                                                     std::vector<Record>* recovered);
  ~RedoLog();
  RedoLog(const RedoLog&) = delete;
  RedoLog& operator=(const RedoLog&) = delete;

  // Appends a record (written, not synced) and returns the file to sync
  // before it may be acknowledged. One appender at a time.
  core::Result<sqlite3_file*> Append(std::int64_t revision, std::string_view payload);
  // After every record ≤ `durable_revision` reached the map file durably:
  // empties the file not appended to when all its records are ≤ it (in
  // place: the file keeps its blocks for the next appends).
  void Release(std::int64_t durable_revision);
  // Empties both files in place (everything in them is folded: recovery must
  // be given a revision at least as new as theirs from now on).
  void Reset();
  // Closes and deletes both files (everything is folded).
  core::Status Remove();
  // Bytes of records not yet released in both files.
  std::int64_t bytes() const;

  // The file names of `db_path`'s log, for whoever deletes a map.
  static std::vector<std::string> FileNames(const std::string& db_path);

 private:
  struct File {
    std::string path;              // must outlive `handle` (SQLite keeps the pointer)
    sqlite3_file* handle = nullptr;
    std::int64_t size = 0;            // bytes of records since the file was last emptied
    std::int64_t first_revision = 0;  // 0 = empty
    std::int64_t last_revision = 0;
  };
  RedoLog() = default;
  static void Recycle(File& f);
  void CloseFiles();

  sqlite3_vfs* vfs_ = nullptr;
  std::int64_t rotate_bytes_ = 0;
  mutable std::mutex mutex_;  // guards files_, active_
  File files_[2];
  int active_ = 0;
  std::string buffer_;  // the appender's
};

}  // namespace oltsm::storage
