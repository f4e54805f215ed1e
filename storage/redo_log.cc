#include "storage/redo_log.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include "storage/batch_codec.h"

namespace oltsm::storage {

namespace {

constexpr std::uint32_t kMagic = 0x314C524F;  // "ORL1" little-endian
constexpr std::size_t kHeaderBytes = 20;       // magic, length, revision, CRC
// A record larger than this is corrupt, not a batch (an import's batch of
// a whole map is far below it).
constexpr std::uint32_t kMaxPayload = 1u << 30;

template <typename T>
void Put(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.append(b, sizeof(T));
}

template <typename T>
T Get(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

core::Status IoError(const std::string& what, const std::string& path, int rc) {
  return core::Internal(what + " " + path + " failed (SQLite error " + std::to_string(rc) + ")");
}

struct Parsed {
  std::int64_t revision;
  std::size_t offset;  // of the payload
  std::uint32_t length;
};

// The valid records at the start of `bytes`: stops at the first torn, bad or
// non-consecutive one.
std::vector<Parsed> ParseFile(const std::string& bytes) {
  std::vector<Parsed> out;
  std::size_t at = 0;
  while (bytes.size() - at >= kHeaderBytes) {
    const char* h = bytes.data() + at;
    if (Get<std::uint32_t>(h) != kMagic) break;
    const auto length = Get<std::uint32_t>(h + 4);
    const auto revision = Get<std::int64_t>(h + 8);
    const auto crc = Get<std::uint32_t>(h + 16);
    if (length > kMaxPayload || bytes.size() - at - kHeaderBytes < length) break;
    const std::uint32_t want =
        Crc32c(std::string_view(h + kHeaderBytes, length), Crc32c(std::string_view(h, 16)));
    if (want != crc) break;
    if (!out.empty() && revision != out.back().revision + 1) break;
    out.push_back({revision, at + kHeaderBytes, length});
    at += kHeaderBytes + length;
  }
  return out;
}

}  // namespace

std::vector<std::string> RedoLog::FileNames(const std::string& db_path) {
  // "-redoN": the unix VFS finds the map file (for the new file's mode) by
  // cutting the name at its last '-'.
  return {db_path + "-redo0", db_path + "-redo1"};
}

core::Result<std::unique_ptr<RedoLog>> RedoLog::Open(const std::string& db_path, const std::string& vfs,
                                                     std::int64_t after, std::int64_t rotate_bytes,
                                                     std::vector<Record>* recovered) {
  std::unique_ptr<RedoLog> log(new RedoLog());
  log->vfs_ = sqlite3_vfs_find(vfs.empty() ? nullptr : vfs.c_str());
  if (!log->vfs_) return core::Internal("no SQLite VFS named " + vfs);
  log->rotate_bytes_ = rotate_bytes;
  const std::vector<std::string> names = FileNames(db_path);
  std::vector<Parsed> parsed[2];
  std::string contents[2];
  for (int k = 0; k < 2; ++k) {
    File& f = log->files_[k];
    f.path = names[static_cast<std::size_t>(k)];
    f.handle = static_cast<sqlite3_file*>(std::calloc(1, static_cast<std::size_t>(log->vfs_->szOsFile)));
    if (!f.handle) return core::Internal("out of memory opening " + f.path);
    int out_flags = 0;
    // Opened as a WAL is: no locks, created with the map file's mode, and
    // the directory synced at its first sync when newly created.
    const int rc = log->vfs_->xOpen(log->vfs_, f.path.c_str(), f.handle,
                                    SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_WAL, &out_flags);
    if (rc != SQLITE_OK) {
      std::free(f.handle);
      f.handle = nullptr;
      return IoError("opening", f.path, rc);
    }
    sqlite3_int64 size = 0;
    if (int src = f.handle->pMethods->xFileSize(f.handle, &size); src != SQLITE_OK) {
      return IoError("sizing", f.path, src);
    }
    contents[k].resize(static_cast<std::size_t>(size));
    // In pieces, as appends are written (the unix VFS's limit per call).
    for (sqlite3_int64 at = 0; at < size; at += 64 << 10) {
      const int n = static_cast<int>(std::min<sqlite3_int64>(64 << 10, size - at));
      const int rrc = f.handle->pMethods->xRead(f.handle, contents[k].data() + at, n, at);
      if (rrc != SQLITE_OK && rrc != SQLITE_IOERR_SHORT_READ) return IoError("reading", f.path, rrc);
    }
    f.size = size;
    parsed[k] = ParseFile(contents[k]);
    if (!parsed[k].empty()) {
      f.first_revision = parsed[k].front().revision;
      f.last_revision = parsed[k].back().revision;
    }
    // A new file's directory entry is made durable now, not at the first
    // acknowledgement.
    if (int xrc = f.handle->pMethods->xSync(f.handle, SQLITE_SYNC_NORMAL); xrc != SQLITE_OK) {
      return IoError("syncing", f.path, xrc);
    }
  }
  if (recovered) {
    recovered->clear();
    // The older file first; then the records that continue after+1.
    int order[2] = {0, 1};
    if (!parsed[1].empty() && (parsed[0].empty() || parsed[1].front().revision < parsed[0].front().revision)) {
      std::swap(order[0], order[1]);
    }
    std::int64_t next = after + 1;
    for (int k : order) {
      for (const Parsed& p : parsed[k]) {
        if (p.revision < next) continue;
        if (p.revision != next) break;
        recovered->push_back({p.revision, contents[k].substr(p.offset, p.length)});
        ++next;
      }
    }
  }
  // The file with the newest records is the one to go on with.
  log->active_ = log->files_[1].last_revision > log->files_[0].last_revision ? 1 : 0;
  return log;
}

RedoLog::~RedoLog() { CloseFiles(); }

void RedoLog::CloseFiles() {
  for (File& f : files_) {
    if (!f.handle) continue;
    if (f.handle->pMethods) f.handle->pMethods->xClose(f.handle);
    std::free(f.handle);
    f.handle = nullptr;
  }
}

core::Result<sqlite3_file*> RedoLog::Append(std::int64_t revision, std::string_view payload) {
  if (payload.size() > kMaxPayload) return core::InvalidArgument("a batch of " + std::to_string(payload.size()) + " bytes is too large");
  std::lock_guard<std::mutex> lock(mutex_);
  const int other = 1 - active_;
  if (files_[active_].size >= rotate_bytes_ && files_[other].size == 0) active_ = other;
  File& f = files_[active_];
  if (!f.handle) return core::Unavailable("the redo log is closed");
  buffer_.clear();
  buffer_.reserve(kHeaderBytes + payload.size());
  Put<std::uint32_t>(buffer_, kMagic);
  Put<std::uint32_t>(buffer_, static_cast<std::uint32_t>(payload.size()));
  Put<std::int64_t>(buffer_, revision);
  Put<std::uint32_t>(buffer_, Crc32c(payload, Crc32c(buffer_)));
  buffer_.append(payload);
  // In pieces: the unix VFS writes at most 128 KiB per xWrite (it masks the
  // length; SQLite's own writes are pages).
  constexpr std::size_t kPiece = 64 << 10;
  for (std::size_t at = 0; at < buffer_.size(); at += kPiece) {
    const std::size_t n = std::min(kPiece, buffer_.size() - at);
    const int rc = f.handle->pMethods->xWrite(f.handle, buffer_.data() + at, static_cast<int>(n),
                                              f.size + static_cast<std::int64_t>(at));
    if (rc != SQLITE_OK) return IoError("appending to", f.path, rc);
  }
  f.size += static_cast<std::int64_t>(buffer_.size());
  if (f.first_revision == 0) f.first_revision = revision;
  f.last_revision = revision;
  return f.handle;
}

void RedoLog::Recycle(File& f) {
  // Emptied in place, not truncated: the next appends overwrite blocks the
  // file already has, so their sync writes data only — appending past the
  // end would make every sync commit the file's new size to the file
  // system's journal too (as SQLite reuses its WAL). The old records left
  // behind are all folded, and older than anything written over them, so
  // recovery never takes one: a record there either fails its check or
  // does not continue the revisions read before it.
  f.size = 0;
  f.first_revision = f.last_revision = 0;
}

void RedoLog::Release(std::int64_t durable_revision) {
  std::lock_guard<std::mutex> lock(mutex_);
  File& f = files_[1 - active_];
  if (f.size > 0 && f.last_revision <= durable_revision) Recycle(f);
}

void RedoLog::Reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  for (File& f : files_) Recycle(f);
  active_ = 0;
}

core::Status RedoLog::Remove() {
  std::lock_guard<std::mutex> lock(mutex_);
  CloseFiles();
  for (File& f : files_) {
    const int rc = vfs_->xDelete(vfs_, f.path.c_str(), 1);
    if (rc != SQLITE_OK && rc != SQLITE_IOERR_DELETE_NOENT) return IoError("deleting", f.path, rc);
    f.size = 0;
    f.first_revision = f.last_revision = 0;
  }
  return core::Status::Ok();
}

std::int64_t RedoLog::bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return files_[0].size + files_[1].size;
}

}  // namespace oltsm::storage
