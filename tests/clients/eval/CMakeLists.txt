# Tests of oltsm_eval (issue 10): scoring, alignment, the calibration rule and
# the report layout.
include(GoogleTest)
add_executable(oltsm_eval_tests eval_test.cc)
target_link_libraries(oltsm_eval_tests PRIVATE oltsm::eval oltsm::dataset oltsm::core nlohmann_json::nlohmann_json
                      GTest::gtest_main oltsm_warnings)
target_compile_definitions(oltsm_eval_tests PRIVATE OLTSM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
gtest_discover_tests(oltsm_eval_tests TEST_PREFIX "eval." DISCOVERY_TIMEOUT 60)
# `oltsm eval --eval-server` against the real server binary on a small generated
# hallway (tests/eval/server_eval_test.sh): the report validates and ours' AP
# through the server is within 0.05 of in process.
add_test(NAME eval.server_mode
  COMMAND bash ${OLTSM_SOURCE_ROOT}/tests/eval/server_eval_test.sh $<TARGET_FILE:oltsm-server> $<TARGET_FILE:oltsm>
          ${CMAKE_CURRENT_BINARY_DIR} 4)
# Measured 154 s with 3 windows at load 16 on the 2 cores (eight builders); the
# generous timeout is for such a load.
set_tests_properties(eval.server_mode PROPERTIES TIMEOUT 900)
