# Tests of oltsm::perception (issue 11) and of `oltsm perceive`, whose source
# is compiled in so that its frames can be decoded by the service's own
# decoder (api/frame_json.h) — the test links the api; the library does not.
include(GoogleTest)
add_executable(oltsm_perception_tests
  perception_test.cc
  loaders_test.cc
  perceive_test.cc
  ${OLTSM_SOURCE_ROOT}/clients/oltsm/perceive.cc
)
target_link_libraries(oltsm_perception_tests PRIVATE oltsm::perception oltsm::dataset oltsm::api oltsm::core
                      CLI11::CLI11 nlohmann_json::nlohmann_json GTest::gtest_main oltsm_warnings)
target_compile_definitions(oltsm_perception_tests PRIVATE
  OLTSM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
gtest_discover_tests(oltsm_perception_tests TEST_PREFIX "perception." DISCOVERY_TIMEOUT 60)
