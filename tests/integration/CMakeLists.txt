# tests/integration: the real server binary driven by curl and raw sockets.
# Each script gets the binary and a work directory in the build tree.
add_test(NAME integration.maps
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/maps_test.sh $<TARGET_FILE:oltsm-server> ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME integration.http_framing
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/http_framing_test.sh $<TARGET_FILE:oltsm-server> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.maps integration.http_framing PROPERTIES TIMEOUT 120)
add_test(NAME integration.map_life
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/map_life_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.map_life PROPERTIES TIMEOUT 300)
add_test(NAME integration.streams
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/streams_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.streams PROPERTIES TIMEOUT 300)
# Admission by sojourn (--admission-target-ms): refusals past capacity over
# HTTP and the robot stream; on by default (0.7 ms), off with 0.
add_test(NAME integration.admission
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/admission_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.admission PROPERTIES TIMEOUT 300)
# `oltsm replay` re-sends frames refused for now (429, slow_down).
add_test(NAME integration.replay_resend
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/replay_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> $<TARGET_FILE:oltsm> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.replay_resend PROPERTIES TIMEOUT 120)
# Data exchange and operations (issue 7): export/import, GraphML via networkx,
# metrics, stats, snapshot; and the OpenAPI document (routes covered; redocly
# lint, skipped when npm cannot install it).
add_test(NAME integration.exchange
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/exchange_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.exchange PROPERTIES TIMEOUT 300)
add_test(NAME integration.openapi_routes
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/openapi_test.sh routes ${OLTSM_SOURCE_ROOT} ${CMAKE_BINARY_DIR})
add_test(NAME integration.openapi_lint
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/openapi_test.sh lint ${OLTSM_SOURCE_ROOT} ${CMAKE_BINARY_DIR})
set_tests_properties(integration.openapi_routes integration.openapi_lint PROPERTIES TIMEOUT 300)
set_tests_properties(integration.openapi_lint PROPERTIES SKIP_RETURN_CODE 77)
# The fleet at load (issue 8): the kill -9 loop (20 rounds), SIGTERM drains,
# two robots mapping one hallway at once. Debian's python3 with
# python3-websockets.
add_test(NAME integration.fleet
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fleet_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR} kill-loop)
add_test(NAME integration.fleet_merge
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fleet_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR} two-robots)
set_tests_properties(integration.fleet_merge PROPERTIES TIMEOUT 120)
add_test(NAME integration.shutdown
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/shutdown_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.fleet PROPERTIES TIMEOUT 300)
set_tests_properties(integration.shutdown PROPERTIES TIMEOUT 60)
add_test(NAME integration.hostile
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hostile_test.sh $<TARGET_FILE:oltsm-server>
          $<TARGET_FILE:oltsm-dataset> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(integration.hostile PROPERTIES TIMEOUT 300)
