# Localization tests (DESIGN §5).
target_sources(oltsm_core_tests PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/walks_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/class_code_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/similarity_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/walk_index_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/verification_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/localizer_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/baselines_test.cc
)
