# The layering check (STYLE.md) over the real tree, and its own test: the
# same check must fail on a fixture tree with a planted bad include.
add_test(NAME layering.check
  COMMAND ${CMAKE_COMMAND} -DROOT=${OLTSM_SOURCE_ROOT} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.cmake)
add_test(NAME layering.fails_on_planted_include
  COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering_fixture
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.cmake)
set_tests_properties(layering.fails_on_planted_include PROPERTIES
  PASS_REGULAR_EXPRESSION "core/bad.h: <sqlite3.h> is outside the core allow-list.*core/bad.h: <thread>")
