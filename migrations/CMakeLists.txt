# migrations — the schemas, as numbered SQL files, append-only once landed
# (docs/STORAGE.md). Embedded at build time into oltsm_migrations, which
# defines oltsm::storage::Migrations() (declared in storage/migrations.h).
# List new files here, in version order.
set(OLTSM_CATALOG_MIGRATIONS
  ${CMAKE_CURRENT_SOURCE_DIR}/catalog/0001_create_catalog.sql
)
set(OLTSM_MAP_MIGRATIONS
  ${CMAKE_CURRENT_SOURCE_DIR}/map/0001_create_map.sql
  ${CMAKE_CURRENT_SOURCE_DIR}/map/0002_add_layouts.sql
  ${CMAKE_CURRENT_SOURCE_DIR}/map/0003_drop_nodes_by_last_seen.sql
)
set(generated ${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.cc)
string(REPLACE ";" "|" catalog_arg "${OLTSM_CATALOG_MIGRATIONS}")
string(REPLACE ";" "|" map_arg "${OLTSM_MAP_MIGRATIONS}")
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -DOUT=${generated} "-DCATALOG=${catalog_arg}" "-DMAP=${map_arg}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake ${OLTSM_CATALOG_MIGRATIONS} ${OLTSM_MAP_MIGRATIONS}
  COMMENT "Embedding SQL migrations"
  VERBATIM)
add_library(oltsm_migrations STATIC ${generated})
target_include_directories(oltsm_migrations PUBLIC ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_migrations PRIVATE oltsm::core oltsm_warnings)
