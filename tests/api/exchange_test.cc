// Export, import, snapshot, stats, metrics and the OpenAPI document through
// Service::HandleSync: request values in, response values out, no socket,
// real SQLite files in the build tree.
#include "api/export.h"

#include <gtest/gtest.h>

#include <thread>
#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <condition_variable>
#include <mutex>
#include <pthread.h>
#include <sched.h>
#include <filesystem>
#include <numbers>
#include <random>
#include <tuple>

#include "api/handlers.h"
#include "api/metrics.h"
#include "api/router.h"
#include "api/service.h"
#include "core/edge_rule.h"
#include "storage/map_store.h"
#include "storage/thread_role.h"
#include "tests/api/test_service.h"

namespace oltsm::api {
namespace {

using nlohmann::json;
using testing::FreshDir;
using testing::Open;
using testing::Json;
using testing::Req;

void CreateMap(Service& s, const std::string& name, const std::string& extra = "") {
  HttpResponse r = s.HandleSync(
      Req("POST", "/v1/maps", R"({"name":")" + name + R"(","landmark_classes":["door","sign","pillar"])" + extra + "}"));
  ASSERT_EQ(r.status, 201) << r.body;
}

// A survey of a corridor: doors every 3 m on both walls, signs and pillars
// between, small deterministic jitter; edges left to the edge rule.
json Survey(int doors) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> jitter(-0.05, 0.05);
  json nodes = json::array();
  int id = 1;
  for (int k = 0; k < doors; ++k) {
    for (double wall : {-1.5, 1.5}) {
      nodes.push_back({{"id", id++},
                       {"class", "door"},
                       {"colour", k % 2 ? "red" : "white"},
                       {"observations", 3 + k},
                       {"position", {{"x", 3.0 * k + jitter(rng)}, {"y", wall + jitter(rng)}, {"z", 1.0}}}});
    }
    nodes.push_back({{"id", id++},
                     {"class", k % 3 ? "sign" : "pillar"},
                     {"state", k == 2 ? "retired" : "active"},
                     {"extra", {{"note", k}, {"tag", "survey"}}},
                     {"position", {{"x", 3.0 * k + 1.5 + jitter(rng)}, {"y", jitter(rng)}, {"z", 2.0 + jitter(rng)}}}});
  }
  return {{"nodes", nodes}};
}

std::string Export(Service& s, const std::string& map, const std::string& format = "json") {
  HttpResponse r = s.HandleSync(Req("GET", "/v1/maps/" + map + "/export?format=" + format));
  EXPECT_EQ(r.status, 200) << r.body;
  return r.body;
}

json ImportOk(Service& s, const std::string& map, const json& body) {
  HttpResponse r = s.HandleSync(Req("POST", "/v1/maps/" + map + "/import", body.dump()));
  EXPECT_EQ(r.status, 200) << r.body.substr(0, 400);
  return Json(r);
}

// The JSON export is the same bytes twice, carries every attribute and a
// position per component, and its edges are stored once with i < j.
TEST(ExchangeTest, JsonExportIsDeterministicAndComplete) {
  auto s = Open(FreshDir("exchange_det"));
  CreateMap(*s, "hall");
  const json answer = ImportOk(*s, "hall", Survey(6));
  EXPECT_EQ(answer["imported_nodes"], 18);
  EXPECT_GT(answer["rule_edges"].get<int>(), 18);
  const std::string a = Export(*s, "hall");
  const std::string b = Export(*s, "hall");
  EXPECT_EQ(a, b);
  const json e = json::parse(a);
  EXPECT_EQ(e["format"], "oltsm-map-export");
  EXPECT_EQ(e["revision"], answer["revision"]);
  EXPECT_EQ(e["classes"], json::parse(R"(["door","sign","pillar"])"));
  ASSERT_EQ(e["nodes"].size(), 18u);
  const json& first = e["nodes"][0];
  for (const char* key : {"id", "class", "state", "colour", "mean_score", "observations", "first_seen", "last_seen",
                          "existence_belief", "miss_passes", "miss_sessions", "position"}) {
    EXPECT_TRUE(first.contains(key)) << key;
  }
  EXPECT_EQ(first["position"]["frame_id"], "oltsm/hall/c1");
  EXPECT_EQ(first["position"]["x"], 0.0);  // the component's oldest node is its origin
  EXPECT_EQ(e["nodes"][2]["extra"]["note"], 0);
  EXPECT_EQ(e["nodes"][8]["state"], "retired");
  for (const json& edge : e["edges"]) EXPECT_LT(edge["i"].get<int>(), edge["j"].get<int>());
  // Positions reproduce the survey's relative geometry (node 2 − node 1).
  const json survey = Survey(6);
  const double dy_survey = survey["nodes"][1]["position"]["y"].get<double>() - survey["nodes"][0]["position"]["y"].get<double>();
  EXPECT_NEAR(e["nodes"][1]["position"]["y"].get<double>(), dy_survey, 1e-6);
}

// The JSON export's numbers read back to the same doubles, in nlohmann's
// layout: integral doubles keep ".0", small and large ones an exponent of at
// least two digits, the rest fixed.
TEST(ExchangeTest, JsonExportNumbersReadBackExactly) {
  auto s = Open(FreshDir("exchange_numbers"));
  CreateMap(*s, "hall");
  const json body = json::parse(R"({
    "nodes": [
      {"id": 1, "class": "door", "mean_score": 1e-07, "existence_belief": 0.1, "observations": 3,
       "position": {"x": 0, "y": 0, "z": 0}},
      {"id": 2, "class": "sign", "mean_score": 0.25, "existence_belief": 1,
       "position": {"x": 1234.5, "y": -2.5e-06, "z": 3}}],
    "edges": [{"i": 1, "j": 2, "d": {"x": 1234.5, "y": -2.5e-06, "z": 3},
               "covariance": [1e-05, 0, 0, 0, 0.0001, 0, 0, 0, 2]}]})");
  ImportOk(*s, "hall", body);
  const std::string text = Export(*s, "hall");
  const json e = json::parse(text);
  ASSERT_EQ(e["edges"].size(), 1u);
  const json& edge = e["edges"][0];
  EXPECT_EQ(edge["d"]["x"].get<double>(), 1234.5);
  EXPECT_EQ(edge["d"]["y"].get<double>(), -2.5e-06);
  EXPECT_EQ(edge["covariance"][0].get<double>(), 1e-05);
  EXPECT_EQ(e["nodes"][0]["mean_score"].get<double>(), 1e-07);
  EXPECT_EQ(e["nodes"][0]["existence_belief"].get<double>(), 0.1);
  for (const char* literal : {R"("d":{"x":1234.5,"y":-2.5e-06,"z":3.0})", R"("covariance":[1e-05,0.0,0.0,0.0,0.0001,)",
                              R"("mean_score":1e-07,)", R"("existence_belief":0.1,)", R"("existence_belief":1.0,)"}) {
    EXPECT_NE(text.find(literal), std::string::npos) << literal;
  }
  // The same document nlohmann writes from its own parse of it.
  EXPECT_EQ(text, e.dump());
}

// An export is solved and serialized on the export thread, under SCHED_IDLE,
// not on the thread that handed it in (an I/O thread in the
// server); past one running and kMaxQueuedExports waiting, exports are
// refused 503 with Retry-After and the others still answered.
// GET /stats and POST /snapshot read the map file after the fold of what
// was acknowledged (storage/redo_log.h): they are answered on the store-read
// thread, never on the thread that handed them over (an I/O thread).
TEST(ExchangeTest, StatsAndSnapshotsRunOnTheStoreReadThread) {
  auto s = Open(FreshDir("exchange_store_read_thread"));
  CreateMap(*s, "hall");
  ImportOk(*s, "hall", Survey(3));
  for (const auto& [method, path, want] :
       std::vector<std::tuple<std::string, std::string, int>>{{"GET", "/v1/maps/hall/stats", 200},
                                                              {"POST", "/v1/maps/hall/snapshot", 201}}) {
    SCOPED_TRACE(path);
    std::mutex mutex;
    std::condition_variable cv;
    bool done = false;
    int status = 0;
    std::string thread;
    std::string body;
    s->Handle(Req(method, path), [&](HttpResponse r) {
      char name[16] = {};
      pthread_getname_np(pthread_self(), name, sizeof name);
      std::lock_guard lock(mutex);
      status = r.status;
      body = r.body;
      thread = name;
      done = true;
      cv.notify_all();
    });
    std::unique_lock lock(mutex);
    ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(30), [&] { return done; }));
    EXPECT_EQ(status, want) << body;
    EXPECT_EQ(thread, "oltsm-storeread");
  }
  // The stored counts are the import's: folded before the answer.
  const json stats = json::parse(s->HandleSync(Req("GET", "/v1/maps/hall/stats")).body);
  EXPECT_EQ(stats["stored"]["nodes"], stats["nodes"]);
  EXPECT_EQ(stats["stored"]["edges"], stats["edges"]);
}

TEST(ExchangeTest, ExportsRunOnTheExportThreadAndAreBounded) {
  auto s = Open(FreshDir("exchange_export_thread"));
  CreateMap(*s, "hall");
  ImportOk(*s, "hall", Survey(800));  // 2,400 nodes: an export takes milliseconds
  struct Answer {
    int status = 0;
    std::string body, retry_after, thread;
    int policy = -1;
  };
  constexpr int kRequests = 8;
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<Answer> answers;
  for (int k = 0; k < kRequests; ++k) {
    s->Handle(Req("GET", "/v1/maps/hall/export?format=json"), [&](HttpResponse r) {
      Answer a;
      a.status = r.status;
      a.body = r.body.substr(0, 400);
      for (const auto& [name, value] : r.headers) {
        if (name == "Retry-After") a.retry_after = value;
      }
      char name[16] = {};
      pthread_getname_np(pthread_self(), name, sizeof name);
      a.thread = name;
      a.policy = sched_getscheduler(0);
      std::lock_guard lock(mutex);
      answers.push_back(std::move(a));
      cv.notify_all();
    });
  }
  std::unique_lock lock(mutex);
  ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(60), [&] { return answers.size() == kRequests; }));
  int exported = 0, refused = 0;
  for (const Answer& a : answers) {
    if (a.status == 200) {
      ++exported;
      EXPECT_EQ(a.thread, "oltsm-export");
      EXPECT_EQ(a.policy, SCHED_IDLE);  // storage::ThreadRole::kIdle
    } else {
      ++refused;
      EXPECT_EQ(a.status, 503) << a.body;
      EXPECT_FALSE(a.retry_after.empty());
      EXPECT_NE(a.body.find("too many exports waiting"), std::string::npos) << a.body;
    }
  }
  // One running and kMaxQueuedExports waiting when the rest arrived (or one
  // fewer, if the first had not been picked up yet).
  EXPECT_GE(exported, static_cast<int>(kMaxQueuedExports));
  EXPECT_LE(exported, static_cast<int>(kMaxQueuedExports) + 1);
  EXPECT_EQ(exported + refused, kRequests);
}

// Importing map A's export into an empty map B gives the same nodes and
// edges (through the id mapping), and B's export equals A's but for the name.
TEST(ExchangeTest, ImportOfAnExportGivesTheSameGraph) {
  auto s = Open(FreshDir("exchange_roundtrip"));
  CreateMap(*s, "a");
  CreateMap(*s, "b");
  ImportOk(*s, "a", Survey(5));
  const json ea = json::parse(Export(*s, "a"));
  const json answer = ImportOk(*s, "b", ea);
  EXPECT_EQ(answer["rule_edges"], 0);
  EXPECT_EQ(answer["imported_edges"], ea["edges"].size());
  const json eb = json::parse(Export(*s, "b"));
  ASSERT_EQ(ea["nodes"].size(), eb["nodes"].size());
  ASSERT_EQ(ea["edges"].size(), eb["edges"].size());
  const json& id_map = answer["id_map"];
  std::map<std::int64_t, json> b_nodes;
  for (const json& n : eb["nodes"]) b_nodes[n["id"].get<std::int64_t>()] = n;
  for (json n : ea["nodes"]) {
    json m = b_nodes.at(id_map.at(std::to_string(n["id"].get<int>())).get<std::int64_t>());
    for (json* x : {&n, &m}) {
      x->erase("id");
      (*x)["position"].erase("component");
      (*x)["position"].erase("frame_id");
    }
    EXPECT_EQ(n, m);
  }
  std::map<std::pair<std::int64_t, std::int64_t>, json> b_edges;
  for (const json& e : eb["edges"]) b_edges[{e["i"].get<std::int64_t>(), e["j"].get<std::int64_t>()}] = e;
  for (json e : ea["edges"]) {
    const std::int64_t i = id_map.at(std::to_string(e["i"].get<int>())).get<std::int64_t>();
    const std::int64_t j = id_map.at(std::to_string(e["j"].get<int>())).get<std::int64_t>();
    ASSERT_TRUE(b_edges.count({i, j})) << e.dump();
    json f = b_edges.at({i, j});
    e.erase("i"), e.erase("j"), f.erase("i"), f.erase("j");
    EXPECT_EQ(e, f);
  }
}

// A map that is not empty gets the import appended: new ids after its own.
TEST(ExchangeTest, ImportIntoANonEmptyMapAppends) {
  auto s = Open(FreshDir("exchange_append"));
  CreateMap(*s, "hall");
  ImportOk(*s, "hall", Survey(3));
  const json second = ImportOk(*s, "hall", Survey(3));
  EXPECT_EQ(second["id_map"]["1"], 10);
  EXPECT_EQ(Json(s->HandleSync(Req("GET", "/v1/maps/hall")))["nodes"], 18);
}

// Every bad import body is a 400 naming its field, and the map (revision and
// export bytes) is unchanged.
TEST(ExchangeTest, BadImportBodiesNameTheirFieldAndChangeNothing) {
  auto s = Open(FreshDir("exchange_bad"));
  CreateMap(*s, "hall");
  ImportOk(*s, "hall", Survey(3));
  const std::string before = Export(*s, "hall");
  const std::string good_node = R"({"id":1,"class":"door","position":{"x":0,"y":0,"z":1}})";
  const std::string good_node2 = R"({"id":2,"class":"door","position":{"x":2,"y":0,"z":1}})";
  struct Case {
    std::string body;
    std::string field;
  } cases[] = {
      {R"({"nodes":[)", ""},
      {R"({})", "/nodes"},
      {R"({"nodes":[]})", "/nodes"},
      {R"({"nodes":{}})", "/nodes"},
      {R"({"nodes":[7]})", "/nodes/0"},
      {R"({"nodes":[{"class":"door","position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/id"},
      {R"({"nodes":[{"id":0,"class":"door","position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/id"},
      {R"({"nodes":[{"id":1,"class":"person","position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/class"},
      {R"({"nodes":[{"id":1,"class":"toaster","position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/class"},
      {R"({"nodes":[{"id":1,"class":"door"}]})", "/nodes/0/position"},
      {R"({"nodes":[{"id":1,"class":"door","position":{"x":0,"y":0}}]})", "/nodes/0/position/z"},
      {R"({"nodes":[{"id":1,"class":"door","position":{"x":"0","y":0,"z":0}}]})", "/nodes/0/position/x"},
      {R"({"nodes":[{"id":1,"class":"door","position":{"x":1e300,"y":0,"z":0}}]})", "/nodes/0/position"},
      {R"({"nodes":[{"id":1,"class":"door","state":"gone","position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/state"},
      {R"({"nodes":[{"id":1,"class":"door","mean_score":1.5,"position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/mean_score"},
      {R"({"nodes":[{"id":1,"class":"door","colour":5,"position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/colour"},
      {R"({"nodes":[{"id":1,"class":"door","wings":2,"position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/wings"},
      {R"({"nodes":[{"id":1,"class":"door","extra":[1],"position":{"x":0,"y":0,"z":0}}]})", "/nodes/0/extra"},
      {R"({"nodes":[{"id":1,"class":"door","first_seen":{"sec":-1},"position":{"x":0,"y":0,"z":0}}]})",
       "/nodes/0/first_seen/sec"},
      {"{\"nodes\":[" + good_node + "," + good_node + "]}", "/nodes/1/id"},
      {"{\"nodes\":[" + good_node + "," + good_node2 + "],\"edges\":[{\"i\":1,\"j\":3}]}", "/edges/0/j"},
      {"{\"nodes\":[" + good_node + "," + good_node2 + "],\"edges\":[{\"i\":1,\"j\":1}]}", "/edges/0/j"},
      {"{\"nodes\":[" + good_node + "," + good_node2 + "],\"edges\":[{\"i\":1,\"j\":2},{\"i\":2,\"j\":1}]}",
       "/edges/1"},
      {"{\"nodes\":[" + good_node + "," + good_node2 + R"(],"edges":[{"i":1,"j":2,"covariance":[1,0,0,0,1,0,0,0]}]})",
       "/edges/0/covariance"},
      {"{\"nodes\":[" + good_node + "," + good_node2 + R"(],"edges":[{"i":1,"j":2,"covariance":[1,2,0,0,1,0,0,0,1]}]})",
       "/edges/0/covariance"},
      {"{\"nodes\":[" + good_node + "," + good_node2 + R"(],"edges":[{"i":1,"j":2,"d":{"x":1,"y":0,"z":null}}]})",
       "/edges/0/d/z"},
      {"{\"nodes\":[" + good_node + R"(],"aliases":[{"alias":1,"survivor":1}]})", "/aliases/0/alias"},
      {"{\"format_version\":2,\"nodes\":[" + good_node + "]}", "/format_version"},
      {"{\"format\":\"csv\",\"nodes\":[" + good_node + "]}", "/format"},
      {"{\"nodes\":[" + good_node + "],\"colour\":1}", "/colour"},
  };
  for (const Case& c : cases) {
    HttpResponse r = s->HandleSync(Req("POST", "/v1/maps/hall/import", c.body));
    EXPECT_EQ(r.status, 400) << c.body;
    EXPECT_EQ(r.content_type, "application/problem+json");
    if (!c.field.empty()) {
      EXPECT_EQ(Json(r).value("field", ""), c.field) << c.body << " → " << r.body;
    }
  }
  HttpRequest xml = Req("POST", "/v1/maps/hall/import", "<map/>");
  xml.headers["content-type"] = "application/xml";
  EXPECT_EQ(s->HandleSync(xml).status, 415);
  EXPECT_EQ(s->HandleSync(Req("POST", "/v1/maps/nope/import", Survey(1).dump())).status, 404);
  EXPECT_EQ(Export(*s, "hall"), before);
}

// Without edges, the import's edges are exactly the edge rule's over the
// positions, with the map's K and r_max.
TEST(ExchangeTest, MissingEdgesComeFromTheEdgeRule) {
  auto s = Open(FreshDir("exchange_rule"));
  CreateMap(*s, "hall", R"(,"thresholds":{"knn":3,"edge_max_range_m":4})");
  const json survey = Survey(5);
  const json answer = ImportOk(*s, "hall", survey);
  std::vector<core::EdgeRulePoint> points;
  for (const json& n : survey["nodes"]) {
    points.push_back({Eigen::Vector3d(n["position"]["x"], n["position"]["y"], n["position"]["z"]),
                      n.value("state", "active") == "active"});
  }
  const auto expected = core::ConnectByEdgeRule(points, core::EdgeRule{3, 4.0});
  EXPECT_EQ(answer["rule_edges"].get<std::size_t>(), expected.size());
  const json e = json::parse(Export(*s, "hall"));
  std::set<std::pair<int, int>> got;
  for (const json& edge : e["edges"]) got.insert({edge["i"].get<int>() - 1, edge["j"].get<int>() - 1});
  std::set<std::pair<int, int>> want;
  for (auto [a, b] : expected) want.insert({static_cast<int>(a), static_cast<int>(b)});
  EXPECT_EQ(got, want);
}

// GeoJSON without a geo_anchor is a 409 saying why; with one, the anchor node
// sits at its lat/lon and a node 10 m magnetic north with a declination of
// 90° lies 10 m east of it on the ground.
TEST(ExchangeTest, GeoJsonNeedsAnAnchorAndRotatesByDeclination) {
  auto s = Open(FreshDir("exchange_geo"));
  CreateMap(*s, "plain");
  ImportOk(*s, "plain", Survey(2));
  HttpResponse r = s->HandleSync(Req("GET", "/v1/maps/plain/export?format=geojson"));
  EXPECT_EQ(r.status, 409);
  EXPECT_EQ(r.content_type, "application/problem+json");
  EXPECT_NE(Json(r)["detail"].get<std::string>().find("geo_anchor"), std::string::npos);
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/plain/export?format=shapefile")).status, 400);

  CreateMap(*s, "geo", R"(,"geo_anchor":{"node":1,"lat":48.0,"lon":11.0,"declination":90})");
  ImportOk(*s, "geo", json::parse(R"({"nodes":[
      {"id":1,"class":"door","position":{"x":0,"y":0,"z":1}},
      {"id":2,"class":"sign","position":{"x":0,"y":10,"z":1}},
      {"id":3,"class":"door","position":{"x":500,"y":0,"z":1,"component":9}}],
    "edges":[{"i":1,"j":2}]})"));
  r = s->HandleSync(Req("GET", "/v1/maps/geo/export?format=geojson"));
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.content_type, "application/geo+json");
  const json g = Json(r);
  EXPECT_EQ(g["type"], "FeatureCollection");
  EXPECT_EQ(g["oltsm"]["nodes_in_other_components"], 1);
  std::map<int, json> points;
  for (const json& f : g["features"]) {
    if (f["geometry"]["type"] == "Point") points[f["id"].get<int>()] = f["geometry"]["coordinates"];
  }
  ASSERT_EQ(points.size(), 2u);
  EXPECT_NEAR(points[1][0].get<double>(), 11.0, 1e-12);
  EXPECT_NEAR(points[1][1].get<double>(), 48.0, 1e-12);
  const double east_m = (points[2][0].get<double>() - 11.0) * std::numbers::pi / 180 * 6378137.0 * std::cos(48.0 * std::numbers::pi / 180);
  const double north_m = (points[2][1].get<double>() - 48.0) * std::numbers::pi / 180 * 6371000.0;
  EXPECT_NEAR(east_m, 10.0, 0.05);
  EXPECT_NEAR(north_m, 0.0, 1e-6);
  // Written without a DOM, in the layout nlohmann gives it.
  EXPECT_EQ(r.body, g.dump());
  EXPECT_EQ(g["oltsm"]["geo_anchor"]["declination"], 90.0);
  EXPECT_EQ(g["oltsm"]["north_reference"], "magnetic");
}

// GraphML lists every node with its class and every edge i → j with d.
TEST(ExchangeTest, GraphMlCarriesClassesAndVectors) {
  auto s = Open(FreshDir("exchange_graphml"));
  CreateMap(*s, "hall");
  ImportOk(*s, "hall", Survey(3));
  const json e = json::parse(Export(*s, "hall"));
  HttpResponse r = s->HandleSync(Req("GET", "/v1/maps/hall/export?format=graphml"));
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type, "application/graphml+xml");
  auto count = [&](const std::string& needle) {
    std::size_t n = 0;
    for (std::size_t at = r.body.find(needle); at != std::string::npos; at = r.body.find(needle, at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("<node id="), e["nodes"].size());
  EXPECT_EQ(count("<edge source="), e["edges"].size());
  EXPECT_EQ(count("<data key=\"class\">door</data>"), 6u);
  const json& e0 = e["edges"][0];
  EXPECT_NE(r.body.find("<edge source=\"n" + std::to_string(e0["i"].get<int>()) + "\" target=\"n" +
                        std::to_string(e0["j"].get<int>()) + "\">"),
            std::string::npos);
}

// Stats count nodes by class and state and report the file's bytes; a
// snapshot is a map file holding the same graph.
TEST(ExchangeTest, StatsAndSnapshot) {
  const std::string dir = FreshDir("exchange_stats");
  auto s = Open(dir);
  CreateMap(*s, "hall");
  ImportOk(*s, "hall", Survey(4));
  HttpResponse r = s->HandleSync(Req("GET", "/v1/maps/hall/stats"));
  ASSERT_EQ(r.status, 200) << r.body;
  const json st = Json(r);
  EXPECT_EQ(st["nodes"], 12);
  EXPECT_EQ(st["nodes_by_class"]["door"]["active"], 8);
  EXPECT_EQ(st["nodes_by_class"]["sign"]["retired"], 1);
  EXPECT_EQ(st["nodes_by_state"]["retired"], 1);
  EXPECT_EQ(st["revision"], 1);
  EXPECT_GT(st["file_bytes"].get<std::int64_t>(), 0);
  EXPECT_EQ(s->HandleSync(Req("GET", "/v1/maps/hall/stats?x=1")).status, 400);

  r = s->HandleSync(Req("POST", "/v1/maps/hall/snapshot"));
  ASSERT_EQ(r.status, 201) << r.body;
  const json snap = Json(r);
  const std::string path = snap["path"];
  EXPECT_EQ(path, (std::filesystem::path(dir) / "snapshots" / "hall-1.oltsm").string());
  EXPECT_EQ(snap["bytes"].get<std::uintmax_t>(), std::filesystem::file_size(path));
  auto copy = storage::MapStore::Open(path);
  ASSERT_TRUE(copy.ok()) << copy.status().ToString();
  auto loaded = (*copy)->Load();
  ASSERT_TRUE(loaded.ok());
  EXPECT_EQ(loaded->graph.node_count(), 12u);
  EXPECT_EQ(loaded->revision, 1);
  EXPECT_EQ(s->HandleSync(Req("POST", "/v1/maps/hall/snapshot", R"({"compress":true})")).status, 400);
}

// The metric families count what they are told, per map and status; the
// /metrics route answers Prometheus text with the maps' gauges.
TEST(ExchangeTest, MetricsCountAndServeText) {
  ServiceMetrics m;
  std::vector<FrameOutcome> outcomes(3);
  outcomes[1].duplicate = true;
  outcomes[2].result.emplace();
  outcomes[2].result->loop_closure_checked = true;
  outcomes[0].result.emplace();
  outcomes[0].result->relocalization_queried = true;
  RecordFrames(m, "hall", outcomes);
  RecordFrames(m, "hall", outcomes);
  RecordLocalization(m, "hall", core::LocalizationStatus::kLocalized, 0.0004, 0.03);
  RecordRequest(m, "/v1/maps/{map}/frames", "POST", "hall", 200, 0.003);
  RecordRequest(m, "/v1/maps/{map}/frames", "POST", "nosuchmap", 404, 0.001);
  FrameStages stages;
  stages.queue_ms = 0.15;
  stages.map_ms = 0.4;
  stages.write_ms = 0.05;
  stages.sync_ms = 3.0;
  stages.ack_ms = 0.0;
  m.ObserveFrameStages("hall", stages);
  const std::string text = m.Text();
  for (const auto& [stage, le_first] : std::vector<std::pair<std::string, std::string>>{
           {"queue", "0.0002"}, {"map", "0.0005"}, {"write", "0.0001"}, {"sync", "0.005"}, {"ack", "0.0001"}}) {
    // The first bucket holding the stage's time counts it, the one below does not.
    EXPECT_NE(text.find("oltsm_frame_stage_seconds_bucket{map=\"hall\",stage=\"" + stage + "\",le=\"" + le_first +
                        "\"} 1"),
              std::string::npos)
        << stage << "\n" << text;
  }
  EXPECT_NE(text.find("oltsm_frame_stage_seconds_bucket{map=\"hall\",stage=\"sync\",le=\"0.002\"} 0"),
            std::string::npos);
  EXPECT_NE(text.find("oltsm_frame_stage_seconds_bucket{map=\"hall\",stage=\"queue\",le=\"0.0001\"} 0"),
            std::string::npos);
  EXPECT_NE(text.find("oltsm_frames_received_total{map=\"hall\"} 6"), std::string::npos) << text;
  EXPECT_NE(text.find("oltsm_frames_applied_total{map=\"hall\"} 4"), std::string::npos);
  EXPECT_NE(text.find("oltsm_frames_duplicate_total{map=\"hall\"} 2"), std::string::npos);
  EXPECT_NE(text.find("oltsm_loop_closure_checks_total{map=\"hall\"} 2"), std::string::npos);
  EXPECT_NE(text.find("oltsm_relocalization_queries_total{map=\"hall\"} 2"), std::string::npos);
  EXPECT_NE(text.find("oltsm_localizations_total{map=\"hall\",status=\"localized\"} 1"), std::string::npos);
  EXPECT_NE(text.find("oltsm_localization_stage_seconds_bucket{map=\"hall\",stage=\"queued\",le=\"0.0005\"} 1"),
            std::string::npos) << text;
  EXPECT_NE(text.find("oltsm_localization_stage_seconds_bucket{map=\"hall\",stage=\"compute\",le=\"0.02\"} 0"),
            std::string::npos);
  EXPECT_NE(text.find("oltsm_localization_stage_seconds_bucket{map=\"hall\",stage=\"compute\",le=\"0.05\"} 1"),
            std::string::npos);
  EXPECT_NE(text.find("oltsm_http_request_duration_seconds_bucket{code=\"2xx\",map=\"hall\",method=\"POST\","
                      "route=\"/v1/maps/{map}/frames\",le=\"0.005\"} 1"),
            std::string::npos);
  EXPECT_EQ(text.find("nosuchmap"), std::string::npos);  // a 404 never names a map

  auto s = Open(FreshDir("exchange_metrics"));
  CreateMap(*s, "hall");
  ImportOk(*s, "hall", Survey(2));
  HttpResponse r = s->HandleSync(Req("GET", "/metrics"));
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type.rfind("text/plain", 0), 0u);
  EXPECT_NE(r.body.find("oltsm_map_nodes{map=\"hall\"} 6"), std::string::npos) << r.body;
  EXPECT_NE(r.body.find("oltsm_map_revision{map=\"hall\"} 1"), std::string::npos);
  // The localize threads' nice value, as they run (−10 or, unprivileged, 0).
  const bool raised = r.body.find("oltsm_localize_thread_nice -10") != std::string::npos;
  EXPECT_TRUE(raised || r.body.find("oltsm_localize_thread_nice 0") != std::string::npos) << r.body;
  bool may_raise = false;  // whether this process may take nice −10: a thread of its own tries
  std::thread probe([&] { may_raise = setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), -10) == 0; });
  probe.join();
  EXPECT_EQ(raised, may_raise);
}

// /openapi.json is the embedded document and names every route of the table.
TEST(ExchangeTest, OpenApiDocumentCoversTheRouteTable) {
  const std::string dir = FreshDir("exchange_openapi");
  auto s = Open(dir);
  HttpResponse r = s->HandleSync(Req("GET", "/openapi.json"));
  ASSERT_EQ(r.status, 200);
  const json doc = Json(r);
  EXPECT_EQ(doc["openapi"].get<std::string>().rfind("3.", 0), 0u);
  auto catalog = storage::Catalog::Open(dir + "/app");
  ASSERT_TRUE(catalog.ok());
  App app(ServiceOptions{}, std::move(*catalog), Authenticator::AllowAll());
  Router router;
  AddRoutes(router, app);
  ASSERT_GE(router.routes().size(), 20u);
  for (const Route& route : router.routes()) {
    std::string method = route.method;
    for (char& c : method) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    EXPECT_TRUE(doc["paths"].contains(route.pattern) && doc["paths"][route.pattern].contains(method))
        << route.method << " " << route.pattern;
  }
}

}  // namespace
}  // namespace oltsm::api
