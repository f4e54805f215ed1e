#include "api/router.h"

#include <gtest/gtest.h>

namespace oltsm::api {
namespace {

Router MakeRouter() {
  Router r;
  r.Add({"GET", "/v1/maps/{map}", Access::kOperator, nullptr});
  r.Add({"DELETE", "/v1/maps/{map}", Access::kAdmin, nullptr});
  r.Add({"GET", "/v1/maps/{map}/nodes/{id}", Access::kOperator, nullptr});
  return r;
}

HttpRequest Req(const std::string& method, const std::string& target) {
  HttpRequest r;
  r.method = method;
  r.target = target;
  return r;
}

// Path parameters and decoded query parameters come out of a match.
TEST(RouterTest, MatchesParametersAndQuery) {
  Router r = MakeRouter();
  RequestContext ctx;
  auto route = r.Match(Req("GET", "/v1/maps/hall/nodes/42?class=door&limit=5&x=a%20b"), &ctx);
  ASSERT_TRUE(route.ok());
  EXPECT_EQ(ctx.params["map"], "hall");
  EXPECT_EQ(ctx.params["id"], "42");
  EXPECT_EQ(ctx.query["class"], "door");
  EXPECT_EQ(ctx.query["x"], "a b");
}

// A known path with the wrong method is 405 naming the allowed ones; an
// unknown path is 404; a bad escape is 400.
TEST(RouterTest, UnknownPathAndMethodAreDistinguished) {
  Router r = MakeRouter();
  RequestContext ctx;
  auto wrong = r.Match(Req("POST", "/v1/maps/hall"), &ctx);
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().code(), core::StatusCode::kMethodNotAllowed);
  EXPECT_NE(wrong.status().message().find("GET, DELETE"), std::string::npos);
  EXPECT_EQ(r.Match(Req("GET", "/v1/nothing"), &ctx).status().code(), core::StatusCode::kNotFound);
  EXPECT_EQ(r.Match(Req("GET", "/v1/maps/%zz"), &ctx).status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.Match(Req("GET", "/v1/maps/a%00b"), &ctx).status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.Match(Req("GET", "/v1/maps/"), &ctx).status().code(), core::StatusCode::kNotFound);
}

}  // namespace
}  // namespace oltsm::api
