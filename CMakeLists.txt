cmake_minimum_required(VERSION 3.25)
project(oltsm VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(OLTSM_WERROR "Treat warnings in our code as errors" OFF)
option(OLTSM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# The server's allocator: jemalloc (Debian's libjemalloc-dev). Under the
# 32 × 30 fleet load it cut the server's CPU by ~5 % and its ingest p99 in
# most pairs against glibc's malloc (docs/PERFORMANCE.md, tenth session):
# snapshots are freed on other threads than the strand that allocated them.
# Off with the sanitizers (they bring their own allocator).
option(OLTSM_JEMALLOC "Link oltsm-server with jemalloc" ON)

# Third-party packages (Debian 12; list in .ci/packages.txt). Imported targets
# carry their include directories as SYSTEM, so -Werror covers our code only.
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(simdjson 3.0 CONFIG REQUIRED)
find_package(Boost 1.81 REQUIRED CONFIG)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
set(OLTSM_SERVER_MALLOC "")
if(OLTSM_JEMALLOC AND NOT OLTSM_SANITIZE)
  find_library(OLTSM_JEMALLOC_LIBRARY jemalloc REQUIRED)
  set(OLTSM_SERVER_MALLOC ${OLTSM_JEMALLOC_LIBRARY})
endif()

# Warnings for our targets only, in one INTERFACE target.
add_library(oltsm_warnings INTERFACE)
target_compile_options(oltsm_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow=local)
if(OLTSM_WERROR)
  target_compile_options(oltsm_warnings INTERFACE -Werror)
endif()
if(OLTSM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Our headers are included by repository path: "core/graph.h".
set(OLTSM_SOURCE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})

enable_testing()

add_subdirectory(core)
add_subdirectory(migrations)
add_subdirectory(storage)
add_subdirectory(api)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(tests)
