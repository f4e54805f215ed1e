# oltsm_eval — the evaluation of DESIGN §7 in process (issue 10): maps the base
# session, localizes query windows with ours and both baselines, scores them
# and writes report.json and the PR curves. Links core; remote.cc (ours
# through a running server, `oltsm eval --server`) uses the HTTP client
# library only.
add_library(oltsm_eval
  alignment.cc
  eval_dataset.cc
  evaluation.cc
  frame_decoder.cc
  remote.cc
  report.cc
  scoring.cc
)
add_library(oltsm::eval ALIAS oltsm_eval)
target_include_directories(oltsm_eval PUBLIC ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_eval
  PUBLIC oltsm::core nlohmann_json::nlohmann_json Eigen3::Eigen
  PRIVATE oltsm::client fmt::fmt oltsm_warnings)
