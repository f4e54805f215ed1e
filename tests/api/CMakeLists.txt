# One test binary for the api layer: the router and handlers called with
# request values, no socket, over real SQLite files in the build tree.
add_executable(oltsm_api_tests
  admission_test.cc
  auth_test.cc
  exchange_test.cc
  frame_json_test.cc
  index_maintainer_test.cc
  layout_publisher_test.cc
  place_worker_test.cc
  compute_queue_test.cc
  helper_lanes_test.cc
  json_push_test.cc
  json_util_test.cc
  loop_lag_test.cc
  map_runtime_test.cc
  maps_api_test.cc
  robot_table_test.cc
  router_test.cc
)
target_link_libraries(oltsm_api_tests PRIVATE oltsm::api GTest::gtest_main oltsm_warnings)
target_compile_definitions(oltsm_api_tests PRIVATE OLTSM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
gtest_discover_tests(oltsm_api_tests TEST_PREFIX "api." DISCOVERY_TIMEOUT 60)
