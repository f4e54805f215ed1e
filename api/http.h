#pragma once
// The request and response values the handlers take and return. No socket,
// no Beast: server/ converts Beast messages to and from these, so every
// handler is testable as a plain function.

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::api {

// A request body decoded while it arrives, for the routes that declare one
// (the import, up to 16 MB): the server feeds each chunk as it reads it and
// never holds the body whole; the handler then takes the decoder's result.
class BodyDecoder {
 public:
  virtual ~BodyDecoder() = default;
  // The next bytes of the body. An error ends the request: it is the answer
  // (nothing was changed), and the rest of the body is not read.
  virtual core::Status Feed(std::string_view bytes) = 0;
};

struct HttpRequest {
  std::string method;  // "GET", "POST", ...
  std::string target;  // path plus query, as received: "/v1/maps?limit=5"
  // Header names lower-cased.
  std::map<std::string, std::string> headers;
  std::string body;
  // Set instead of `body` when the server decoded the body as it streamed
  // in (Service::BeginBody); the route's handler knows its type.
  std::shared_ptr<BodyDecoder> decoded_body;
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
