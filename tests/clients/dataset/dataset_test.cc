#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <set>
#include <string>

#include "clients/dataset/dataset_io.h"
#include "clients/dataset/generator.h"
#include "clients/dataset/random.h"
#include "clients/dataset/sensor_model.h"
#include "clients/dataset/stats.h"
#include "clients/dataset/wire_json.h"
#include "core/frames.h"
#include "core/map_settings.h"

namespace oltsm::dataset {
namespace {

using nlohmann::json;

double N(const json& j) { return j.get<double>(); }
constexpr double kDeg = std::numbers::pi / 180.0;

std::string TmpDir(const std::string& name) {
  const std::string dir = std::string(OLTSM_TEST_TMP) + "/" + name;
  std::filesystem::remove_all(dir);
  return dir;
}

std::vector<json> ReadJsonLines(const std::string& path) {
  std::vector<json> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) out.push_back(json::parse(line));
  return out;
}

// Generated once per process: the full hallway (all five sessions). CTest
// runs each test in its own process, in parallel: one directory per process.
const std::string& HallwayDir() {
  static const std::string dir = [] {
    const std::string d = TmpDir("hallway_full_" + std::to_string(::getpid()));
    GenerateOptions o;
    o.world = "hallway";
    o.seed = 11;
    o.out_dir = d;
    EXPECT_TRUE(GenerateDataset(o).ok());
    return d;
  }();
  return dir;
}

const DatasetStats& HallwayStats() {
  static const DatasetStats stats = [] {
    core::Result<DatasetStats> s = ComputeStats(HallwayDir());
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    return s.ok() ? *s : DatasetStats{};
  }();
  return stats;
}

const SessionStats& Session(const std::string& name) {
  for (const SessionStats& s : HallwayStats().sessions) {
    if (s.name == name) return s;
  }
  static const SessionStats kNone;
  ADD_FAILURE() << "no session " << name;
  return kNone;
}

// Uniform() is the engine's top 53 bits: the same numbers as a raw std::mt19937_64.
TEST(RandomTest, UniformIsTheEnginesTop53Bits) {
  Rng rng(12345);
  std::mt19937_64 engine(12345);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(rng.Uniform(), static_cast<double>(engine() >> 11) * 0x1.0p-53);
}

// Our distributions have the moments they claim.
TEST(RandomTest, DistributionsHaveTheirMoments) {
  Rng rng(7);
  const int n = 200000;
  double s = 0, s2 = 0, ps = 0, b = 0;
  for (int i = 0; i < n; ++i) {
    const double x = rng.Normal(1.0, 2.0);
    s += x;
    s2 += x * x;
    ps += rng.Poisson(3.5);
    b += rng.Bernoulli(0.3) ? 1 : 0;
  }
  const double mean = s / n, var = s2 / n - mean * mean;
  EXPECT_NEAR(mean, 1.0, 0.02);
  EXPECT_NEAR(std::sqrt(var), 2.0, 0.02);
  EXPECT_NEAR(ps / n, 3.5, 0.02);
  EXPECT_NEAR(b / n, 0.3, 0.005);
}

// Fixed-precision text never shows a negative zero and ignores the locale.
TEST(WireJsonTest, FixedWritesNoNegativeZero) {
  EXPECT_EQ(Fixed(-0.00001, 4), "0.0000");
  EXPECT_EQ(Fixed(-1.23456, 4), "-1.2346");
  EXPECT_EQ(Scientific(-0.0, 3), "0.000e+00");
}

// An encoded frame parses as JSON and carries the wire fields of DESIGN §6.
TEST(WireJsonTest, EncodedFrameHasTheWireShape) {
  core::Frame f;
  f.robot_id = "r1";
  f.boot_id = "b";
  f.seq = 17;
  f.stamp = core::Stamp{12, 500000000};
  f.attitude.compass_heading_deg = 93.5;
  f.extrinsics = GeneratorExtrinsics();
  core::Detection d;
  d.class_name = "door";
  d.score = 0.91;
  d.centre = {0.5, -0.2, 4.0};
  d.covariance = Eigen::Matrix3d::Identity() * 0.01;
  d.colour = "red";
  d.size = Eigen::Vector3d(0.9, 0.05, 2.0);
  f.detections.push_back(d);
  const json j = json::parse(EncodeFrame(f));
  EXPECT_EQ(j["robot_id"], "r1");
  EXPECT_EQ(j["seq"], 17);
  EXPECT_EQ(j["stamp"]["nanosec"], 500000000);
  EXPECT_DOUBLE_EQ(j["compass_heading_deg"].get<double>(), 93.5);
  EXPECT_EQ(j["extrinsics"]["child_frame_id"], "camera");
  EXPECT_FALSE(j.contains("odometry"));
  const json& det = j["detections"]["detections"][0];
  EXPECT_EQ(det["results"][0]["hypothesis"]["class_id"], "door");
  EXPECT_EQ(det["results"][0]["pose"]["covariance"].size(), 36u);
  EXPECT_DOUBLE_EQ(det["bbox"]["center"]["position"]["z"].get<double>(), 4.0);
  EXPECT_EQ(det["colour"], "red");
}

// A small generated dataset has the checked-in checksum (portable bytes).
TEST(GeneratorTest, SmallDatasetHasTheCheckedInChecksum) {
  GenerateOptions o;
  o.world = "hallway";
  o.seed = 7;
  o.out_dir = TmpDir("checksum");
  o.sessions = {"LH0", "LH3"};
  o.max_duration_s = 10.0;
  ASSERT_TRUE(GenerateDataset(o).ok());
  core::Result<std::uint64_t> sum = DatasetChecksum(o.out_dir);
  ASSERT_TRUE(sum.ok());
  // Changes only with a deliberate change of the generator or its
  // parameters (docs/DATASETS.md "Determinism").
  EXPECT_EQ(*sum, 0x71fec3a656eb565eULL) << std::hex << *sum;
}

// The hospital's parameters were committed before methods were compared:
// its bytes are pinned too (the campus change must not touch them).
TEST(GeneratorTest, HospitalHasTheCheckedInChecksum) {
  GenerateOptions o;
  o.world = "hospital";
  o.seed = 7;
  o.out_dir = TmpDir("checksum_hospital");
  o.sessions = {"H0"};
  o.max_duration_s = 5.0;
  ASSERT_TRUE(GenerateDataset(o).ok());
  core::Result<std::uint64_t> sum = DatasetChecksum(o.out_dir);
  ASSERT_TRUE(sum.ok());
  EXPECT_EQ(*sum, 0x854eef6f043f538eULL) << std::hex << *sum;
}

// The campus (9 buildings × 10 floors) has its checked-in checksum: world.json
// holds every object and wall, so any change of the campus plan shows here.
TEST(GeneratorTest, CampusHasTheCheckedInChecksum) {
  GenerateOptions o;
  o.world = "campus";
  o.seed = 7;
  o.out_dir = TmpDir("checksum_campus");
  o.sessions = {"C0"};
  o.max_duration_s = 5.0;
  ASSERT_TRUE(GenerateDataset(o).ok());
  core::Result<std::uint64_t> sum = DatasetChecksum(o.out_dir);
  ASSERT_TRUE(sum.ok());
  EXPECT_EQ(*sum, 0x6313fee7c35ab076ULL) << std::hex << *sum;
}

// --rate-hz samples the same world and route at another rate: world.json
// differs only in the sessions' rate, stamps are 1/rate apart, and the robot covers the same
// ground in the same session time (≈ 6× the frames at 30 Hz as at 5).
TEST(GeneratorTest, RateOverrideSamplesTheSameRouteMoreOften) {
  auto generate = [](double rate_hz, const std::string& dir) {
    GenerateOptions o;
    o.world = "campus";
    o.seed = 7;
    o.out_dir = TmpDir(dir);
    o.sessions = {"C2"};
    o.max_duration_s = 4.0;
    o.rate_hz = rate_hz;
    EXPECT_TRUE(GenerateDataset(o).ok());
    return o.out_dir;
  };
  const std::string table = generate(0.0, "rate_table");
  const std::string fast = generate(30.0, "rate_30");
  auto world = [](const std::string& dir) {
    std::ifstream in(dir + "/world.json");
    return json::parse(in);
  };
  json a = world(table), b = world(fast);
  ASSERT_EQ(a["sessions"].size(), 1u);
  EXPECT_EQ(N(a["sessions"][0]["rate_hz"]), 5.0);
  EXPECT_EQ(N(b["sessions"][0]["rate_hz"]), 30.0);
  a.erase("sessions");
  b.erase("sessions");
  EXPECT_TRUE(a == b);  // the same objects, walls and frame
  const std::vector<json> slow_frames = ReadJsonLines(table + "/C2.frames.jsonl");
  const std::vector<json> fast_frames = ReadJsonLines(fast + "/C2.frames.jsonl");
  ASSERT_EQ(slow_frames.size(), 21u);  // the campus table's 5 Hz over 4 s
  ASSERT_EQ(fast_frames.size(), 121u);
  auto stamp = [](const json& f) { return N(f["stamp"]["sec"]) + 1e-9 * N(f["stamp"]["nanosec"]); };
  for (std::size_t k = 1; k < fast_frames.size(); ++k)
    EXPECT_NEAR(stamp(fast_frames[k]) - stamp(fast_frames[k - 1]), 1.0 / 30.0, 1e-6);
  EXPECT_NEAR(stamp(fast_frames.back()) - stamp(fast_frames.front()),
              stamp(slow_frames.back()) - stamp(slow_frames.front()), 1e-6);
  GenerateOptions bad;
  bad.world = "campus";
  bad.seed = 7;
  bad.out_dir = TmpDir("rate_bad");
  bad.rate_hz = 5000.0;
  EXPECT_FALSE(GenerateDataset(bad).ok());
}

// The campus base route walks the corridor ring of every floor of every
// building (what makes its map reach 10k nodes), riding the lift between.
TEST(WorldTest, CampusRouteWalksEveryFloorOfEveryBuilding) {
  core::Result<World> world = BuildWorld("campus", 1);
  ASSERT_TRUE(world.ok());
  const int buildings = static_cast<int>(std::lround(world->bounds_hi.x() / 80.0));
  EXPECT_GE(buildings * world->levels, 80);  // several buildings and floors
  std::set<std::pair<int, int>> rings;       // (building, level) with the far corridor corner visited
  for (const Waypoint& w : world->route) {
    const double local_x = w.p.x() - 80.0 * std::floor(w.p.x() / 80.0);
    if (w.lane && std::abs(local_x - 1.8) < 1e-9 && std::abs(w.p.y() - 7.8) < 1e-9) {
      rings.insert({static_cast<int>(std::floor(w.p.x() / 80.0)), w.level});
    }
  }
  EXPECT_EQ(static_cast<int>(rings.size()), buildings * world->levels);
  std::size_t static_objects = 0;
  for (const WorldObject& o : world->objects) static_objects += o.dynamic ? 0 : 1;
  EXPECT_GT(static_objects, 10000u);  // room for a 10k-node map (the route sees about 60 % of them)
}

// "Seen ≥ m" counts a static object only once the mapper could promote it:
// ≥ promote_frames frames with score ≥ min_score spanning ≥ promote_span_s.
TEST(StatsTest, SeenAtLeastMCountsPromotableObjectsOnly) {
  const core::MappingThresholds mapper;
  const std::string dir = TmpDir("stats_promotable");
  std::filesystem::create_directories(dir);
  {
    std::ofstream w(dir + "/world.json");
    w << R"({"world":"tiny","sessions":[{"name":"S"}],"objects":[)"
         R"({"id":1,"class":"door","dynamic":false},{"id":2,"class":"door","dynamic":false},)"
         R"({"id":3,"class":"sign","dynamic":false},{"id":4,"class":"person","dynamic":true}]})";
  }
  // Object 1: m frames at a good score; 2: m frames, one below min_score;
  // 3: m − 1 frames; 4: a pedestrian in every frame.
  std::ofstream f(dir + "/S.frames.jsonl"), t(dir + "/S.truth.jsonl");
  const double good = mapper.min_score + 0.2, bad = mapper.min_score - 0.2;
  for (int k = 0; k < mapper.promote_frames; ++k) {
    std::vector<std::pair<int, double>> dets = {{1, good}, {2, k == 1 ? bad : good}, {4, good}};
    if (k > 0) dets.push_back({3, good});
    std::string fd, td;
    for (const auto& [id, score] : dets) {
      const char* cls = id == 3 ? "sign" : (id == 4 ? "person" : "door");
      fd += fmt::format(R"({}{{"results":[{{"hypothesis":{{"class_id":"{}","score":{}}}}}]}})", fd.empty() ? "" : ",",
                        cls, score);
      td += fmt::format(R"({}{{"object_id":{},"class":"{}"}})", td.empty() ? "" : ",", id, cls);
    }
    const double time = k * mapper.promote_span_s;  // the m frames span (m − 1) × the minimum span
    f << fmt::format(R"({{"seq":{},"detections":{{"detections":[{}]}}}})", k + 1, fd) << '\n';
    t << fmt::format(R"({{"seq":{},"stamp":{{"sec":0,"nanosec":0}},"t":{},"pose":{{"x":0,"y":0}},"detections":[{}]}})",
                     k + 1, time, td)
      << '\n';
  }
  f.close();
  t.close();
  core::Result<DatasetStats> stats = ComputeStats(dir);
  ASSERT_TRUE(stats.ok()) << stats.status().ToString();
  ASSERT_EQ(stats->sessions.size(), 1u);
  EXPECT_EQ(stats->sessions[0].landmarks_observed, 3);
  EXPECT_EQ(stats->sessions[0].landmarks_promotable, 1);
}

// The same seed writes the same bytes; another seed does not.
TEST(GeneratorTest, SameSeedSameBytes) {
  auto run = [](std::uint64_t seed, const std::string& name) {
    GenerateOptions o;
    o.world = "hospital";
    o.seed = seed;
    o.out_dir = TmpDir(name);
    o.sessions = {"H2"};
    o.max_duration_s = 5.0;
    EXPECT_TRUE(GenerateDataset(o).ok());
    return DatasetChecksum(o.out_dir).value_or(0);
  };
  EXPECT_EQ(run(3, "seed3a"), run(3, "seed3b"));
  EXPECT_NE(run(3, "seed3c"), run(4, "seed4"));
}

// Unknown worlds and sessions are refused, naming the option.
TEST(GeneratorTest, RejectsUnknownWorldAndSession) {
  GenerateOptions o;
  o.out_dir = TmpDir("bad");
  o.world = "moon";
  EXPECT_EQ(GenerateDataset(o).field(), "--world");
  o.world = "hallway";
  o.sessions = {"H9"};
  EXPECT_EQ(GenerateDataset(o).field(), "--sessions");
}

// Every true detection's object is inside the field of view and range at
// the frame's pose, its centre maps back (through the server's frames) to
// the object within the noise, and false detections are null.
TEST(GeneratorTest, GroundTruthIsConsistent) {
  const std::string dir = HallwayDir();
  std::ifstream wf(dir + "/world.json");
  const json world = json::parse(wf);
  std::map<long, json> objects;
  for (const json& o : world["objects"]) objects[o["id"].get<long>()] = o;
  for (const std::string session : {"LH0", "LH4"}) {
    const std::vector<json> frames = ReadJsonLines(dir + "/" + session + ".frames.jsonl");
    const std::vector<json> truth = ReadJsonLines(dir + "/" + session + ".truth.jsonl");
    ASSERT_EQ(frames.size(), truth.size());
    long checked = 0, nulls = 0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const json& f = frames[k];
      const json& t = truth[k];
      ASSERT_EQ(f["seq"], t["seq"]);
      const json& tr = f["extrinsics"]["transform"];
      core::Extrinsics ex;
      ex.body_T_cam.linear() = Eigen::Quaterniond(N(tr["rotation"]["w"]), N(tr["rotation"]["x"]), N(tr["rotation"]["y"]), N(tr["rotation"]["z"])).normalized().toRotationMatrix();
      ex.body_T_cam.translation() = Eigen::Vector3d(N(tr["translation"]["x"]), N(tr["translation"]["y"]), N(tr["translation"]["z"]));
      core::Attitude att;
      att.compass_heading_deg = t["pose"]["heading_deg"].get<double>();
      const Eigen::Matrix3d R = core::HeadingRotationFromBody(att);
      const Eigen::Vector3d body(t["pose"]["x"], t["pose"]["y"], t["pose"]["z"]);
      const json& dets = f["detections"]["detections"];
      ASSERT_EQ(dets.size(), t["detections"].size());
      for (std::size_t i = 0; i < dets.size(); ++i) {
        const json& td = t["detections"][i];
        if (td["object_id"].is_null()) {
          EXPECT_TRUE(td["class"].is_null());
          ++nulls;
          continue;
        }
        const json& o = objects.at(td["object_id"].get<long>());
        const auto& sess = o["sessions"];
        EXPECT_NE(std::find(sess.begin(), sess.end(), session), sess.end());
        Eigen::Vector3d world_p(o["position"]["x"], o["position"]["y"], o["position"]["z"]);
        if (o["dynamic"].get<bool>()) {
          WorldObject p;
          p.walk_a = Eigen::Vector2d(N(o["walk"]["a"]["x"]), N(o["walk"]["a"]["y"]));
          p.walk_b = Eigen::Vector2d(N(o["walk"]["b"]["x"]), N(o["walk"]["b"]["y"]));
          p.speed_mps = N(o["walk"]["speed_mps"]);
          p.phase_s = N(o["walk"]["phase_s"]);
          world_p.head<2>() = PedestrianPosition(p, t["t"].get<double>());
        }
        const Eigen::Vector3d cam = ex.body_T_cam.inverse() * (R.transpose() * (world_p - body));
        const double range = cam.norm();
        EXPECT_GE(range, sensor::kMinRangeM - 1e-3);
        EXPECT_LE(range, sensor::kMaxRangeM + 1e-3);
        EXPECT_GT(cam.z(), 0.0);
        EXPECT_LE(std::abs(std::atan2(cam.x(), cam.z())), 0.5 * sensor::kHfovDeg * kDeg + 1e-3);
        EXPECT_LE(std::abs(std::atan2(cam.y(), cam.z())), 0.5 * sensor::kVfovDeg * kDeg + 1e-3);
        // The server's path with the true heading lands on the object.
        const json& c = dets[i]["bbox"]["center"]["position"];
        const Eigen::Vector3d back =
            body + core::HeadingPointFromCamera(R, ex, Eigen::Vector3d(N(c["x"]), N(c["y"]), N(c["z"])));
        const double bound = 6.0 * (sensor::DepthSigma(cam.z()) * sensor::kOccludedNoiseScale *
                                        (range / cam.z()) +
                                    sensor::LateralSigma(range) * sensor::kOccludedNoiseScale) + 0.01;
        EXPECT_LT((back - world_p).norm(), bound) << session << " seq " << t["seq"] << " det " << i;
        ++checked;
      }
    }
    EXPECT_GT(checked, 1000);
    EXPECT_GT(nulls, 50);
  }
}

// LH3's recall beyond 8 m is 30 % below LH0's; within 8 m it is unchanged.
TEST(SessionTest, IlluminationLowersFarRecall) {
  const SessionStats& base = Session("LH0");
  const SessionStats& dark = Session("LH3");
  ASSERT_GT(base.recall_far(), 0.0);
  EXPECT_NEAR(dark.recall_far() / base.recall_far(), 0.70, 0.05);
  EXPECT_NEAR(dark.recall_near() / base.recall_near(), 1.00, 0.05);
  EXPECT_NEAR(dark.mean_score_true - base.mean_score_true, -0.15, 0.02);
  EXPECT_GT(dark.confused, 0);
  EXPECT_EQ(base.confused, 0);
}

// LH1 travels the route the other way, 1.5 m from the base lane, without odometry.
TEST(SessionTest, ViewpointSessionIsReversedAndOffset) {
  EXPECT_GT(Session("LH0").net_dx_m, 60.0);
  EXPECT_LT(Session("LH1").net_dx_m, -60.0);
  EXPECT_EQ(Session("LH1").frames_with_odometry, 0);
  EXPECT_EQ(Session("LH0").frames_with_odometry, Session("LH0").frames);
  const std::vector<json> t0 = ReadJsonLines(HallwayDir() + "/LH0.truth.jsonl");
  const std::vector<json> t1 = ReadJsonLines(HallwayDir() + "/LH1.truth.jsonl");
  const double y0 = N(t0[t0.size() / 2]["pose"]["y"]), y1 = N(t1[t1.size() / 2]["pose"]["y"]);
  EXPECT_NEAR(std::abs(y1 - y0), 1.5, 1e-3);
}

// LH2: recall −5 %, score −0.05, more pedestrians than the base.
TEST(SessionTest, TimeOfDayLowersRecallAndScore) {
  const SessionStats& base = Session("LH0");
  const SessionStats& s = Session("LH2");
  const double r0 = double(base.detected_near + base.detected_far) / (base.visible_near + base.visible_far);
  const double r2 = double(s.detected_near + s.detected_far) / (s.visible_near + s.visible_far);
  EXPECT_NEAR(r2 / r0, 0.95, 0.03);
  EXPECT_NEAR(s.mean_score_true - base.mean_score_true, -0.05, 0.015);
  EXPECT_GT(s.true_person, base.true_person);
}

// LH4: crowds (many person detections) and about 20 % of true detections occluded.
TEST(SessionTest, PedestrianSessionIsCrowdedAndOccluded) {
  const SessionStats& base = Session("LH0");
  const SessionStats& s = Session("LH4");
  EXPECT_GT(s.true_person, 5 * base.true_person);
  EXPECT_EQ(base.occluded, 0);
  // Occluded detections are detected with recall × 0.66, so their share
  // among detections is 0.2·0.66 / (0.8 + 0.2·0.66) ≈ 0.14.
  const double share = double(s.occluded) / double(s.true_landmark + s.true_person);
  EXPECT_NEAR(share, 0.2 * 0.66 / (0.8 + 0.2 * 0.66), 0.03);
}

// Every later session has long-term changes: some base objects are absent
// and moved copies exist; the base session has all base objects.
TEST(SessionTest, LongTermChangesInEveryLaterSession) {
  std::ifstream wf(HallwayDir() + "/world.json");
  const json world = json::parse(wf);
  std::map<std::string, int> present, moved;
  int base_objects = 0;
  for (const json& o : world["objects"]) {
    if (o["dynamic"].get<bool>()) continue;
    for (const json& s : o["sessions"]) {
      present[s.get<std::string>()]++;
      if (o.contains("moved_from")) moved[s.get<std::string>()]++;
    }
    if (!o.contains("moved_from")) ++base_objects;
  }
  EXPECT_EQ(moved["LH0"], 0);
  int changed_sessions = 0;
  for (const std::string s : {"LH1", "LH2", "LH3", "LH4"}) {
    if (moved[s] > 0 || present[s] != present["LH0"]) ++changed_sessions;
  }
  EXPECT_EQ(changed_sessions, 4);
}

}  // namespace
}  // namespace oltsm::dataset
