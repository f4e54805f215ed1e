#pragma once
// Beast messages ⇄ the api's request/response values, and the framing
// checks the server makes on top of Beast's parser. Pure functions: no socket.

#include <boost/beast/http.hpp>

#include <string>

#include "api/http.h"
#include "core/status.h"

namespace oltsm::server {

// Checks what Beast lets through of a request header's framing (DESIGN §6):
// InvalidArgument (field "transfer-encoding") for a Transfer-Encoding in
// HTTP/1.0, and for one whose codings are not exactly "chunked" — a last
// coding other than chunked leaves the body length undefined, and no other
// coding is supported. Beast itself refuses Content-Length with
// Transfer-Encoding and differing Content-Lengths.
core::Status CheckFraming(const boost::beast::http::request_header<>& header);

// The api's value of a request header, with an empty body (header names
// lower-cased, repeated fields joined with ", ").
api::HttpRequest ToApiRequestHead(const boost::beast::http::request_header<>& message, const std::string& remote);

// The api's value of `message` (header names lower-cased, repeated fields
// joined with ", "); moves the body out of `message`.
api::HttpRequest ToApiRequest(boost::beast::http::request<boost::beast::http::string_body>& message,
                              const std::string& remote);

// The Beast response for `response` in HTTP `version` (10 or 11): status,
// extra headers, Content-Type and Content-Length; no body for 1xx, 204, 304.
// Connection is left to the caller (keep_alive()). The body is moved, not
// copied (an export is tens of MB).
boost::beast::http::response<boost::beast::http::string_body> ToBeastResponse(
    api::HttpResponse response, unsigned version);

// A problem+json answer for statuses no core::StatusCode maps to (408).
api::HttpResponse MakeProblem(int status, const std::string& title, const std::string& detail);

// The target's path without its query, at most 512 bytes: what logs show.
std::string LoggedPath(boost::beast::string_view target);

}  // namespace oltsm::server
