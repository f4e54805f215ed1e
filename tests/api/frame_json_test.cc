#include "api/frame_json.h"

#include <gtest/gtest.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "api/json_util.h"

// The frame path decodes the body's text with simdjson (FramesFromText,
// FrameMessageFromText); every other body, and a frame inside a localize
// body, goes through nlohmann's DOM (FramesFromBody, FrameFromJson). Both run
// the one decoder of api/frame_json.cc; these tests hold them to the same
// answers, fault for fault.

// GCC 12 warns on "literal" + std::string chains inside libstdc++ (a false
// positive of -Wrestrict, GCC bug 105329); this file builds many.
#pragma GCC diagnostic ignored "-Wrestrict"

namespace oltsm::api {
namespace {

using nlohmann::json;

core::MapSettings Settings() {
  core::MapSettings s;
  s.name = "t";
  s.landmark_classes = core::DefaultLandmarkClasses();
  s.dynamic_classes = {"person"};
  return s;
}

json Detection(const char* cls, double x, double y, double z, bool pose) {
  const json position = {{"x", x}, {"y", y}, {"z", z}};
  const json identity = {{"x", 0}, {"y", 0}, {"z", 0}, {"w", 1}};
  json hypothesis = {{"hypothesis", {{"class_id", cls}, {"score", 0.842}}}};
  if (pose) {
    json cov = json::array();
    for (int i = 0; i < 36; ++i) cov.push_back(i % 7 == 0 ? 0.04 : 0.0);
    hypothesis["pose"] = {{"pose", {{"position", position}, {"orientation", identity}}}, {"covariance", cov}};
  }
  json d = json::object();
  d["results"] = json::array({hypothesis});
  d["bbox"]["center"] = {{"position", position}, {"orientation", identity}};
  d["bbox"]["size"] = {{"x", 0.5}, {"y", 0.5}, {"z", 1.8}};
  d["colour"] = "white";
  d["id"] = "d1";
  return d;
}

// A frame with every optional part the wire shape has.
json FullFrame() {
  json f = json::parse(R"({
    "robot_id": "r1", "boot_id": "b1", "seq": 7,
    "stamp": {"sec": 1700036000, "nanosec": 5},
    "compass_heading_deg": 90.68,
    "extrinsics": {"header": {"frame_id": "base_link", "stamp": {"sec": 1, "nanosec": 0}},
                   "child_frame_id": "camera",
                   "transform": {"translation": {"x": 0.3, "y": 0.0, "z": 1.2},
                                 "rotation": {"x": -0.521334, "y": 0.521334, "z": -0.477714, "w": 0.477714}}},
    "odometry": {"pose": {"position": {"x": 1.0, "y": 2.0, "z": 0.0},
                          "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}},
    "detections": {"header": {"stamp": {"sec": 1700036000, "nanosec": 5}, "frame_id": "camera"},
                   "detections": []}})");
  f["detections"]["detections"] = {Detection("door", -1.0, 0.5, 2.0, true), Detection("person", 0.2, 0.1, 3.0, false),
                                   Detection("sign", 0.4, -0.3, 4.5, false)};
  return f;
}

// What a decode came to, in one comparable string: the fault, or the frames'
// decoded fields.
std::string Describe(const core::Result<std::vector<core::Frame>>& r) {
  if (!r.ok()) {
    return "fault " + std::to_string(static_cast<int>(r.status().code())) + " " + r.status().message() + " @" +
           r.status().field();
  }
  std::string out;
  for (const core::Frame& f : *r) {
    out += f.robot_id + "|" + f.boot_id + "|" + std::to_string(f.seq) + "|" + std::to_string(f.stamp.sec) + "." +
           std::to_string(f.stamp.nanosec) + "|" + std::to_string(static_cast<int>(f.detections_frame)) + "|";
    if (f.attitude.compass_heading_deg) out += "h" + std::to_string(*f.attitude.compass_heading_deg);
    if (f.attitude.enu_q_body) out += "q" + std::to_string(f.attitude.enu_q_body->w());
    const Eigen::Matrix4d T = f.extrinsics.body_T_cam.matrix();
    for (int i = 0; i < 16; ++i) out += " " + std::to_string(T(i));
    if (f.odom_T_body) out += " odom " + std::to_string(f.odom_T_body->translation().x());
    for (const core::Detection& d : f.detections) {
      out += " [" + d.class_name + " " + std::to_string(d.score) + " " + std::to_string(d.centre.x()) + "," +
             std::to_string(d.centre.y()) + "," + std::to_string(d.centre.z()) + " " + d.colour;
      if (d.size) out += " size " + std::to_string(d.size->z());
      if (d.covariance) out += " cov " + std::to_string((*d.covariance)(0, 0));
      out += "]";
    }
    out += "\n";
  }
  return out;
}

std::string ByDom(const std::string& text) {
  auto body = ParseJsonBody(text);
  if (!body.ok()) return Describe(body.status());
  return Describe(FramesFromBody(*body, Settings()));
}

std::string ByText(const std::string& text, bool* batch = nullptr) {
  bool b = false;
  auto r = FramesFromText(text, Settings(), &b);
  if (batch) *batch = b;
  return Describe(r);
}

// Every JSON pointer in `v` (objects' members and arrays' items), parents
// before children.
void Pointers(const json& v, const std::string& at, std::vector<std::string>* out) {
  if (v.is_object()) {
    for (auto it = v.begin(); it != v.end(); ++it) {
      out->push_back(at + "/" + it.key());
      Pointers(it.value(), at + "/" + it.key(), out);
    }
  } else if (v.is_array()) {
    for (std::size_t i = 0; i < v.size(); ++i) {
      out->push_back(at + "/" + std::to_string(i));
      Pointers(v[i], at + "/" + std::to_string(i), out);
    }
  }
}

TEST(FrameJsonTest, AWholeFrameDecodesAlikeFromTextAndFromTheDom) {
  const std::string text = FullFrame().dump();
  const std::string dom = ByDom(text);
  EXPECT_EQ(dom.rfind("fault", 0), std::string::npos) << dom;
  EXPECT_NE(dom.find("cov 0.04"), std::string::npos) << dom;
  EXPECT_NE(dom.find("odom 1.0"), std::string::npos) << dom;
  bool batch = true;
  EXPECT_EQ(ByText(text, &batch), dom);
  EXPECT_FALSE(batch);
}

// Each member of a full frame removed, nulled, or replaced by a value of
// every other JSON type, and an unknown member added to each object: the two
// paths give the same frame or the same fault (code, message, field) in
// every case.
TEST(FrameJsonTest, EveryMutationOfAFrameGetsTheSameAnswerOnBothPaths) {
  const json base = FullFrame();
  std::vector<std::string> pointers;
  Pointers(base, "", &pointers);
  ASSERT_EQ(pointers.size(), 159u);  // docs/ARCHITECTURE.md counts the cases
  const std::vector<std::pair<std::string, std::function<void(json&, const json::json_pointer&)>>> edits = {
      {"remove",
       [](json& j, const json::json_pointer& p) {
         json& parent = j[p.parent_pointer()];
         if (parent.is_array()) parent.erase(static_cast<std::size_t>(std::stoul(p.back())));
         else parent.erase(p.back());
       }},
      {"null", [](json& j, const json::json_pointer& p) { j[p] = nullptr; }},
      {"string", [](json& j, const json::json_pointer& p) { j[p] = "x"; }},
      {"long string", [](json& j, const json::json_pointer& p) { j[p] = std::string(300, 'a'); }},
      {"negative", [](json& j, const json::json_pointer& p) { j[p] = -3; }},
      {"big unsigned", [](json& j, const json::json_pointer& p) { j[p] = std::uint64_t{18000000000000000000u}; }},
      {"huge double", [](json& j, const json::json_pointer& p) { j[p] = 1e300; }},
      {"fraction", [](json& j, const json::json_pointer& p) { j[p] = 0.5; }},
      {"true", [](json& j, const json::json_pointer& p) { j[p] = true; }},
      {"object", [](json& j, const json::json_pointer& p) { j[p] = json::object(); }},
      {"array", [](json& j, const json::json_pointer& p) { j[p] = json::array({1, 2}); }},
      {"unknown member", [](json& j, const json::json_pointer& p) {
         if (j[p].is_object()) j[p]["zz_unknown"] = 1;
       }},
  };
  int faults = 0, cases = 0;
  for (const std::string& at : pointers) {
    for (const auto& [name, edit] : edits) {
      json j = base;
      edit(j, json::json_pointer(at));
      const std::string text = j.dump();
      const std::string dom = ByDom(text);
      EXPECT_EQ(ByText(text), dom) << name << " at " << at;
      faults += dom.rfind("fault", 0) == 0;
      ++cases;
    }
  }
  // The mutations do exercise the faults (most are refused) and not only
  // faults (some edits are harmless: an id's value, an ignored hypothesis).
  EXPECT_GT(faults, cases / 2);
  EXPECT_LT(faults, cases);
}

TEST(FrameJsonTest, BatchesDecodeAlikeAndNameTheFrameAtFault) {
  json batch = {{"frames", {FullFrame(), FullFrame()}}};
  batch["frames"][1]["seq"] = 8;
  bool is_batch = false;
  EXPECT_EQ(ByText(batch.dump(), &is_batch), ByDom(batch.dump()));
  EXPECT_TRUE(is_batch);

  batch["frames"][1]["detections"]["detections"][2]["bbox"]["center"]["position"]["x"] = "far";
  EXPECT_EQ(ByText(batch.dump()), ByDom(batch.dump()));
  EXPECT_NE(ByText(batch.dump()).find("@/frames/1/detections/detections/2/bbox/center/position/x"), std::string::npos)
      << ByText(batch.dump());

  for (const json& bad : {json{{"frames", json::array()}}, json{{"frames", {1}}}, json{{"frames", "x"}},
                          json{{"frames", {FullFrame()}}, {"extra", 1}}}) {
    EXPECT_EQ(ByText(bad.dump()), ByDom(bad.dump())) << bad.dump();
    EXPECT_EQ(ByText(bad.dump()).rfind("fault", 0), 0u) << bad.dump();
  }
  json many = {{"frames", json::array()}};
  for (std::size_t i = 0; i <= kMaxFramesPerBatch; ++i) many["frames"].push_back(FullFrame());
  EXPECT_EQ(ByText(many.dump()), ByDom(many.dump()));
}

// nlohmann's DOM keeps the last of two equal keys; the text path refuses
// the body and names the field, at any depth.
TEST(FrameJsonTest, AFieldGivenTwiceIsRefusedOnTheFramePath) {
  std::string text = FullFrame().dump();
  const std::string seq = "\"seq\":7,";
  ASSERT_NE(text.find(seq), std::string::npos);
  std::string twice = text;
  twice.insert(twice.find(seq), "\"seq\":9,");
  EXPECT_EQ(ByText(twice), "fault " + std::to_string(static_cast<int>(core::StatusCode::kInvalidArgument)) +
                               " duplicate field @/seq");

  std::string nested = text;
  const std::string colour = "\"colour\":\"white\"";
  nested.insert(nested.find(colour), "\"colour\":\"red\",");
  EXPECT_NE(ByText(nested).find("duplicate field @/detections/detections/0/colour"), std::string::npos)
      << ByText(nested);
}

// What simdjson refuses goes to nlohmann: a syntax error is named by its byte
// as for any body, deep nesting by the depth check, and a number only
// nlohmann reads (an integer past 64 bits, read as a double) is decoded as
// the DOM path decodes it.
TEST(FrameJsonTest, TextsSimdjsonRefusesGetNlohmannsAnswer) {
  const std::string text = FullFrame().dump();
  const std::vector<std::string> texts = {
      text.substr(0, text.size() - 3),                       // cut short
      text + "x",                                            // trailing bytes
      "{\"seq\":01}",                                        // a leading zero
      std::string(40, '[') + std::string(40, ']'),           // deeper than 32
      "{\"a\":" + std::string(40, '[') + std::string(40, ']') + "}",
      "[1,2]",                                               // not an object
      "\"frame\"",
      "",
      "{\"robot_id\":\"r\xff\"}",                            // not UTF-8
  };
  for (const std::string& t : texts) {
    const std::string dom = ByDom(t);
    EXPECT_EQ(dom.rfind("fault", 0), 0u) << t;
    EXPECT_EQ(ByText(t), dom) << t;
  }
  EXPECT_NE(ByText(text.substr(0, text.size() - 3)).find("at byte"), std::string::npos);
  EXPECT_NE(ByText(std::string(40, '[') + std::string(40, ']')).find("nested deeper than 32"), std::string::npos);

  std::string big = text;
  big.replace(big.find("\"seq\":7"), 7, "\"seq\":100000000000000000000");
  EXPECT_EQ(ByText(big), ByDom(big));
  EXPECT_NE(ByText(big).find("must be an integer @/seq"), std::string::npos) << ByText(big);
  std::string big_x = text;
  big_x.replace(big_x.find("\"x\":0.3"), 7, "\"x\":100000000000000000000");
  EXPECT_EQ(ByText(big_x), ByDom(big_x));
  EXPECT_EQ(ByText(big_x).rfind("fault", 0), std::string::npos) << ByText(big_x);
}

// The stream's message: the robot id and seq it answers with come out even
// when the frame does not decode.
TEST(FrameJsonTest, AStreamMessageGivesItsRobotAndSeqWhateverTheFrame) {
  json f = FullFrame();
  FrameMessage ok = FrameMessageFromText(f.dump(), Settings());
  EXPECT_TRUE(ok.is_object);
  ASSERT_TRUE(ok.status.ok()) << ok.status.ToString();
  EXPECT_EQ(ok.frame.seq, 7);
  EXPECT_EQ(ok.frame.detections.size(), 3u);
  EXPECT_EQ(ok.robot_id, "r1");

  f["detections"]["detections"][0]["results"][0]["hypothesis"]["score"] = 2.0;
  FrameMessage bad = FrameMessageFromText(f.dump(), Settings());
  EXPECT_TRUE(bad.is_object);
  EXPECT_FALSE(bad.status.ok());
  EXPECT_EQ(bad.robot_id, "r1");
  EXPECT_EQ(bad.seq, 7);
  EXPECT_EQ("fault " + std::to_string(static_cast<int>(bad.status.code())) + " " + bad.status.message() + " @" +
                bad.status.field(),
            ByDom(f.dump()));

  FrameMessage not_object = FrameMessageFromText("[1]", Settings());
  EXPECT_FALSE(not_object.is_object);
  EXPECT_FALSE(not_object.status.ok());
  FrameMessage not_json = FrameMessageFromText("{\"robot_id\":", Settings());
  EXPECT_FALSE(not_json.is_object);

  // An integer past 64 bits elsewhere: decoded on nlohmann's DOM, same fields.
  std::string text = FullFrame().dump();
  text.replace(text.find("\"nanosec\":5"), 11, "\"nanosec\":100000000000000000000");
  FrameMessage wide = FrameMessageFromText(text, Settings());
  EXPECT_TRUE(wide.is_object);
  EXPECT_EQ(wide.robot_id, "r1");
  EXPECT_EQ(wide.seq, 7);
  EXPECT_FALSE(wide.status.ok());
  EXPECT_EQ(wide.status.field(), "/detections/header/stamp/nanosec");  // the first "nanosec" of the dump
}

}  // namespace
}  // namespace oltsm::api
