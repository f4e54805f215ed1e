#include "api/router.h"

#include <sstream>

namespace oltsm::api {
namespace {

std::vector<std::string> Split(const std::string& path) {
  std::vector<std::string> out;
  std::string cur;
  for (std::size_t i = 1; i <= path.size(); ++i) {
    if (i == path.size() || path[i] == '/') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += path[i];
    }
  }
  return out;
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

core::Result<std::string> PercentDecode(const std::string& s, bool plus_is_space) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    char c = s[i];
    if (c == '%') {
      if (i + 2 >= s.size()) return core::InvalidArgument("truncated percent escape in URL");
      const int hi = HexValue(s[i + 1]);
      const int lo = HexValue(s[i + 2]);
      if (hi < 0 || lo < 0) return core::InvalidArgument("malformed percent escape in URL");
      c = static_cast<char>(hi * 16 + lo);
      i += 2;
    } else if (c == '+' && plus_is_space) {
      c = ' ';
    }
    if (c == '\0') return core::InvalidArgument("NUL byte in URL");
    out += c;
  }
  return out;
}

core::Result<std::map<std::string, std::string>> ParseQuery(const std::string& query) {
  std::map<std::string, std::string> out;
  std::size_t start = 0;
  while (start <= query.size()) {
    std::size_t end = query.find('&', start);
    if (end == std::string::npos) end = query.size();
    const std::string part = query.substr(start, end - start);
    if (!part.empty()) {
      const std::size_t eq = part.find('=');
      auto key = PercentDecode(part.substr(0, eq), true);
      if (!key.ok()) return key.status();
      auto value = PercentDecode(eq == std::string::npos ? "" : part.substr(eq + 1), true);
      if (!value.ok()) return value.status();
      out[*key] = *value;
    }
    start = end + 1;
  }
  return out;
}

// The access rule of DESIGN §6 for a routed request; OK or 401/403.
core::Status CheckAccess(const Route& route, RequestContext& ctx, Authenticator& auth) {
  if (route.access == Access::kPublic) return core::Status::Ok();
  auto principal = auth.Authenticate(ctx.request.Header("authorization"));
  if (!principal.ok()) return principal.status();
  ctx.principal = *principal;
  const Role role = principal->role;
  auto denied = [](const std::string& why) { return core::Status(core::StatusCode::kPermissionDenied, why); };
  switch (route.access) {
    case Access::kPublic: break;
    case Access::kRobot:
      if (role == Role::kOperator) return denied("this route needs a robot or admin token");
      break;
    case Access::kOperator:
      if (role == Role::kRobot) return denied("this route needs an operator or admin token");
      break;
    case Access::kAdmin:
      if (role != Role::kAdmin) return denied("this route needs an admin token");
      break;
  }
  // Grants are checked before existence, so a token learns nothing about
  // maps it may not use.
  if (auto it = ctx.params.find("map"); it != ctx.params.end() && !principal->MayUseMap(it->second)) {
    return denied("this token is not granted this map");
  }
  return core::Status::Ok();
}

void Router::Add(Route route) { routes_.push_back(std::move(route)); }

core::Result<const Route*> Router::Match(const HttpRequest& request, RequestContext* context) const {
  const std::string& target = request.target;
  if (target.empty() || target[0] != '/') return core::InvalidArgument("request target must be an absolute path");
  const std::size_t q = target.find('?');
  auto path = PercentDecode(target.substr(0, q), false);
  if (!path.ok()) return path.status();
  auto query = ParseQuery(q == std::string::npos ? "" : target.substr(q + 1));
  if (!query.ok()) return query.status();

  const std::vector<std::string> segments = Split(*path);
  std::string allowed;
  for (const Route& route : routes_) {
    const std::vector<std::string> pattern = Split(route.pattern);
    if (pattern.size() != segments.size()) continue;
    std::map<std::string, std::string> params;
    bool match = true;
    for (std::size_t i = 0; i < pattern.size() && match; ++i) {
      const std::string& p = pattern[i];
      if (p.size() > 2 && p.front() == '{' && p.back() == '}') {
        if (segments[i].empty()) match = false;
        params[p.substr(1, p.size() - 2)] = segments[i];
      } else if (p != segments[i]) {
        match = false;
      }
    }
    if (!match) continue;
    if (route.method != request.method) {
      if (allowed.find(route.method) == std::string::npos) {
        allowed += allowed.empty() ? route.method : ", " + route.method;
      }
      continue;
    }
    context->request = request;
    context->path = *path;
    context->params = std::move(params);
    context->query = std::move(*query);
    return &route;
  }
  if (!allowed.empty()) {
    return core::Status(core::StatusCode::kMethodNotAllowed,
                        "method " + request.method + " not allowed here; allowed: " + allowed);
  }
  return core::NotFound("no route for " + *path);
}

}  // namespace oltsm::api
