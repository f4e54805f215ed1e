# Localization half of core (DESIGN §5).
target_sources(oltsm_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/edge_rule.cc
  ${CMAKE_CURRENT_LIST_DIR}/query_graph.cc
  ${CMAKE_CURRENT_LIST_DIR}/class_code.cc
  ${CMAKE_CURRENT_LIST_DIR}/walks.cc
  ${CMAKE_CURRENT_LIST_DIR}/similarity.cc
  ${CMAKE_CURRENT_LIST_DIR}/walk_index.cc
  ${CMAKE_CURRENT_LIST_DIR}/verification.cc
  ${CMAKE_CURRENT_LIST_DIR}/localizer.cc
  ${CMAKE_CURRENT_LIST_DIR}/baselines/common.cc
  ${CMAKE_CURRENT_LIST_DIR}/baselines/xview.cc
  ${CMAKE_CURRENT_LIST_DIR}/baselines/semantic_histogram.cc
)
