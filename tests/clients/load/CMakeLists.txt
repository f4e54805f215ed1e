# Tests of the load client's pieces that need no server (clients/load/): the
# recorder's split of a latency, the schedule and the metrics scrape;
# the schedule test admits through the server's own token buckets (api/auth).
include(GoogleTest)
add_executable(oltsm_load_tests
  kernel_witness_test.cc
  recorder_test.cc
  schedule_test.cc
  server_metrics_test.cc
  stall_witness_test.cc
  ${OLTSM_SOURCE_ROOT}/clients/load/kernel_witness.cc
  ${OLTSM_SOURCE_ROOT}/clients/load/recorder.cc
  ${OLTSM_SOURCE_ROOT}/clients/load/schedule.cc
  ${OLTSM_SOURCE_ROOT}/clients/load/server_metrics.cc
  ${OLTSM_SOURCE_ROOT}/clients/load/stall_witness.cc
)
target_include_directories(oltsm_load_tests PRIVATE ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_load_tests PRIVATE oltsm::core oltsm::api Boost::headers nlohmann_json::nlohmann_json
                      Threads::Threads GTest::gtest_main oltsm_warnings)
gtest_discover_tests(oltsm_load_tests TEST_PREFIX "load." DISCOVERY_TIMEOUT 60)
