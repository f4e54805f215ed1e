# bench_api: a frame request's body decoded, a bearer token looked up.
add_executable(bench_api ${CMAKE_CURRENT_LIST_DIR}/bench_api.cc)
target_link_libraries(bench_api PRIVATE oltsm::api benchmark::benchmark oltsm_warnings)
