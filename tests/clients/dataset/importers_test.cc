#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "clients/dataset/dataset_io.h"
#include "clients/dataset/importers.h"
#include "clients/dataset/kitti_fit.h"
#include "clients/dataset/sensor_model.h"
#include "core/frames.h"

namespace oltsm::dataset {
namespace {

using nlohmann::json;

double N(const json& j) { return j.get<double>(); }

std::string Data(const std::string& sub) { return std::string(OLTSM_SHARED_DATA) + "/" + sub; }

#define SKIP_WITHOUT(path)                                                         \
  if (!PathExists(path)) GTEST_SKIP() << "no " << (path) << " (../shared/data absent)"

std::vector<json> ReadJsonLines(const std::string& path) {
  std::vector<json> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) out.push_back(json::parse(line));
  return out;
}

// The generator's detector constants are the KITTI fit's numbers.
TEST(KittiFitTest, GeneratorConstantsMatchTheFit) {
  SKIP_WITHOUT(Data("kitti_tracking_labels/label_02"));
  core::Result<KittiFit> fit = FitKittiTracking(Data("kitti_tracking_labels"));
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_EQ(fit->sequences.size(), 11u);
  EXPECT_NEAR(fit->recall_max, sensor::kKittiRecallMax, 5e-4);
  EXPECT_NEAR(fit->r50_m, sensor::kKittiR50M, 1e-9);
  EXPECT_NEAR(fit->width_m, sensor::kKittiWidthM, 1e-9);
  EXPECT_NEAR(fit->occlusion_recall[0], sensor::kKittiRecallOccluded0, 5e-4);
  EXPECT_NEAR(fit->occlusion_recall[2], sensor::kKittiRecallOccluded2, 5e-4);
  EXPECT_NEAR(fit->truncation_recall[0], sensor::kKittiRecallTruncated0, 5e-4);
  EXPECT_NEAR(fit->truncation_recall[1], sensor::kKittiRecallTruncated1, 5e-4);
  EXPECT_NEAR(fit->fp_per_tp, sensor::kKittiFpPerTp, 5e-4);
  EXPECT_NEAR(fit->lateral_a_m, sensor::kKittiLateralAM, 5e-5);
  EXPECT_NEAR(fit->lateral_b, sensor::kKittiLateralB, 5e-6);
  // Recall falls with range and with occlusion.
  EXPECT_GT(fit->bins[0].recall, fit->bins[7].recall);
  EXPECT_GT(fit->occlusion_recall[0], fit->occlusion_recall[2]);
}

// Lifting by h/2: a label row's centre is its location minus half its height in y.
TEST(KittiFitTest, ImportWritesTheFitFiles) {
  SKIP_WITHOUT(Data("kitti_tracking_labels/label_02"));
  const std::string out = std::string(OLTSM_TEST_TMP) + "/kitti";
  ASSERT_TRUE(ImportKittiTracking(Data("kitti_tracking_labels"), out).ok());
  std::ifstream in(out + "/kitti_fit.json");
  const json j = json::parse(in);
  EXPECT_EQ(j["range_bins"].size(), 8u);
  EXPECT_TRUE(PathExists(out + "/kitti_fit.svg"));
}

// TUM: map = keyframes 0–98, query = 99–197; a few detections checked
// against the source: object ids, and the centre lands on the mocap object.
TEST(TumImportTest, RowsMatchTheSource) {
  SKIP_WITHOUT(Data("tum_fr2_desk_goreloc/keyframe_object_graphs.csv"));
  const std::string out = std::string(OLTSM_TEST_TMP) + "/tum";
  ASSERT_TRUE(ImportTumFr2Desk(Data("tum_fr2_desk_goreloc"), out, 1).ok());
  const std::vector<json> mf = ReadJsonLines(out + "/map.frames.jsonl");
  const std::vector<json> mt = ReadJsonLines(out + "/map.truth.jsonl");
  const std::vector<json> qf = ReadJsonLines(out + "/query.frames.jsonl");
  ASSERT_EQ(mf.size(), 99u);
  ASSERT_EQ(qf.size(), 99u);
  EXPECT_EQ(mf.front()["seq"], 1);
  EXPECT_EQ(qf.front()["seq"], 100);
  // Source rows of keyframe 5: associated object ids, in order.
  core::Result<std::vector<std::string>> rows = ReadLines(Data("tum_fr2_desk_goreloc/keyframe_object_graphs.csv"));
  ASSERT_TRUE(rows.ok());
  std::vector<long long> ids;
  for (std::size_t i = 1; i < rows->size(); ++i) {
    const auto f = SplitFields((*rows)[i], ',');
    long long kf = 0, oid = 0;
    if (f.size() > 3 && ParseInt(f[0], &kf) && ParseInt(f[3], &oid) && kf == 5 && oid != 4294967295LL) ids.push_back(oid);
  }
  const json& t5 = mt[5];
  ASSERT_EQ(t5["detections"].size(), ids.size());
  std::ifstream wf(out + "/world.json");
  const json world = json::parse(wf);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    EXPECT_EQ(t5["detections"][i]["object_id"].get<long long>(), ids[i] + 1);
    const json& o = world["objects"][static_cast<std::size_t>(ids[i])];
    ASSERT_EQ(o["id"].get<long long>(), ids[i] + 1);
    // Back to the mocap frame through the server's frames (orientation roll/pitch, true heading).
    const json& f = mf[5];
    const json& q = f["orientation"];
    core::Attitude att;
    att.enu_q_body = Eigen::Quaterniond(N(q["w"]), N(q["x"]), N(q["y"]), N(q["z"]));
    att.compass_heading_deg = t5["pose"]["heading_deg"].get<double>();
    core::Extrinsics ex;
    const json& r = f["extrinsics"]["transform"]["rotation"];
    ex.body_T_cam.linear() = Eigen::Quaterniond(N(r["w"]), N(r["x"]), N(r["y"]), N(r["z"])).toRotationMatrix();
    const json& c = f["detections"]["detections"][i]["bbox"]["center"]["position"];
    const Eigen::Vector3d world_p =
        Eigen::Vector3d(N(t5["pose"]["x"]), N(t5["pose"]["y"]), N(t5["pose"]["z"])) +
        core::HeadingPointFromCamera(core::HeadingRotationFromBody(att), ex, Eigen::Vector3d(N(c["x"]), N(c["y"]), N(c["z"])));
    const Eigen::Vector3d truth(o["position"]["x"], o["position"]["y"], o["position"]["z"]);
    EXPECT_LT((world_p - truth).norm(), 0.25) << "object " << ids[i];
  }
}

// AV2: first two thirds map, last third query; one sweep's cuboids of
// static landmark classes appear with the source's centres and mapped classes.
TEST(Av2ImportTest, RowsMatchTheSource) {
  const std::string log = "adcf7d18-0510-35b0-a2fa-b4cea13a6d76";
  SKIP_WITHOUT(Data("av2_sensor_logs/" + log + "/annotations.csv"));
  const std::string out = std::string(OLTSM_TEST_TMP) + "/av2";
  ASSERT_TRUE(ImportAv2(Data("av2_sensor_logs"), out, 1).ok());
  const std::vector<json> mf = ReadJsonLines(out + "/adcf7d18_map.frames.jsonl");
  const std::vector<json> qf = ReadJsonLines(out + "/adcf7d18_query.frames.jsonl");
  EXPECT_EQ(mf.size(), 104u);  // 156 sweeps: 104 + 52
  EXPECT_EQ(qf.size(), 52u);
  core::Result<std::vector<std::string>> rows = ReadLines(Data("av2_sensor_logs/" + log + "/annotations.csv"));
  ASSERT_TRUE(rows.ok());
  // Sweep 80 of the map part: its stamp names its rows in annotations.csv.
  const json& frame = mf[80];
  const std::string sweep_ts = std::to_string(frame["stamp"]["sec"].get<long long>() * 1000000000LL +
                                              frame["stamp"]["nanosec"].get<long long>());
  int bollards = 0, found = 0;
  const json& dets = frame["detections"]["detections"];
  EXPECT_EQ(frame["detections"]["header"]["frame_id"], "egovehicle");
  for (std::size_t i = 1; i < rows->size(); ++i) {
    const auto f = SplitFields((*rows)[i], ',');
    if (std::string(f[0]) != sweep_ts || f[2] != "BOLLARD") continue;
    double x, y, z;
    ASSERT_TRUE(ParseDouble(f[10], &x) && ParseDouble(f[11], &y) && ParseDouble(f[12], &z));
    if (std::sqrt(x * x + y * y + z * z) > 40.0) continue;
    ++bollards;
    for (const json& d : dets) {
      const json& c = d["bbox"]["center"]["position"];
      if (std::abs(c["x"].get<double>() - x) < 1e-4 && std::abs(c["y"].get<double>() - y) < 1e-4) {
        EXPECT_EQ(d["results"][0]["hypothesis"]["class_id"], "pillar");
        ++found;
      }
    }
  }
  EXPECT_GT(bollards, 0);
  EXPECT_LE(found, bollards);
  EXPECT_GE(found, bollards - 2);  // a bollard track with max deviation ≥ 0.3 m is not a landmark
  // Vehicles are not landmarks unless asked for (--parked-vehicles).
  std::ifstream wf(out + "/world.json");
  const json world = json::parse(wf);
  for (const json& o : world["objects"]) EXPECT_NE(o["class"], "vehicle");
}

// The parked rule: a vehicle category, ≥ kAv2ParkedMinSweeps sweeps, every
// centre within kAv2ParkedMaxDeviationM of the mean.
TEST(Av2ImportTest, ParkedRuleNeedsAVehicleThatStaysPut) {
  std::vector<Eigen::Vector3d> still;
  for (int k = 0; k < kAv2ParkedMinSweeps; ++k) still.emplace_back(100.0 + 0.01 * (k % 3), 50.0, 2.0);
  EXPECT_TRUE(IsParkedAv2Vehicle("REGULAR_VEHICLE", still));
  EXPECT_TRUE(IsParkedAv2Vehicle("BUS", still));
  EXPECT_FALSE(IsParkedAv2Vehicle("BICYCLE", still));
  EXPECT_FALSE(IsParkedAv2Vehicle("BOLLARD", still));
  std::vector<Eigen::Vector3d> short_track(still.begin(), still.begin() + kAv2ParkedMinSweeps - 1);
  EXPECT_FALSE(IsParkedAv2Vehicle("REGULAR_VEHICLE", short_track));
  std::vector<Eigen::Vector3d> creeping = still;
  creeping.back().x() += 2.5 * kAv2ParkedMaxDeviationM;  // one sweep far off the mean
  EXPECT_FALSE(IsParkedAv2Vehicle("REGULAR_VEHICLE", creeping));
}

// --parked-vehicles: the "vehicle" landmarks are exactly the source's vehicle
// tracks whose max deviation (tracks_city_frame.csv, the maintainers' own
// computation) is below the threshold, at their mean city position; in a
// sweep, exactly the parked cuboids within range appear, with their centres.
TEST(Av2ImportTest, ParkedVehiclesMatchTheSourceRows) {
  const std::string log = "adcf7d18-0510-35b0-a2fa-b4cea13a6d76";
  SKIP_WITHOUT(Data("av2_sensor_logs/" + log + "/annotations.csv"));
  const std::string out = std::string(OLTSM_TEST_TMP) + "/av2_parked";
  ASSERT_TRUE(ImportAv2(Data("av2_sensor_logs"), out, 1, /*parked_vehicles=*/true).ok());
  std::ifstream wf(out + "/world.json");
  const json world = json::parse(wf);
  std::map<std::string, json> vehicles;  // source_id → object
  for (const json& o : world["objects"]) {
    if (o["class"] == "vehicle") vehicles[o["source_id"].get<std::string>()] = o;
  }
  const std::set<std::string> vehicle_categories = {"REGULAR_VEHICLE", "LARGE_VEHICLE", "BOX_TRUCK",
                                                    "TRUCK",           "TRUCK_CAB",     "VEHICULAR_TRAILER",
                                                    "BUS",             "SCHOOL_BUS",    "ARTICULATED_BUS"};
  std::set<std::string> expected;
  int vehicle_tracks = 0;
  for (const std::string& l : {log, std::string("7fab2350-7eaf-3b7e-a39d-6937a4c1bede")}) {
    core::Result<std::vector<std::string>> rows = ReadLines(Data("av2_sensor_logs/" + l + "/tracks_city_frame.csv"));
    ASSERT_TRUE(rows.ok());
    for (std::size_t i = 1; i < rows->size(); ++i) {
      const auto f = SplitFields((*rows)[i], ',');
      if (f.size() < 11 || !vehicle_categories.count(std::string(f[1]))) continue;
      ++vehicle_tracks;
      long long n = 0;
      double dev = 0, x = 0, y = 0;
      ASSERT_TRUE(ParseInt(f[2], &n) && ParseDouble(f[6], &dev) && ParseDouble(f[3], &x) && ParseDouble(f[4], &y));
      if (n < kAv2ParkedMinSweeps || dev >= kAv2ParkedMaxDeviationM) {
        EXPECT_FALSE(vehicles.count(std::string(f[0]))) << f[0] << " max_dev " << dev;
        continue;
      }
      expected.insert(std::string(f[0]));
      ASSERT_TRUE(vehicles.count(std::string(f[0]))) << f[0] << " max_dev " << dev;
      const json& o = vehicles[std::string(f[0])];
      EXPECT_EQ(o["source_class"], std::string(f[1]));
      EXPECT_NEAR(N(o["position"]["x"]), x, 2e-3);  // the file rounds to 1 mm
      EXPECT_NEAR(N(o["position"]["y"]), y, 2e-3);
    }
  }
  EXPECT_EQ(vehicles.size(), expected.size());
  EXPECT_GT(expected.size(), 10u);
  EXPECT_LT(expected.size(), static_cast<std::size_t>(vehicle_tracks));
  // Sweep 80 of adcf7d18's map part: parked cuboids ≤ 40 m appear, moving ones do not.
  const json frame = ReadJsonLines(out + "/adcf7d18_map.frames.jsonl")[80];
  const std::string sweep_ts = std::to_string(frame["stamp"]["sec"].get<long long>() * 1000000000LL +
                                              frame["stamp"]["nanosec"].get<long long>());
  core::Result<std::vector<std::string>> rows = ReadLines(Data("av2_sensor_logs/" + log + "/annotations.csv"));
  ASSERT_TRUE(rows.ok());
  int parked_rows = 0, detected = 0, vehicle_dets = 0;
  const json& dets = frame["detections"]["detections"];
  for (const json& d : dets) vehicle_dets += d["results"][0]["hypothesis"]["class_id"] == "vehicle" ? 1 : 0;
  for (std::size_t i = 1; i < rows->size(); ++i) {
    const auto f = SplitFields((*rows)[i], ',');
    if (std::string(f[0]) != sweep_ts || !expected.count(std::string(f[1]))) continue;
    double x, y, z;
    ASSERT_TRUE(ParseDouble(f[10], &x) && ParseDouble(f[11], &y) && ParseDouble(f[12], &z));
    if (std::sqrt(x * x + y * y + z * z) > 40.0) continue;
    ++parked_rows;
    for (const json& d : dets) {
      const json& c = d["bbox"]["center"]["position"];
      if (std::abs(N(c["x"]) - x) < 1e-4 && std::abs(N(c["y"]) - y) < 1e-4 && std::abs(N(c["z"]) - z) < 1e-4) {
        EXPECT_EQ(d["results"][0]["hypothesis"]["class_id"], "vehicle");
        ++detected;
      }
    }
  }
  EXPECT_GT(parked_rows, 0);
  EXPECT_EQ(detected, parked_rows);
  EXPECT_EQ(vehicle_dets, parked_rows);
}

}  // namespace
}  // namespace oltsm::dataset
