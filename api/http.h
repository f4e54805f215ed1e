#pragma once
// The request and response values the handlers take and return. No socket,
// no Beast: server/ converts Beast messages to and from these, so every
// handler is testable as a plain function.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace oltsm::api {

struct HttpRequest {
  std::string method;  // "GET", "POST", ...
  std::string target;  // path plus query, as received: "/v1/maps?limit=5"
  // Header names lower-cased.
  std::map<std::string, std::string> headers;
  std::string body;
  std::string remote;  // peer address, for logs and rate limits

  // Header value or "" when absent (name lower-case).
  const std::string& Header(const std::string& name) const;
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::vector<std::pair<std::string, std::string>> headers;  // extra headers
  std::string body;
};

}  // namespace oltsm::api
