#pragma once
// The OpenAPI 3.1 document of the service (api/openapi.json), embedded at
// build time by api/CMakeLists.txt as a raw string literal and served
// verbatim at GET /openapi.json.

#include <string_view>

namespace oltsm::api {

// The bytes of api/openapi.json.
std::string_view OpenApiDocument();

}  // namespace oltsm::api
