# oltsm::storage — the SQLite repository (catalog, map files, group commit)
# and the migration runner (DESIGN §6, docs/STORAGE.md). May include only std,
# core/, storage/, <sqlite3.h>, a few POSIX headers and Eigen (layering test).
add_library(oltsm_storage
  batch_codec.cc
  catalog.cc
  map_store.cc
  migrations.cc
  redo_log.cc
  sqlite_util.cc
  thread_role.cc
  allocator.cc
)
add_library(oltsm::storage ALIAS oltsm_storage)
target_include_directories(oltsm_storage PUBLIC ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_storage
  PUBLIC oltsm::core SQLite::SQLite3 Threads::Threads oltsm_migrations
  PRIVATE oltsm_warnings)
