# bench_storage (issue 5): group commit, paced ack latency, map bytes beside
# the JSON export (api::ExportJson, hence oltsm::api).
# Run by tests/bench/bench_storage.sh (from run.sh) on a file under ./var.
add_executable(bench_storage ${CMAKE_CURRENT_LIST_DIR}/bench_storage.cc)
target_link_libraries(bench_storage PRIVATE oltsm::storage oltsm::api SQLite::SQLite3 oltsm_warnings)
# A slow disk for load runs: LD_PRELOAD shim delaying fsync/fdatasync by
# $OLTSM_SLOW_FSYNC_US (docs/PERFORMANCE.md "Fifteenth session").
add_library(oltsm_slow_fsync MODULE ${CMAKE_CURRENT_LIST_DIR}/slow_fsync.cc)
target_link_libraries(oltsm_slow_fsync PRIVATE ${CMAKE_DL_LIBS} oltsm_warnings)
set_target_properties(oltsm_slow_fsync PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
