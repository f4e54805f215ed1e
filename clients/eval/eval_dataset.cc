#include "clients/eval/eval_dataset.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace oltsm::eval {
namespace {

using nlohmann::json;

Eigen::Vector3d Vec3(const json& v) {
  return {v.at("x").get<double>(), v.at("y").get<double>(), v.value("z", 0.0)};
}

}  // namespace

const TrueObject* WorldTruth::FindStatic(std::int64_t id) const {
  for (const TrueObject& o : objects) {
    if (o.id == id) return o.dynamic ? nullptr : &o;
  }
  return nullptr;
}

core::Result<WorldTruth> LoadWorld(const std::string& dir) {
  const std::string path = dir + "/world.json";
  std::ifstream in(path, std::ios::binary);
  if (!in) return core::NotFound("no world.json in " + dir);
  std::stringstream buffer;
  buffer << in.rdbuf();
  WorldTruth w;
  try {
    const json j = json::parse(buffer.str());
    w.world = j.value("world", "");
    w.seed = j.value("seed", std::int64_t{0});
    for (const json& c : j.at("landmark_classes")) w.landmark_classes.push_back(c.get<std::string>());
    if (j.contains("dynamic_classes")) {
      for (const json& c : j["dynamic_classes"]) w.dynamic_classes.push_back(c.get<std::string>());
    }
    for (const json& s : j.at("sessions")) w.sessions.push_back(s.at("name").get<std::string>());
    for (const json& o : j.at("objects")) {
      TrueObject t;
      t.id = o.at("id").get<std::int64_t>();
      t.cls = o.at("class").get<std::string>();
      t.position = Vec3(o.at("position"));
      t.dynamic = o.value("dynamic", false);
      w.objects.push_back(std::move(t));
    }
    if (j.contains("bounds")) {
      w.bounds_min = Eigen::Vector2d(j["bounds"].at("min").at("x").get<double>(), j["bounds"]["min"].at("y").get<double>());
      w.bounds_max = Eigen::Vector2d(j["bounds"].at("max").at("x").get<double>(), j["bounds"]["max"].at("y").get<double>());
    }
  } catch (const json::exception& e) {
    return core::InvalidArgument(path + ": " + e.what(), path);
  }
  return w;
}

core::MapSettings SettingsFor(const WorldTruth& world) {
  core::MapSettings s;
  s.name = "eval";
  s.landmark_classes = world.landmark_classes;
  for (const std::string& c : world.dynamic_classes) {
    bool landmark = false;
    for (const std::string& l : world.landmark_classes) landmark = landmark || l == c;
    if (!landmark) s.dynamic_classes.push_back(c);
  }
  return s;
}

core::Result<SessionData> DirectorySessionSource::Load(const std::string& name) {
  SessionData s;
  s.name = name;
  const std::string frames_path = dir_ + "/" + name + ".frames.jsonl";
  const std::string truth_path = dir_ + "/" + name + ".truth.jsonl";
  std::ifstream frames(frames_path, std::ios::binary), truth(truth_path, std::ios::binary);
  if (!frames || !truth) return core::NotFound("session " + name + " is not in " + dir_);
  std::string line;
  while (std::getline(frames, line)) {
    if (!line.empty()) s.frame_lines.push_back(line);
  }
  std::size_t n = 0;
  while (std::getline(truth, line)) {
    if (line.empty()) continue;
    ++n;
    TruthFrame t;
    try {
      const json j = json::parse(line);
      t.seq = j.at("seq").get<std::int64_t>();
      t.position = Vec3(j.at("pose"));
      t.heading_deg = j.at("pose").value("heading_deg", 0.0);
      for (const json& d : j.at("detections")) {
        const json& id = d.at("object_id");
        t.detection_objects.push_back(id.is_null() ? 0 : id.get<std::int64_t>());
      }
    } catch (const json::exception& e) {
      return core::InvalidArgument(truth_path + ":" + std::to_string(n) + ": " + e.what(), truth_path);
    }
    s.truth.push_back(std::move(t));
  }
  if (s.truth.size() != s.frame_lines.size()) {
    return core::InvalidArgument(frames_path + " and " + truth_path + " differ in length");
  }
  return s;
}

}  // namespace oltsm::eval
