#pragma once
// A test VFS shim over the default unix VFS for power-loss and I/O-fault
// tests (docs/STORAGE.md "Power loss").
//
// Model: for every main database and WAL file (and redo log file) it keeps the *durable image*
// (the content as of the file's last xSync) and the writes made since. A
// power cut at any moment leaves the durable image plus some of those
// pending writes: none, all, a random subset in random order, or a prefix
// with the next write torn at a 512-byte sector. xTruncate and xDelete are
// taken as durable at once (they follow syncs in SQLite's protocol; see the
// doc). WriteCrashImageLocked() writes such an image to copies that the test
// then opens with the default VFS. The shim can also fail the Nth xWrite or
// xSync of the WAL with an I/O error, or make every WAL xSync slow.

#include <sqlite3.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <vector>

namespace oltsm::storage::testing {

enum class CrashMode { kDropPending, kAllPending, kSubsetReordered, kTornPrefix };

class FaultVfs {
 public:
  // Registers (once) and returns the shim named "oltsm_fault" wrapping the
  // default VFS. Not made the default.
  static FaultVfs& Get();
  static constexpr const char* kName = "oltsm_fault";

  // Called before every xWrite to a tracked file, with the write's index
  // (1, 2, ...) since Reset(), under the shim's lock: the hook may call only
  // the *Locked methods of this class (and open other files with the default
  // VFS).
  using CrashHook = std::function<void(std::int64_t write_index)>;

  // Forgets tracked files, hooks, faults and counters.
  void Reset();
  void SetCrashHook(CrashHook hook);
  // Makes the `n`th xWrite (resp. xSync) of a WAL file since Reset() fail
  // with SQLITE_IOERR_WRITE (resp. SQLITE_IOERR_FSYNC); 0 = never.
  void FailWalWriteAt(std::int64_t n);
  void FailWalSyncAt(std::int64_t n);
  // Makes every xSync of a WAL file take `delay` longer (a slow disk).
  void SetWalSyncDelay(std::chrono::microseconds delay);
  std::int64_t faults_injected() const;
  // xWrite and xSync calls to WAL files since Reset(): a test that fails
  // the Nth of a run counts from these.
  std::int64_t wal_writes() const;
  std::int64_t wal_syncs() const;

  // Writes the power-cut image of `db_path` (and of its -wal and redo log
  // files -redo0, -redo1 if tracked) to `out_path` (and out_path + the same
  // suffixes), removing any out_path + "-shm". The redo log files are
  // opened as WAL files: they count as the WAL for the faults below.
  void WriteCrashImageLocked(const std::string& db_path, const std::string& out_path, CrashMode mode,
                             std::mt19937& rng);

 private:
  friend struct FaultVfsGlue;
  struct Pending {
    std::int64_t offset;
    std::vector<char> bytes;
  };
  struct Tracked {
    std::vector<char> durable;
    std::vector<Pending> pending;
    bool exists = true;
  };
  static void Apply(std::vector<char>& image, const Pending& w, std::size_t len);

  mutable std::mutex mutex_;  // guards everything below
  std::map<std::string, Tracked> files_;
  CrashHook hook_;
  std::int64_t writes_ = 0;
  std::int64_t wal_writes_ = 0;
  std::int64_t wal_syncs_ = 0;
  std::int64_t fail_wal_write_at_ = 0;
  std::int64_t fail_wal_sync_at_ = 0;
  std::int64_t faults_ = 0;
  std::chrono::microseconds wal_sync_delay_{0};
};

}  // namespace oltsm::storage::testing
