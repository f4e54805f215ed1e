#include "tests/storage/fault_vfs.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <fstream>
#include <iterator>
#include <thread>
#include <unistd.h>

namespace oltsm::storage::testing {

struct FaultFile {
  sqlite3_file base;
  sqlite3_file* real;
  std::string* path;  // tracked path, nullptr if untracked
  bool is_wal;
};

struct FaultVfsGlue {
  static sqlite3_vfs* real;
  static sqlite3_vfs vfs;
  static sqlite3_io_methods methods;

  static FaultVfs& S() { return FaultVfs::Get(); }
  static FaultFile* F(sqlite3_file* f) { return reinterpret_cast<FaultFile*>(f); }

  static int Close(sqlite3_file* f) {
    FaultFile* p = F(f);
    const int rc = p->real->pMethods ? p->real->pMethods->xClose(p->real) : SQLITE_OK;
    delete p->path;
    p->path = nullptr;
    return rc;
  }
  static int Read(sqlite3_file* f, void* buf, int n, sqlite3_int64 off) {
    return F(f)->real->pMethods->xRead(F(f)->real, buf, n, off);
  }
  static int Write(sqlite3_file* f, const void* buf, int n, sqlite3_int64 off) {
    FaultFile* p = F(f);
    if (p->path) {
      FaultVfs& s = S();
      std::lock_guard<std::mutex> lock(s.mutex_);
      if (p->is_wal && ++s.wal_writes_ == s.fail_wal_write_at_) {
        ++s.faults_;
        return SQLITE_IOERR_WRITE;
      }
      ++s.writes_;
      if (s.hook_) s.hook_(s.writes_);
      const auto* c = static_cast<const char*>(buf);
      s.files_[*p->path].pending.push_back(FaultVfs::Pending{off, std::vector<char>(c, c + n)});
    }
    return p->real->pMethods->xWrite(p->real, buf, n, off);
  }
  static int Truncate(sqlite3_file* f, sqlite3_int64 size) {
    FaultFile* p = F(f);
    if (p->path) {
      FaultVfs& s = S();
      std::lock_guard<std::mutex> lock(s.mutex_);
      FaultVfs::Tracked& t = s.files_[*p->path];
      for (const auto& w : t.pending) FaultVfs::Apply(t.durable, w, w.bytes.size());
      t.pending.clear();
      t.durable.resize(static_cast<std::size_t>(size));
    }
    return p->real->pMethods->xTruncate(p->real, size);
  }
  static int Sync(sqlite3_file* f, int flags) {
    FaultFile* p = F(f);
    if (p->path) {
      FaultVfs& s = S();
      std::chrono::microseconds delay{0};
      {
        std::lock_guard<std::mutex> lock(s.mutex_);
        if (p->is_wal) delay = s.wal_sync_delay_;
      }
      if (delay.count() > 0) std::this_thread::sleep_for(delay);  // a slow disk
      std::lock_guard<std::mutex> lock(s.mutex_);
      if (p->is_wal && ++s.wal_syncs_ == s.fail_wal_sync_at_) {
        ++s.faults_;
        return SQLITE_IOERR_FSYNC;
      }
      const int rc = p->real->pMethods->xSync(p->real, flags);
      if (rc == SQLITE_OK) {
        FaultVfs::Tracked& t = s.files_[*p->path];
        for (const auto& w : t.pending) FaultVfs::Apply(t.durable, w, w.bytes.size());
        t.pending.clear();
      }
      return rc;
    }
    return p->real->pMethods->xSync(p->real, flags);
  }
  static int FileSize(sqlite3_file* f, sqlite3_int64* size) { return F(f)->real->pMethods->xFileSize(F(f)->real, size); }
  static int Lock(sqlite3_file* f, int l) { return F(f)->real->pMethods->xLock(F(f)->real, l); }
  static int Unlock(sqlite3_file* f, int l) { return F(f)->real->pMethods->xUnlock(F(f)->real, l); }
  static int CheckReservedLock(sqlite3_file* f, int* out) {
    return F(f)->real->pMethods->xCheckReservedLock(F(f)->real, out);
  }
  static int FileControl(sqlite3_file* f, int op, void* arg) {
    return F(f)->real->pMethods->xFileControl(F(f)->real, op, arg);
  }
  static int SectorSize(sqlite3_file* f) { return F(f)->real->pMethods->xSectorSize(F(f)->real); }
  static int DeviceCharacteristics(sqlite3_file* f) {
    return F(f)->real->pMethods->xDeviceCharacteristics(F(f)->real);
  }
  static int ShmMap(sqlite3_file* f, int pg, int sz, int extend, void volatile** pp) {
    return F(f)->real->pMethods->xShmMap(F(f)->real, pg, sz, extend, pp);
  }
  static int ShmLock(sqlite3_file* f, int offset, int n, int flags) {
    return F(f)->real->pMethods->xShmLock(F(f)->real, offset, n, flags);
  }
  static void ShmBarrier(sqlite3_file* f) { F(f)->real->pMethods->xShmBarrier(F(f)->real); }
  static int ShmUnmap(sqlite3_file* f, int del) { return F(f)->real->pMethods->xShmUnmap(F(f)->real, del); }
  // No memory-mapped I/O through the shim: every write must pass xWrite.
  static int Fetch(sqlite3_file*, sqlite3_int64, int, void** pp) {
    *pp = nullptr;
    return SQLITE_OK;
  }
  static int Unfetch(sqlite3_file*, sqlite3_int64, void*) { return SQLITE_OK; }

  static int Open(sqlite3_vfs*, sqlite3_filename name, sqlite3_file* f, int flags, int* out_flags) {
    FaultFile* p = F(f);
    p->real = reinterpret_cast<sqlite3_file*>(p + 1);
    p->path = nullptr;
    p->is_wal = false;
    p->base.pMethods = nullptr;
    const int rc = real->xOpen(real, name, p->real, flags, out_flags);
    if (rc != SQLITE_OK) return rc;
    p->base.pMethods = &methods;
    if (name && (flags & (SQLITE_OPEN_MAIN_DB | SQLITE_OPEN_WAL))) {
      p->path = new std::string(name);
      p->is_wal = (flags & SQLITE_OPEN_WAL) != 0;
      FaultVfs& s = S();
      std::lock_guard<std::mutex> lock(s.mutex_);
      auto [it, fresh] = s.files_.try_emplace(*p->path);
      if (fresh || !it->second.exists) {
        // What is on disk when tracking starts is taken as durable.
        std::ifstream in(*p->path, std::ios::binary);
        it->second.durable.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        it->second.pending.clear();
        it->second.exists = true;
      }
    }
    return SQLITE_OK;
  }
  static int Delete(sqlite3_vfs*, const char* name, int sync_dir) {
    {
      FaultVfs& s = S();
      std::lock_guard<std::mutex> lock(s.mutex_);
      if (auto it = s.files_.find(name); it != s.files_.end()) {
        it->second = FaultVfs::Tracked{};
        it->second.exists = false;
      }
    }
    return real->xDelete(real, name, sync_dir);
  }
  static int Access(sqlite3_vfs*, const char* name, int flags, int* out) { return real->xAccess(real, name, flags, out); }
  static int FullPathname(sqlite3_vfs*, const char* name, int n, char* out) {
    return real->xFullPathname(real, name, n, out);
  }
  static void* DlOpen(sqlite3_vfs*, const char* name) { return real->xDlOpen(real, name); }
  static void DlError(sqlite3_vfs*, int n, char* msg) { real->xDlError(real, n, msg); }
  static void (*DlSym(sqlite3_vfs*, void* h, const char* sym))(void) { return real->xDlSym(real, h, sym); }
  static void DlClose(sqlite3_vfs*, void* h) { real->xDlClose(real, h); }
  static int Randomness(sqlite3_vfs*, int n, char* out) { return real->xRandomness(real, n, out); }
  static int Sleep(sqlite3_vfs*, int us) { return real->xSleep(real, us); }
  static int CurrentTime(sqlite3_vfs*, double* t) { return real->xCurrentTime(real, t); }
  static int GetLastError(sqlite3_vfs*, int n, char* msg) { return real->xGetLastError(real, n, msg); }
  static int CurrentTimeInt64(sqlite3_vfs*, sqlite3_int64* t) { return real->xCurrentTimeInt64(real, t); }
};

sqlite3_vfs* FaultVfsGlue::real = nullptr;
sqlite3_vfs FaultVfsGlue::vfs{};
sqlite3_io_methods FaultVfsGlue::methods{};

FaultVfs& FaultVfs::Get() {
  static FaultVfs* instance = [] {
    auto* s = new FaultVfs();
    using G = FaultVfsGlue;
    G::real = sqlite3_vfs_find(nullptr);
    sqlite3_io_methods& m = G::methods;
    m.iVersion = 3;
    m.xClose = G::Close;
    m.xRead = G::Read;
    m.xWrite = G::Write;
    m.xTruncate = G::Truncate;
    m.xSync = G::Sync;
    m.xFileSize = G::FileSize;
    m.xLock = G::Lock;
    m.xUnlock = G::Unlock;
    m.xCheckReservedLock = G::CheckReservedLock;
    m.xFileControl = G::FileControl;
    m.xSectorSize = G::SectorSize;
    m.xDeviceCharacteristics = G::DeviceCharacteristics;
    m.xShmMap = G::ShmMap;
    m.xShmLock = G::ShmLock;
    m.xShmBarrier = G::ShmBarrier;
    m.xShmUnmap = G::ShmUnmap;
    m.xFetch = G::Fetch;
    m.xUnfetch = G::Unfetch;
    sqlite3_vfs& v = G::vfs;
    v.iVersion = 2;
    v.szOsFile = static_cast<int>(sizeof(FaultFile)) + G::real->szOsFile;
    v.mxPathname = G::real->mxPathname;
    v.zName = kName;
    v.xOpen = G::Open;
    v.xDelete = G::Delete;
    v.xAccess = G::Access;
    v.xFullPathname = G::FullPathname;
    v.xDlOpen = G::DlOpen;
    v.xDlError = G::DlError;
    v.xDlSym = G::DlSym;
    v.xDlClose = G::DlClose;
    v.xRandomness = G::Randomness;
    v.xSleep = G::Sleep;
    v.xCurrentTime = G::CurrentTime;
    v.xGetLastError = G::GetLastError;
    v.xCurrentTimeInt64 = G::CurrentTimeInt64;
    sqlite3_vfs_register(&v, 0);
    return s;
  }();
  return *instance;
}

void FaultVfs::Reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  files_.clear();
  hook_ = nullptr;
  writes_ = wal_writes_ = wal_syncs_ = 0;
  fail_wal_write_at_ = fail_wal_sync_at_ = 0;
  wal_sync_delay_ = std::chrono::microseconds{0};
  faults_ = 0;
}

void FaultVfs::SetCrashHook(CrashHook hook) {
  std::lock_guard<std::mutex> lock(mutex_);
  hook_ = std::move(hook);
}

void FaultVfs::FailWalWriteAt(std::int64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  fail_wal_write_at_ = n;
}

void FaultVfs::SetWalSyncDelay(std::chrono::microseconds delay) {
  std::lock_guard<std::mutex> lock(mutex_);
  wal_sync_delay_ = delay;
}

void FaultVfs::FailWalSyncAt(std::int64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  fail_wal_sync_at_ = n;
}

std::int64_t FaultVfs::wal_writes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return wal_writes_;
}

std::int64_t FaultVfs::wal_syncs() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return wal_syncs_;
}

std::int64_t FaultVfs::faults_injected() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return faults_;
}

void FaultVfs::Apply(std::vector<char>& image, const Pending& w, std::size_t len) {
  const auto off = static_cast<std::size_t>(w.offset);
  if (image.size() < off + len) image.resize(off + len);
  std::memcpy(image.data() + off, w.bytes.data(), len);
}

void FaultVfs::WriteCrashImageLocked(const std::string& db_path, const std::string& out_path, CrashMode mode,
                                     std::mt19937& rng) {
  auto image_of = [&](const Tracked& t) {
    std::vector<char> img = t.durable;
    std::vector<std::size_t> order(t.pending.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    switch (mode) {
      case CrashMode::kDropPending:
        break;
      case CrashMode::kAllPending:
        for (const auto& w : t.pending) Apply(img, w, w.bytes.size());
        break;
      case CrashMode::kSubsetReordered: {
        std::shuffle(order.begin(), order.end(), rng);
        for (std::size_t k : order)
          if (rng() % 2) Apply(img, t.pending[k], t.pending[k].bytes.size());
        break;
      }
      case CrashMode::kTornPrefix: {
        if (t.pending.empty()) break;
        const std::size_t keep = rng() % t.pending.size();
        for (std::size_t k = 0; k < keep; ++k) Apply(img, t.pending[k], t.pending[k].bytes.size());
        const Pending& torn = t.pending[keep];
        const std::size_t sectors = (torn.bytes.size() + 511) / 512;
        const std::size_t len = sectors > 1 ? 512 * (1 + rng() % (sectors - 1)) : torn.bytes.size() / 2;
        Apply(img, torn, std::min(len, torn.bytes.size()));
        break;
      }
    }
    return img;
  };
  auto write_file = [](const std::string& p, const std::vector<char>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  };
  ::unlink((out_path + "-shm").c_str());
  if (auto it = files_.find(db_path); it != files_.end() && it->second.exists) write_file(out_path, image_of(it->second));
  // The WAL and the redo log files (opened as WAL files are).
  for (const char* suffix : {"-wal", "-redo0", "-redo1"}) {
    ::unlink((out_path + suffix).c_str());
    if (auto it = files_.find(db_path + suffix); it != files_.end() && it->second.exists) {
      write_file(out_path + suffix, image_of(it->second));
    }
  }
}

}  // namespace oltsm::storage::testing
