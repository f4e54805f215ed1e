# Tests of oltsm::dataset (generator, formats, converters).
include(GoogleTest)
add_executable(oltsm_dataset_tests
  dataset_test.cc
  importers_test.cc
)
target_link_libraries(oltsm_dataset_tests PRIVATE oltsm::dataset oltsm::core nlohmann_json::nlohmann_json fmt::fmt
                      GTest::gtest_main oltsm_warnings)
target_compile_definitions(oltsm_dataset_tests PRIVATE
  OLTSM_SHARED_DATA="${OLTSM_SOURCE_ROOT}/../shared/data"
  OLTSM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
gtest_discover_tests(oltsm_dataset_tests TEST_PREFIX "dataset." DISCOVERY_TIMEOUT 60)
