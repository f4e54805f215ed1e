# Benchmarks (Google Benchmark and load runs); `make bench` runs them in full,
# `make bench-smoke` (CI) once and briefly. One list file per area.
include(${CMAKE_CURRENT_SOURCE_DIR}/storage.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/mapping.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/localization.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/perception.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/api.cmake OPTIONAL)
