# oltsm::core — pure: types, frames, association, descriptors, matching,
# memory, localization, layout. std + Eigen only (checked by the layering test).
add_library(oltsm_core
  frames.cc
  graph.cc
  graph_delta.cc
  layout.cc
  map_settings.cc
  query_builder.cc
  status.cc
)
# Sources of the mapping half (DESIGN §1–4) and of the localization half
# (DESIGN §5) are listed beside this file, one list each.
include(${CMAKE_CURRENT_SOURCE_DIR}/mapping.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/localization.cmake)
add_library(oltsm::core ALIAS oltsm_core)
target_include_directories(oltsm_core PUBLIC ${OLTSM_SOURCE_ROOT})
target_link_libraries(oltsm_core PUBLIC Eigen3::Eigen PRIVATE oltsm_warnings)
