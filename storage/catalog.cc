#include "storage/catalog.h"

#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "storage/migrations.h"
#include "storage/sqlite_util.h"

namespace oltsm::storage {
namespace {

core::Status MakeDir(const std::string& path) {
  if (::mkdir(path.c_str(), 0755) == 0 || errno == EEXIST) return core::Status::Ok();
  return core::Internal("mkdir " + path + ": " + std::strerror(errno));
}

void RemoveFileSet(const std::string& path) {
  for (const char* suffix : {"", "-wal", "-shm", "-journal", "-redo0", "-redo1"}) ::unlink((path + suffix).c_str());
}


// Creates the map file at `path`: WAL, every map migration, class table
// seeded with `classes` (ClassId = index).
core::Status CreateMapFile(const std::string& path, const std::vector<std::string>& classes) {
  auto db = OpenDatabase(path, "");
  if (!db.ok()) return db.status();
  core::Status s = Exec(*db, "PRAGMA journal_mode = WAL; PRAGMA synchronous = FULL;");
  if (s.ok()) s = ApplyMigrations(*db, Schema::kMap);
  if (s.ok()) s = Exec(*db, "BEGIN IMMEDIATE");
  if (s.ok()) {
    auto ins = Stmt::Prepare(*db, "INSERT INTO classes (id, name) VALUES (?1, ?2)");
    if (!ins.ok()) s = ins.status();
    for (std::size_t i = 0; s.ok() && i < classes.size(); ++i) {
      ins->Bind(1, static_cast<std::int64_t>(i));
      ins->Bind(2, classes[i]);
      s = ins->Run(*db, "insert class");
    }
    if (s.ok()) s = Exec(*db, "COMMIT");
    if (!s.ok()) (void)Exec(*db, "ROLLBACK");
  }
  // Leave no -wal behind: the new file is complete on its own.
  if (s.ok()) s = Exec(*db, "PRAGMA wal_checkpoint(TRUNCATE)");
  sqlite3_close_v2(*db);
  return s;
}

}  // namespace

Catalog::Catalog(std::string data_dir, sqlite3* db) : data_dir_(std::move(data_dir)), db_(db) {}

Catalog::~Catalog() { sqlite3_close_v2(db_); }

core::Result<std::unique_ptr<Catalog>> Catalog::Open(const std::string& data_dir) {
  if (data_dir.empty()) return core::InvalidArgument("data directory is empty", "data_dir");
  OLTSM_RETURN_IF_ERROR(MakeDir(data_dir));
  OLTSM_RETURN_IF_ERROR(MakeDir(data_dir + "/maps"));
  auto db = OpenDatabase(data_dir + "/catalog.db", "");
  if (!db.ok()) return db.status();
  std::unique_ptr<Catalog> catalog(new Catalog(data_dir, *db));
  OLTSM_RETURN_IF_ERROR(Exec(*db,
                             "PRAGMA journal_mode = WAL; PRAGMA synchronous = FULL; "
                             "PRAGMA foreign_keys = ON; PRAGMA busy_timeout = 5000;"));
  OLTSM_RETURN_IF_ERROR(ApplyMigrations(*db, Schema::kCatalog));
  return catalog;
}

std::string Catalog::MapPath(const std::string& name) const { return data_dir_ + "/maps/" + name + ".oltsm"; }

core::Result<MapRecord> Catalog::CreateMap(const core::MapSettings& settings, std::int64_t now_unix_ms) {
  if (!core::IsValidMapName(settings.name)) {
    return core::InvalidArgument("map name must match [a-z0-9][a-z0-9_-]{0,62}", "/name");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  {
    auto existing = ReadMapLocked(settings.name);
    if (existing.ok()) return core::AlreadyExists("map '" + settings.name + "' already exists");
    if (existing.status().code() != core::StatusCode::kNotFound) return existing.status();
  }
  const std::string path = MapPath(settings.name);
  // A file without a catalog row is the leftover of a crash between the two
  // steps below (or of a failed delete): it was never a map.
  RemoveFileSet(path);
  core::Status s = CreateMapFile(path, settings.landmark_classes);
  if (s.ok()) s = FsyncPath(data_dir_ + "/maps");
  if (!s.ok()) {
    RemoveFileSet(path);
    return s;
  }

  s = Exec(db_, "BEGIN IMMEDIATE");
  if (!s.ok()) return s;
  auto fail = [&](core::Status err) {
    (void)Exec(db_, "ROLLBACK");
    RemoveFileSet(path);
    return err;
  };
  {
    auto ins = Stmt::Prepare(db_,
                             "INSERT INTO maps (name, created_unix_ms, north_reference, min_score, min_range_m, "
                             "max_range_m, promote_frames, promote_span_s, knn, edge_max_range_m, v_max_mps, "
                             "lost_after_frames, lost_after_s, loop_closure_every, retire_belief, geo_node, "
                             "geo_lat_deg, geo_lon_deg, geo_declination_deg) "
                             "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, "
                             "?18, ?19)");
    if (!ins.ok()) return fail(ins.status());
    const core::MappingThresholds& t = settings.thresholds;
    ins->Bind(1, settings.name);
    ins->Bind(2, now_unix_ms);
    ins->Bind(3, settings.north_reference == core::NorthReference::kTrue ? 1 : 0);
    ins->Bind(4, t.min_score);
    ins->Bind(5, t.min_range_m);
    ins->Bind(6, t.max_range_m);
    ins->Bind(7, t.promote_frames);
    ins->Bind(8, t.promote_span_s);
    ins->Bind(9, t.knn);
    ins->Bind(10, t.edge_max_range_m);
    ins->Bind(11, t.v_max_mps);
    ins->Bind(12, t.lost_after_frames);
    ins->Bind(13, t.lost_after_s);
    ins->Bind(14, t.loop_closure_every);
    ins->Bind(15, t.retire_belief);
    if (settings.geo_anchor) {
      ins->Bind(16, settings.geo_anchor->node.value);
      ins->Bind(17, settings.geo_anchor->lat_deg);
      ins->Bind(18, settings.geo_anchor->lon_deg);
      ins->Bind(19, settings.geo_anchor->declination_deg);
    }
    if (core::Status r = ins->Run(db_, "insert map"); !r.ok()) return fail(r);
  }
  {
    auto ins = Stmt::Prepare(db_, "INSERT INTO map_classes (map, kind, position, name) VALUES (?1, ?2, ?3, ?4)");
    if (!ins.ok()) return fail(ins.status());
    auto put = [&](int kind, const std::vector<std::string>& names) -> core::Status {
      for (std::size_t i = 0; i < names.size(); ++i) {
        ins->Bind(1, settings.name);
        ins->Bind(2, kind);
        ins->Bind(3, static_cast<std::int64_t>(i));
        ins->Bind(4, names[i]);
        OLTSM_RETURN_IF_ERROR(ins->Run(db_, "insert map class"));
      }
      return core::Status::Ok();
    };
    if (core::Status r = put(0, settings.landmark_classes); !r.ok()) return fail(r);
    if (core::Status r = put(1, settings.dynamic_classes); !r.ok()) return fail(r);
  }
  {
    auto ins =
        Stmt::Prepare(db_, "INSERT INTO map_aliases (map, detector_class, landmark_class) VALUES (?1, ?2, ?3)");
    if (!ins.ok()) return fail(ins.status());
    for (const auto& [from, to] : settings.aliases) {
      ins->Bind(1, settings.name);
      ins->Bind(2, from);
      ins->Bind(3, to);
      if (core::Status r = ins->Run(db_, "insert map alias"); !r.ok()) return fail(r);
    }
  }
  if (core::Status r = Exec(db_, "COMMIT"); !r.ok()) return fail(r);
  return MapRecord{settings, now_unix_ms, path};
}

core::Result<MapRecord> Catalog::ReadMapLocked(const std::string& name) const {
  auto q = Stmt::Prepare(db_,
                         "SELECT created_unix_ms, north_reference, min_score, min_range_m, max_range_m, "
                         "promote_frames, promote_span_s, knn, edge_max_range_m, v_max_mps, lost_after_frames, "
                         "lost_after_s, loop_closure_every, retire_belief, geo_node, geo_lat_deg, geo_lon_deg, "
                         "geo_declination_deg FROM maps WHERE name = ?1");
  if (!q.ok()) return q.status();
  q->Bind(1, name);
  int rc = q->Step();
  if (rc == SQLITE_DONE) return core::NotFound("map '" + name + "' not found");
  if (rc != SQLITE_ROW) return SqliteError(db_, rc, "read map");
  MapRecord rec;
  rec.settings.name = name;
  rec.file_path = MapPath(name);
  rec.created_unix_ms = q->Int(0);
  rec.settings.north_reference = q->Int(1) == 1 ? core::NorthReference::kTrue : core::NorthReference::kMagnetic;
  core::MappingThresholds& t = rec.settings.thresholds;
  t.min_score = q->Double(2);
  t.min_range_m = q->Double(3);
  t.max_range_m = q->Double(4);
  t.promote_frames = static_cast<int>(q->Int(5));
  t.promote_span_s = q->Double(6);
  t.knn = static_cast<int>(q->Int(7));
  t.edge_max_range_m = q->Double(8);
  t.v_max_mps = q->Double(9);
  t.lost_after_frames = static_cast<int>(q->Int(10));
  t.lost_after_s = q->Double(11);
  t.loop_closure_every = static_cast<int>(q->Int(12));
  t.retire_belief = q->Double(13);
  if (!q->IsNull(14)) {
    rec.settings.geo_anchor = core::GeoAnchor{core::NodeId{q->Int(14)}, q->Double(15), q->Double(16), q->Double(17)};
  }

  auto classes = Stmt::Prepare(db_, "SELECT kind, name FROM map_classes WHERE map = ?1 ORDER BY kind, position");
  if (!classes.ok()) return classes.status();
  classes->Bind(1, name);
  while ((rc = classes->Step()) == SQLITE_ROW) {
    (classes->Int(0) == 0 ? rec.settings.landmark_classes : rec.settings.dynamic_classes).push_back(classes->Text(1));
  }
  if (rc != SQLITE_DONE) return SqliteError(db_, rc, "read map classes");

  auto aliases = Stmt::Prepare(db_, "SELECT detector_class, landmark_class FROM map_aliases WHERE map = ?1");
  if (!aliases.ok()) return aliases.status();
  aliases->Bind(1, name);
  while ((rc = aliases->Step()) == SQLITE_ROW) rec.settings.aliases[aliases->Text(0)] = aliases->Text(1);
  if (rc != SQLITE_DONE) return SqliteError(db_, rc, "read map aliases");
  return rec;
}

core::Result<std::vector<MapRecord>> Catalog::ListMaps() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> names;
  {
    auto q = Stmt::Prepare(db_, "SELECT name FROM maps ORDER BY name");
    if (!q.ok()) return q.status();
    int rc;
    while ((rc = q->Step()) == SQLITE_ROW) names.push_back(q->Text(0));
    if (rc != SQLITE_DONE) return SqliteError(db_, rc, "list maps");
  }
  std::vector<MapRecord> out;
  out.reserve(names.size());
  for (const std::string& n : names) {
    auto rec = ReadMapLocked(n);
    if (!rec.ok()) return rec.status();
    out.push_back(std::move(*rec));
  }
  return out;
}

core::Result<MapRecord> Catalog::GetMap(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return ReadMapLocked(name);
}

core::Status Catalog::DeleteMap(const std::string& name) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto del = Stmt::Prepare(db_, "DELETE FROM maps WHERE name = ?1");
  if (!del.ok()) return del.status();
  del->Bind(1, name);
  OLTSM_RETURN_IF_ERROR(del->Run(db_, "delete map"));
  if (sqlite3_changes(db_) == 0) return core::NotFound("map '" + name + "' not found");
  // The row is gone first: a crash now leaves an orphan file, which the next
  // CreateMap of that name removes, never a row without its file.
  RemoveFileSet(MapPath(name));
  return FsyncPath(data_dir_ + "/maps");
}

}  // namespace oltsm::storage
