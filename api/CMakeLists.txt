# oltsm::api — the route table, handlers (request value → response value),
# JSON codecs, problem+json, access. No sockets: server/ owns those.
add_library(oltsm_api
  admission.cc
  auth.cc
  frame_json.cc
  handlers.cc
  http.cc
  json_push.cc
  json_util.cc
  map_handlers.cc
  map_json.cc
  import_decoder.cc
  index_maintainer.cc
  layout_publisher.cc
  loop_lag.cc
  place_worker.cc
  compute_queue.cc
  helper_lanes.cc
  map_runtime.cc
  events.cc
  exchange_handlers.cc
  export.cc
  metrics.cc
  ${CMAKE_CURRENT_BINARY_DIR}/openapi_doc.cc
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
  PRIVATE oltsm_warnings prometheus-cpp::core simdjson::simdjson)

# The OpenAPI document, embedded at build time as a raw string literal
# (served verbatim at GET /openapi.json).
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/openapi_doc.cc
  COMMAND ${CMAKE_COMMAND} -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/openapi.json
          -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/openapi_doc.cc -DFUNCTION=OpenApiDocument
          -DHEADER=api/openapi_doc.h -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/openapi.json ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
  COMMENT "Embedding api/openapi.json"
  VERBATIM)
