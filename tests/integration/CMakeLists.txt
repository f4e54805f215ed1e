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
