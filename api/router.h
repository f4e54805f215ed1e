#pragma once
// The router: patterns like "/v1/maps/{map}/nodes/{id}" matched segment by
// segment; 404 for an unknown path, 405 (with Allow) for a known path and an
// unknown method. The routes themselves are listed in one file: api/routes.cc.

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "api/auth.h"
#include "api/http.h"
#include "api/service.h"
#include "core/status.h"

namespace oltsm::api {

// Who may call a route (DESIGN §6 "Access").
enum class Access {
  kPublic,    // health and metrics
  kRobot,     // frames and localize, as the token's own robot, on granted maps
  kOperator,  // read, export, events (admin too)
  kAdmin,     // create, delete, import, snapshot
};

// A request after routing: path parameters and the decoded query.
struct RequestContext {
  HttpRequest request;
  std::string path;                            // decoded path, no query
  std::map<std::string, std::string> params;   // {map} → "hall"
  std::map<std::string, std::string> query;    // decoded query parameters
  Principal principal;                         // who is calling (after auth)
};

using Handler = std::function<void(RequestContext context, Respond respond)>;
// For a route whose body is decoded as it streams in: the checks the header
// decides, then the decoder (Service::BeginBody).
using BodyStarter = std::function<core::Result<std::shared_ptr<BodyDecoder>>(RequestContext& context)>;

struct Route {
  Route() = default;
  Route(std::string m, std::string p, Access a, Handler h, BodyStarter b = {})
      : method(std::move(m)), pattern(std::move(p)), access(a), handler(std::move(h)), begin_body(std::move(b)) {}

  std::string method;
  std::string pattern;
  Access access = Access::kOperator;
  Handler handler;
  BodyStarter begin_body;  // empty: the body is read whole first
};

class Router {
 public:
  void Add(Route route);
  // Matches the request; NotFound / MethodNotAllowed when nothing fits.
  // On success fills `context` and returns the route.
  core::Result<const Route*> Match(const HttpRequest& request, RequestContext* context) const;
  const std::vector<Route>& routes() const { return routes_; }

 private:
  std::vector<Route> routes_;
};

// The access rule of DESIGN §6 for a routed request: authenticates the
// bearer token into ctx.principal, checks the route's role and the map
// grant (before existence, so nothing leaks). OK, 401 or 403.
core::Status CheckAccess(const Route& route, RequestContext& ctx, Authenticator& auth);

// Percent-decodes `s` ('+' kept as is in paths, decoded as space in queries).
// InvalidArgument on a malformed escape or an embedded NUL.
core::Result<std::string> PercentDecode(const std::string& s, bool plus_is_space);

// Splits "a=1&b=2" into a map (last value wins); InvalidArgument on bad escapes.
core::Result<std::map<std::string, std::string>> ParseQuery(const std::string& query);

}  // namespace oltsm::api
