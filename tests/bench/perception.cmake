# bench_perception (issue 11): per-frame robot-side object extraction, 10
# boxes on a 1280×720 depth image.
add_executable(bench_perception ${CMAKE_CURRENT_LIST_DIR}/bench_perception.cc)
target_link_libraries(bench_perception PRIVATE oltsm::perception benchmark::benchmark oltsm_warnings)
