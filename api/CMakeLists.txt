# oltsm::api — the route table, handlers (request value → response value),
# JSON codecs, problem+json, access. No sockets: server/ owns those.
add_library(oltsm_api
  auth.cc
  frame_json.cc
  handlers.cc
  http.cc
  json_util.cc
  map_handlers.cc
  map_json.cc
  map_runtime.cc
  events.cc
  streams.cc
  problem.cc
  result_json.cc
  router.cc
  routes.cc
  service.cc
)
add_library(oltsm::api ALIAS oltsm_api)
target_include_directories(oltsm_api PUBLIC ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_api PUBLIC oltsm::core oltsm::storage nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE oltsm_warnings)
