# Localization benchmark (DESIGN §5, §8).
add_executable(bench_localization ${CMAKE_CURRENT_LIST_DIR}/bench_localization.cc)
target_link_libraries(bench_localization PRIVATE oltsm::core benchmark::benchmark oltsm_warnings)
