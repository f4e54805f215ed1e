# One test binary for the core layer.
add_executable(oltsm_core_tests
  frames_test.cc
  graph_test.cc
  map_settings_test.cc
  status_test.cc
)
include(${CMAKE_CURRENT_SOURCE_DIR}/mapping_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/localization_tests.cmake)
target_link_libraries(oltsm_core_tests PRIVATE oltsm::core GTest::gtest_main oltsm_warnings)
gtest_discover_tests(oltsm_core_tests TEST_PREFIX "core." DISCOVERY_TIMEOUT 60)
