#pragma once
// The catalog: the small SQLite file listing a data directory's maps and their
// settings (DESIGN §6). Layout of a data directory:
//   <data_dir>/catalog.db           the catalog (schema: migrations/catalog/)
//   <data_dir>/maps/<name>.oltsm    one file per map (schema: migrations/map/)

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/map_settings.h"
#include "core/status.h"

struct sqlite3;

namespace oltsm::storage {

struct MapRecord {
  core::MapSettings settings;
  std::int64_t created_unix_ms = 0;
  std::string file_path;  // the map's SQLite file (open it with MapStore::Open)
};

// Thread-safe: every call takes mutex_ (catalog calls are rare and short).
class Catalog {
 public:
  // Opens or creates `<data_dir>/catalog.db` (creating data_dir and
  // data_dir/maps as needed) and migrates it. FailedPrecondition if the
  // catalog is newer than this binary or not a catalog; Internal on I/O errors.
  static core::Result<std::unique_ptr<Catalog>> Open(const std::string& data_dir);
  ~Catalog();
  Catalog(const Catalog&) = delete;
  Catalog& operator=(const Catalog&) = delete;

  // Records a new map and creates its file with every migration applied and
  // its class table seeded from settings.landmark_classes. The settings must
  // already be valid (core::ValidateMapSettings); InvalidArgument for a name
  // that is not IsValidMapName. AlreadyExists if a map of that name exists.
  // The catalog row is committed only after the map file is created, so a
  // crash leaves at worst an orphan file (removed by the next CreateMap).
  core::Result<MapRecord> CreateMap(const core::MapSettings& settings, std::int64_t now_unix_ms);
  // Every map, ordered by name.
  core::Result<std::vector<MapRecord>> ListMaps() const;
  // The map `name`; NotFound if there is none.
  core::Result<MapRecord> GetMap(const std::string& name) const;
  // Removes the map's row, then its file and its -wal/-shm. NotFound if there
  // is none. The caller closes the map's MapStore first.
  core::Status DeleteMap(const std::string& name);
  // Where the file of map `name` lives (whether or not it exists).
  std::string MapPath(const std::string& name) const;
  const std::string& data_dir() const { return data_dir_; }

 private:
  Catalog(std::string data_dir, sqlite3* db);
  core::Result<MapRecord> ReadMapLocked(const std::string& name) const;

  const std::string data_dir_;
  mutable std::mutex mutex_;  // guards db_ (one connection, all statements)
  sqlite3* db_ = nullptr;
};

}  // namespace oltsm::storage
