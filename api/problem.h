#pragma once
// RFC 9457 problem+json from one mapping of Status codes to HTTP statuses
// (STYLE.md "Errors"), and the JSON response helpers every handler uses.

#include <nlohmann/json_fwd.hpp>
#include <string>

#include "api/http.h"
#include "core/status.h"

namespace oltsm::api {

// InvalidArgument 400, Unauthenticated 401, PermissionDenied 403, NotFound
// 404, MethodNotAllowed 405, AlreadyExists/FailedPrecondition 409,
// PayloadTooLarge 413, UnsupportedMediaType 415, ResourceExhausted 429,
// HeaderTooLarge 431, Unavailable 503, Internal/DataLoss 500.
int HttpStatusFor(core::StatusCode code);

// application/problem+json: {type, title, status, detail, field?}; adds
// Retry-After for 429/503 and WWW-Authenticate for 401.
HttpResponse ProblemResponse(const core::Status& status);

// application/json with `body` serialized compactly.
HttpResponse JsonResponse(int status, const nlohmann::json& body);

}  // namespace oltsm::api
