# bench_mapping: per-frame mapping cost against 1k / 10k / 100k-node maps.
add_executable(bench_mapping ${CMAKE_CURRENT_LIST_DIR}/bench_mapping.cc)
target_link_libraries(bench_mapping PRIVATE oltsm::core benchmark::benchmark oltsm_warnings)
