// The maps routes through Service::HandleSync: request values in, response
// values out, no socket, real SQLite files in the build tree.
#include <gtest/gtest.h>

#include "api/service.h"
#include "tests/api/test_service.h"

namespace oltsm::api {
namespace {

using testing::FreshDir;
using testing::Open;
using testing::Json;
using testing::Req;

// Create, list, get, delete; the map survives a restart of the service.
TEST(MapsApiTest, LifeOfAMap) {
  const std::string dir = FreshDir("life");
  {
    auto s = Open(dir);
    HttpResponse created = s->HandleSync(Req("POST", "/v1/maps", R"({"name":"hall","landmark_classes":["door","sign"]})"));
    ASSERT_EQ(created.status, 201) << created.body;
    EXPECT_EQ(Json(created)["name"], "hall");
    EXPECT_EQ(Json(created)["dynamic_classes"][0], "person");
    EXPECT_EQ(s->HandleSync(Req("POST", "/v1/maps", R"({"name":"hall"})")).status, 409);
    auto list = Json(s->HandleSync(Req("GET", "/v1/maps")));
    ASSERT_EQ(list["maps"].size(), 1u);
    EXPECT_EQ(list["maps"][0]["landmark_classes"][1], "sign");
  }
  {
    auto s = Open(dir);
    HttpResponse got = s->HandleSync(Req("GET", "/v1/maps/hall"));
    ASSERT_EQ(got.status, 200) << got.body;
    EXPECT_EQ(Json(got)["revision"], 0);
    EXPECT_EQ(s->HandleSync(Req("DELETE", "/v1/maps/hall")).status, 204);
    EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/hall")).status, 404);
    EXPECT_EQ(Json(s->HandleSync(Req("GET", "/v1/maps")))["maps"].size(), 0u);
  }
}

// Each bad body is a 4xx problem+json naming the fault, and creates nothing.
TEST(MapsApiTest, BadBodiesNameTheirFault) {
  auto s = Open(FreshDir("bad"));
  struct Case {
    std::string body;
    int status;
    std::string field;
  } cases[] = {
      {R"({"name":"hall",)", 400, ""},
      {R"({"landmark_classes":["door"]})", 400, "/name"},
      {R"({"name":7})", 400, "/name"},
      {R"({"name":"hall","landmark_classes":"door"})", 400, "/landmark_classes"},
      {R"({"name":"hall","colour":"red"})", 400, "/colour"},
      {R"({"name":"Hall"})", 400, "/name"},
      {R"({"name":"hall","thresholds":{"min_score":2}})", 400, "/thresholds/min_score"},
      {R"({"name":"hall","thresholds":{"knn":1.5}})", 400, "/thresholds/knn"},
      {R"([1,2])", 400, ""},
      {std::string(40, '[') + std::string(40, ']'), 400, ""},
  };
  for (const Case& c : cases) {
    HttpResponse r = s->HandleSync(Req("POST", "/v1/maps", c.body));
    EXPECT_EQ(r.status, c.status) << c.body;
    EXPECT_EQ(r.content_type, "application/problem+json");
    auto problem = Json(r);
    EXPECT_EQ(problem["status"], c.status);
    if (!c.field.empty()) {
      EXPECT_EQ(problem.value("field", ""), c.field) << c.body;
    }
  }
  HttpRequest xml = Req("POST", "/v1/maps", "<map/>");
  xml.headers["content-type"] = "application/xml";
  EXPECT_EQ(s->HandleSync(xml).status, 415);
  EXPECT_EQ(Json(s->HandleSync(Req("GET", "/v1/maps")))["maps"].size(), 0u);
}

// Access: no token 401 with WWW-Authenticate, wrong role or map 403.
TEST(MapsApiTest, TokensGateTheRoutes) {
  const std::string dir = FreshDir("auth");
  const std::string tokens = dir + "/tokens.json";
  FILE* f = std::fopen(tokens.c_str(), "w");
  std::fputs(R"({"tokens":[{"token":"admin-token-0123456789","role":"admin"},
    {"token":"operator-token-0123456789","role":"operator","maps":["hall"]},
    {"token":"robot-token-0123456789","role":"robot","robot_id":"r1","maps":["hall"]}]})",
             f);
  std::fclose(f);
  ServiceOptions o;
  o.data_dir = dir;
  o.tokens_file = tokens;
  auto opened = Service::Open(o);
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  std::unique_ptr<Service> s = std::move(*opened);
  EXPECT_EQ(s->HandleSync(Req("GET", "/healthz")).status, 200);
  HttpResponse none = s->HandleSync(Req("GET", "/v1/maps"));
  EXPECT_EQ(none.status, 401);
  ASSERT_FALSE(none.headers.empty());
  EXPECT_EQ(none.headers[0].first, "WWW-Authenticate");
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps", "", "wrong-token-0123456789")).status, 401);
  EXPECT_EQ(s->HandleSync(Req("POST", "/v1/maps", R"({"name":"hall"})", "operator-token-0123456789")).status, 403);
  EXPECT_EQ(s->HandleSync(Req("POST", "/v1/maps", R"({"name":"hall"})", "admin-token-0123456789")).status, 201);
  EXPECT_EQ(s->HandleSync(Req("POST", "/v1/maps", R"({"name":"yard"})", "admin-token-0123456789")).status, 201);
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/hall", "", "operator-token-0123456789")).status, 200);
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/yard", "", "operator-token-0123456789")).status, 403);
  // Not granted and missing look the same: existence does not leak.
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/nope", "", "operator-token-0123456789")).status, 403);
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/hall", "", "robot-token-0123456789")).status, 403);
  EXPECT_EQ(s->HandleSync(Req("DELETE", "/v1/maps/hall", "", "operator-token-0123456789")).status, 403);
}

}  // namespace
}  // namespace oltsm::api
