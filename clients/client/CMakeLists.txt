# oltsm_client — HTTP/1.1 keep-alive and WebSocket client of the server
# (Boost.Beast). Links core (Status) only; never api/ or server/.
# Refusals to re-send (RetryAfterMs) read the answer with nlohmann-json.
add_library(oltsm_client client.cc)
add_library(oltsm::client ALIAS oltsm_client)
target_include_directories(oltsm_client PUBLIC ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_client
  PUBLIC oltsm::core
  PRIVATE Boost::headers nlohmann_json::nlohmann_json Threads::Threads oltsm_warnings)
