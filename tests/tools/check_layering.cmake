# The layering check of STYLE.md: every #include of core/, storage/ and api/
# must be on that layer's allow-list. Run as
#   cmake -DROOT=<tree> -P check_layering.cmake
# Exits non-zero listing each offending include.
#
# core:    the C++ standard library (no threads, mutexes, atomics or clocks),
#          Eigen, core's own headers.
# storage: std (threads allowed), core/, storage/, sqlite3.h, the POSIX file, thread and
#          priority headers (unistd, fcntl, pthread, sys/stat, sys/types, sys/resource, sched).
# api:     std, core/, storage/, api/, nlohmann/json, simdjson (the frame path), fmt, prometheus-cpp (api/metrics.cc).

if(NOT DEFINED ROOT)
  message(FATAL_ERROR "pass -DROOT=<source tree>")
endif()

set(std_headers
  algorithm any array bit bitset cassert cctype cerrno cfloat charconv chrono cinttypes climits
  cmath compare complex concepts condition_variable cstddef cstdint cstdio cstdlib cstring ctime
  deque exception execution filesystem fstream functional future initializer_list iomanip ios
  iosfwd iostream istream iterator limits list map memory memory_resource mutex new numbers
  numeric optional ostream queue random ranges ratio regex set shared_mutex source_location span
  sstream stack stdexcept streambuf string string_view system_error thread tuple type_traits
  typeindex typeinfo unordered_map unordered_set utility valarray variant vector version
  atomic semaphore latch barrier stop_token csignal cstdarg)
# What core may not use even though it is standard: threads and clocks.
set(core_banned thread mutex shared_mutex condition_variable future atomic semaphore latch
  barrier stop_token chrono ctime csignal filesystem fstream iostream)

function(allowed layer header out)
  set(ok FALSE)
  if(header MATCHES "^<([a-z_]+)>$")
    set(name ${CMAKE_MATCH_1})
    list(FIND std_headers ${name} idx)
    if(NOT idx EQUAL -1)
      set(ok TRUE)
      if(layer STREQUAL "core")
        list(FIND core_banned ${name} banned)
        if(NOT banned EQUAL -1)
          set(ok FALSE)
        endif()
      endif()
    endif()
  endif()
  if(layer STREQUAL "core")
    if(header MATCHES "^[<\"](Eigen|unsupported/Eigen)/" OR header MATCHES "^\"core/")
      set(ok TRUE)
    endif()
  elseif(layer STREQUAL "storage")
    if(header MATCHES "^\"(core|storage)/" OR header STREQUAL "<sqlite3.h>"
       OR header MATCHES "^<(unistd|fcntl|pthread|sys/stat|sys/types|sys/resource|sched)\\.h>$"
       OR header MATCHES "^[<\"]Eigen/")
      set(ok TRUE)
    endif()
  elseif(layer STREQUAL "api")
    if(header MATCHES "^\"(core|storage|api)/" OR header MATCHES "^<nlohmann/" OR header STREQUAL "<simdjson.h>"
       OR header MATCHES "^<fmt/" OR header MATCHES "^<prometheus/" OR header MATCHES "^[<\"]Eigen/")
      set(ok TRUE)
    endif()
  endif()
  set(${out} ${ok} PARENT_SCOPE)
endfunction()

set(failures "")
set(checked 0)
foreach(layer core storage api)
  file(GLOB_RECURSE files "${ROOT}/${layer}/*.h" "${ROOT}/${layer}/*.cc")
  foreach(f ${files})
    file(STRINGS ${f} lines REGEX "^[ \t]*#[ \t]*include")
    foreach(line ${lines})
      string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]*([<\"][^>\"]+[>\"]).*$" "\\1" header "${line}")
      math(EXPR checked "${checked} + 1")
      allowed(${layer} "${header}" ok)
      if(NOT ok)
        file(RELATIVE_PATH rel ${ROOT} ${f})
        string(APPEND failures "  ${rel}: ${header} is outside the ${layer} allow-list\n")
      endif()
    endforeach()
  endforeach()
endforeach()

if(failures)
  message(FATAL_ERROR "layering check failed:\n${failures}")
endif()
message(STATUS "layering check: ${checked} includes checked, all allowed")
