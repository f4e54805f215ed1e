#include "api/problem.h"

#include <nlohmann/json.hpp>

namespace oltsm::api {

using core::StatusCode;

int HttpStatusFor(StatusCode code) {
  switch (code) {
    case StatusCode::kOk: return 200;
    case StatusCode::kInvalidArgument: return 400;
    case StatusCode::kUnauthenticated: return 401;
    case StatusCode::kPermissionDenied: return 403;
    case StatusCode::kNotFound: return 404;
    case StatusCode::kMethodNotAllowed: return 405;
    case StatusCode::kAlreadyExists: return 409;
    case StatusCode::kFailedPrecondition: return 409;
    case StatusCode::kPayloadTooLarge: return 413;
    case StatusCode::kUnsupportedMediaType: return 415;
    case StatusCode::kResourceExhausted: return 429;
    case StatusCode::kHeaderTooLarge: return 431;
    case StatusCode::kUnavailable: return 503;
    case StatusCode::kInternal: return 500;
    case StatusCode::kDataLoss: return 500;
  }
  return 500;
}

namespace {
const char* TitleFor(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 409: return "Conflict";
    case 413: return "Content Too Large";
    case 415: return "Unsupported Media Type";
    case 429: return "Too Many Requests";
    case 431: return "Request Header Fields Too Large";
    case 503: return "Service Unavailable";
    default: return "Internal Server Error";
  }
}
}  // namespace

HttpResponse ProblemResponse(const core::Status& status) {
  HttpResponse r;
  r.status = HttpStatusFor(status.code());
  r.content_type = "application/problem+json";
  nlohmann::json body = {
      {"type", std::string("https://oltsm.dev/problems/") + core::StatusCodeName(status.code())},
      {"title", TitleFor(r.status)},
      {"status", r.status},
      {"detail", status.message()},
  };
  if (!status.field().empty()) body["field"] = status.field();
  if (r.status == 429 || r.status == 503) {
    const int ms = status.retry_after_ms() > 0 ? status.retry_after_ms() : 1000;
    r.headers.emplace_back("Retry-After", std::to_string((ms + 999) / 1000));
    body["retry_after_ms"] = ms;
  }
  if (r.status == 401) r.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"oltsm\"");
  r.body = body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return r;
}

HttpResponse JsonResponse(int status, const nlohmann::json& body) {
  HttpResponse r;
  r.status = status;
  r.body = body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return r;
}

}  // namespace oltsm::api
