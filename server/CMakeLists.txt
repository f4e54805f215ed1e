# server: Asio/Beast listener and sessions, logging, command line, main.
add_library(oltsm_server
  http_message.cc
  http_session.cc
  listener.cc
  loop_probe.cc
  log.cc
  options.cc
  server.cc
  shared_state.cc
  stream.cc
  websocket_session.cc
)
add_library(oltsm::server ALIAS oltsm_server)
target_include_directories(oltsm_server PUBLIC ${OLTSM_SOURCE_ROOT})
target_compile_definitions(oltsm_server PUBLIC BOOST_ASIO_NO_DEPRECATED)
target_link_libraries(oltsm_server
  PUBLIC oltsm::api Boost::headers spdlog::spdlog Threads::Threads
  PRIVATE CLI11::CLI11 prometheus-cpp::core oltsm_warnings)

add_executable(oltsm-server main.cc)
target_link_libraries(oltsm-server PRIVATE oltsm::server oltsm_warnings)
if(OLTSM_SERVER_MALLOC)
  target_link_libraries(oltsm-server PRIVATE ${OLTSM_SERVER_MALLOC})
endif()
