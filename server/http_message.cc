#include "server/http_message.h"

#include <algorithm>
#include <string_view>
#include <utility>
#include <vector>

#include "server/log.h"

namespace oltsm::server {

namespace http = boost::beast::http;

namespace {

// Longest path written to a log line.
constexpr std::size_t kMaxLoggedPath = 512;

std::string_view TrimOws(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(c >= 'A' && c <= 'Z' ? c + 32 : c); });
  return out;
}

}  // namespace

core::Status CheckFraming(const http::request_header<>& header) {
  std::vector<std::string> codings;
  bool present = false;
  for (auto [it, end] = header.equal_range(http::field::transfer_encoding); it != end; ++it) {
    present = true;
    std::string_view value(it->value().data(), it->value().size());
    while (!value.empty()) {
      const std::size_t comma = value.find(',');
      std::string_view element = value.substr(0, comma);
      value = comma == std::string_view::npos ? std::string_view() : value.substr(comma + 1);
      element = TrimOws(element.substr(0, element.find(';')));
      if (!element.empty()) codings.push_back(Lower(element));
    }
  }
  if (!present) return core::Status::Ok();
  if (header.version() < 11) {
    return core::InvalidArgument("Transfer-Encoding is not allowed in HTTP/1.0", "transfer-encoding");
  }
  if (codings.empty() || codings.back() != "chunked") {
    return core::InvalidArgument("the last transfer coding must be chunked", "transfer-encoding");
  }
  if (codings.size() > 1) {
    return core::InvalidArgument("only the chunked transfer coding is supported", "transfer-encoding");
  }
  return core::Status::Ok();
}

api::HttpRequest ToApiRequestHead(const http::request_header<>& message, const std::string& remote) {
  api::HttpRequest request;
  request.method = std::string(message.method_string());
  request.target = std::string(message.target());
  for (const auto& field : message) {
    std::string name = Lower(std::string_view(field.name_string().data(), field.name_string().size()));
    const std::string_view value(field.value().data(), field.value().size());
    auto [it, inserted] = request.headers.try_emplace(std::move(name), value);
    if (!inserted) {
      it->second += ", ";
      it->second += value;
    }
  }
  request.remote = remote;
  return request;
}

api::HttpRequest ToApiRequest(http::request<http::string_body>& message, const std::string& remote) {
  api::HttpRequest request = ToApiRequestHead(message, remote);
  request.body = std::move(message.body());
  return request;
}

http::response<http::string_body> ToBeastResponse(api::HttpResponse response, unsigned version) {
  http::response<http::string_body> out(static_cast<http::status>(response.status), version);
  for (const auto& [name, value] : response.headers) out.insert(name, value);
  const bool bodyless = response.status < 200 || response.status == 204 || response.status == 304;
  if (!bodyless) {
    if (!response.content_type.empty()) out.set(http::field::content_type, response.content_type);
    out.body() = std::move(response.body);
    out.prepare_payload();
  }
  return out;
}

api::HttpResponse MakeProblem(int status, const std::string& title, const std::string& detail) {
  api::HttpResponse response;
  response.status = status;
  response.content_type = "application/problem+json";
  std::string body = R"({"type":"about:blank","title":)";
  AppendJsonString(body, title);
  body += ",\"status\":" + std::to_string(status) + ",\"detail\":";
  AppendJsonString(body, detail);
  body += "}";
  response.body = std::move(body);
  return response;
}

std::string LoggedPath(boost::beast::string_view target) {
  const std::string_view view(target.data(), target.size());
  return std::string(view.substr(0, std::min(view.find('?'), kMaxLoggedPath)));
}

}  // namespace oltsm::server
