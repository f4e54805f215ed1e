# Mapping tests (DESIGN §1–4) and their world simulator.
target_sources(oltsm_core_tests PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/sim_world.cc
  ${CMAKE_CURRENT_LIST_DIR}/association_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/change_detection_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/component_layout_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/edge_refinement_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/frame_validation_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/heading_bias_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/layout_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/loop_closure_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/mapper_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/memory_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/session_test.cc
  ${CMAKE_CURRENT_LIST_DIR}/tentatives_test.cc
)
