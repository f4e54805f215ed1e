# oltsm-load — the paced open-loop load client (docs/LOAD.md). HTTP and
# WebSocket only: never links server/, api/ or storage/.
add_executable(oltsm-load
  connection.cc
  kernel_witness.cc
  load_run.cc
  main.cc
  recorder.cc
  schedule.cc
  server_metrics.cc
  stall_witness.cc
  workload.cc
)
target_include_directories(oltsm-load PRIVATE ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm-load PRIVATE oltsm::core Boost::headers nlohmann_json::nlohmann_json CLI11::CLI11
  Threads::Threads oltsm_warnings)
