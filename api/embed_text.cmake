# Writes a .cc defining `std::string_view oltsm::api::<FUNCTION>()` that
# returns the bytes of INPUT, as a raw string literal. Run as
#   cmake -DINPUT=<file> -DOUTPUT=<file.cc> -DFUNCTION=<name> -DHEADER=<include> -P embed_text.cmake
foreach(var INPUT OUTPUT FUNCTION HEADER)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "pass -D${var}=...")
  endif()
endforeach()
file(READ "${INPUT}" text)
set(delim "oltsm_embed")
string(FIND "${text}" ")${delim}\"" clash)
if(NOT clash EQUAL -1)
  message(FATAL_ERROR "${INPUT} contains the raw-string delimiter )${delim}\"")
endif()
file(WRITE "${OUTPUT}.tmp"
  "// Generated from ${INPUT} by api/embed_text.cmake: do not edit.\n"
  "#include \"${HEADER}\"\n\n"
  "namespace oltsm::api {\n\n"
  "std::string_view ${FUNCTION}() {\n"
  "  static constexpr char kText[] = R\"${delim}(${text})${delim}\";\n"
  "  return std::string_view(kText, sizeof(kText) - 1);\n"
  "}\n\n"
  "}  // namespace oltsm::api\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
