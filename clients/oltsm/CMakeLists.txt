# The `oltsm` tool (issue 10): replay, localize, stats, export, import,
# dataset, eval. Links the client library, the evaluation and the dataset
# library; never api/ or server/.
add_executable(oltsm main.cc commands.cc perceive.cc)
target_link_libraries(oltsm PRIVATE oltsm::client oltsm::eval oltsm::dataset oltsm::perception
  nlohmann_json::nlohmann_json CLI11::CLI11 fmt::fmt Threads::Threads oltsm_warnings)
