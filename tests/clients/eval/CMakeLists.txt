# Tests of oltsm_eval (issue 10): scoring, alignment, the calibration rule and
# the report layout.
include(GoogleTest)
add_executable(oltsm_eval_tests eval_test.cc)
target_link_libraries(oltsm_eval_tests PRIVATE oltsm::eval oltsm::dataset oltsm::core nlohmann_json::nlohmann_json
                      GTest::gtest_main oltsm_warnings)
target_compile_definitions(oltsm_eval_tests PRIVATE OLTSM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
gtest_discover_tests(oltsm_eval_tests TEST_PREFIX "eval." DISCOVERY_TIMEOUT 60)
