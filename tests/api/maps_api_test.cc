// The maps routes through Service::HandleSync: request values in, response
// values out, no socket, real SQLite files in the build tree.
#include <gtest/gtest.h>

#include <chrono>
#include <future>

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

// A service that opens its maps in the background (the server's start)
// answers at once: a map still opening is 503 with Retry-After, /readyz is
// 503 and /healthz 200 until every map is open; then the map answers. A
// service closed while a map opens stops cleanly. The map is a 40k-node
// import, which takes a few hundred ms to open; Open returns right after
// listing the catalog.
TEST(MapsApiTest, MapsOpeningInTheBackgroundAre503UntilOpen) {
  const std::string dir = FreshDir("background_open");
  {
    auto s = Open(dir);
    ASSERT_EQ(s->HandleSync(Req("POST", "/v1/maps", R"({"name":"hall","landmark_classes":["door","sign"]})")).status,
              201);
    nlohmann::json nodes = nlohmann::json::array();
    for (int k = 0; k < 40000; ++k) {
      nodes.push_back({{"id", k + 1},
                       {"class", k % 2 ? "door" : "sign"},
                       {"position", {{"x", 2.0 * (k % 200)}, {"y", 2.0 * (k / 200)}, {"z", 1.0}}}});
    }
    HttpResponse imported = s->HandleSync(Req("POST", "/v1/maps/hall/import", nlohmann::json{{"nodes", nodes}}.dump()));
    ASSERT_EQ(imported.status, 200) << imported.body.substr(0, 300);
  }
  std::promise<core::Status> opened;
  ServiceOptions o;
  o.data_dir = dir;
  o.open_maps_in_background = true;
  o.maps_opened = [&opened](const core::Status& st) { opened.set_value(st); };
  auto started = Service::Open(o);
  ASSERT_TRUE(started.ok()) << started.status().ToString();
  std::unique_ptr<Service> s = std::move(*started);
  HttpResponse early = s->HandleSync(Req("GET", "/v1/maps/hall"));
  EXPECT_EQ(early.status, 503) << early.body;
  EXPECT_EQ(early.content_type, "application/problem+json");
  bool retry_after = false;
  for (const auto& [name, value] : early.headers) retry_after = retry_after || (name == "Retry-After" && value == "1");
  EXPECT_TRUE(retry_after);
  EXPECT_NE(Json(early).value("detail", "").find("opening"), std::string::npos) << early.body;
  EXPECT_EQ(s->HandleSync(Req("DELETE", "/v1/maps/hall")).status, 503);
  EXPECT_EQ(s->HandleSync(Req("GET", "/readyz")).status, 503);
  EXPECT_EQ(s->HandleSync(Req("GET", "/healthz")).status, 200);
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/nope")).status, 404);
  EXPECT_FALSE(s->Ready());
  auto done = opened.get_future();
  ASSERT_EQ(done.wait_for(std::chrono::seconds(60)), std::future_status::ready);
  EXPECT_TRUE(done.get().ok());
  EXPECT_TRUE(s->Ready());
  EXPECT_EQ(s->HandleSync(Req("GET", "/readyz")).status, 200);
  HttpResponse info = s->HandleSync(Req("GET", "/v1/maps/hall"));
  ASSERT_EQ(info.status, 200) << info.body;
  EXPECT_EQ(Json(info)["nodes"], 40000);
  s.reset();
  // Closed while the map opens: the open finishes, then everything closes.
  o.maps_opened = nullptr;
  auto again = Service::Open(o);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)->HandleSync(Req("GET", "/v1/maps/hall")).status, 503);
  again->reset();
  auto last = Open(dir);
  EXPECT_EQ(last->HandleSync(Req("GET", "/v1/maps/hall")).status, 200);
}

// GET /robots a page at a time, in robot id order, filtered by state; each
// robot with its last committed seq and stamp; bad parameters are 400s.
TEST(MapsApiTest, RobotsComeAPageAtATime) {
  auto s = Open(FreshDir("robots_pages"));
  ASSERT_EQ(s->HandleSync(Req("POST", "/v1/maps", R"({"name":"hall","landmark_classes":["door","sign"]})")).status, 201);
  for (int r = 0; r < 5; ++r) {
    nlohmann::json frame = {{"robot_id", "r" + std::to_string(r)},
                            {"boot_id", "b"},
                            {"seq", 3},
                            {"stamp", {{"sec", 1700000000 + r}, {"nanosec", 0}}},
                            {"compass_heading_deg", 0.0},
                            {"extrinsics",
                             {{"header", {{"frame_id", "base_link"}}},
                              {"child_frame_id", "camera"},
                              {"transform",
                               {{"translation", {{"x", 0.3}, {"y", 0.0}, {"z", 1.2}}},
                                {"rotation", {{"x", -0.5}, {"y", 0.5}, {"z", -0.5}, {"w", 0.5}}}}}}},
                            {"detections", {{"header", {{"frame_id", "camera"}}}, {"detections", nlohmann::json::array()}}}};
    HttpResponse posted = s->HandleSync(Req("POST", "/v1/maps/hall/frames", frame.dump()));
    ASSERT_EQ(posted.status, 200) << posted.body;
  }
  std::vector<std::string> seen;
  std::string token;
  for (int page = 0; page < 5; ++page) {
    std::string target = "/v1/maps/hall/robots?limit=2";
    if (!token.empty()) target += "&page_token=" + token;
    HttpResponse got = s->HandleSync(Req("GET", target));
    ASSERT_EQ(got.status, 200) << got.body;
    const nlohmann::json body = Json(got);
    ASSERT_LE(body["robots"].size(), 2u);
    for (const auto& robot : body["robots"]) {
      seen.push_back(robot["robot_id"]);
      EXPECT_EQ(robot["last_committed_seq"], 3);
      EXPECT_EQ(robot["last_seen"]["sec"], 1700000000 + std::stoi(robot["robot_id"].get<std::string>().substr(1)));
    }
    if (!body.contains("next_page_token")) break;
    token = body["next_page_token"];
  }
  EXPECT_EQ(seen, (std::vector<std::string>{"r0", "r1", "r2", "r3", "r4"}));
  // Every robot is in one state; the three filters split them.
  std::size_t by_state = 0;
  for (const char* state : {"new", "tracking", "lost"}) {
    HttpResponse got = s->HandleSync(Req("GET", std::string("/v1/maps/hall/robots?limit=1000&state=") + state));
    ASSERT_EQ(got.status, 200) << got.body;
    for (const auto& robot : Json(got)["robots"]) EXPECT_EQ(robot["state"], state);
    by_state += Json(got)["robots"].size();
  }
  EXPECT_EQ(by_state, 5u);
  EXPECT_EQ(Json(s->HandleSync(Req("GET", "/v1/maps/hall/robots")))["robots"].size(), 5u);
  for (const char* bad : {"?limit=0", "?limit=1001", "?limit=x", "?state=asleep", "?robot=r1"}) {
    HttpResponse got = s->HandleSync(Req("GET", std::string("/v1/maps/hall/robots") + bad));
    EXPECT_EQ(got.status, 400) << bad << ": " << got.body;
    EXPECT_EQ(got.content_type, "application/problem+json") << bad;
  }
}

}  // namespace
}  // namespace oltsm::api
