# bench_storage (issue 5): group commit, paced ack latency, map bytes beside
# the JSON export (api::ExportJson, hence oltsm::api).
# Run by tests/bench/bench_storage.sh (from run.sh) on a file under ./var.
add_executable(bench_storage ${CMAKE_CURRENT_LIST_DIR}/bench_storage.cc)
target_link_libraries(bench_storage PRIVATE oltsm::storage oltsm::api SQLite::SQLite3 oltsm_warnings)
