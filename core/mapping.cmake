# Mapping half of core (DESIGN §1–4).
target_sources(oltsm_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/association.cc
  ${CMAKE_CURRENT_LIST_DIR}/change_detection.cc
  ${CMAKE_CURRENT_LIST_DIR}/component_layout.cc
  ${CMAKE_CURRENT_LIST_DIR}/detection_model.cc
  ${CMAKE_CURRENT_LIST_DIR}/edge_refinement.cc
  ${CMAKE_CURRENT_LIST_DIR}/frame_validation.cc
  ${CMAKE_CURRENT_LIST_DIR}/heading_bias.cc
  ${CMAKE_CURRENT_LIST_DIR}/localizer_place_matcher.cc
  ${CMAKE_CURRENT_LIST_DIR}/loop_closure.cc
  ${CMAKE_CURRENT_LIST_DIR}/mapper.cc
  ${CMAKE_CURRENT_LIST_DIR}/memory.cc
  ${CMAKE_CURRENT_LIST_DIR}/session.cc
  ${CMAKE_CURRENT_LIST_DIR}/tentatives.cc
)
