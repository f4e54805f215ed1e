// Converters of TUM fr2/desk and Argoverse 2 into the dataset format
// (docs/DATASETS.md "Real recordings").
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <set>

#include "clients/dataset/dataset_io.h"
#include "clients/dataset/importers.h"
#include "clients/dataset/random.h"
#include "clients/dataset/sensor_model.h"
#include "clients/dataset/wire_json.h"
#include "core/frame.h"

namespace oltsm::dataset {
namespace {

using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;

struct RealObject {
  int id = 0;
  std::string cls;
  std::string source_class;
  std::string source_id;  // the source's track id (AV2 track_uuid); written when set
  Vector3d position = Vector3d::Zero();
  bool dynamic = false;
  std::set<std::string> sessions;
};

// Appends `item` to a comma-separated list (written out to dodge GCC 12's
// -Wrestrict false positive on `(a ? "" : ",") + b`).
void AppendItem(std::string* list, const std::string& item) {
  if (!list->empty()) list->push_back(',');
  list->append(item);
}

struct TruthDet {
  int object_id = 0;
  std::string cls;
  double range = 0.0;
};

std::string TruthLine(const core::Frame& f, const Vector3d& body, double yaw_enu, double heading_true,
                      double heading_meas, const std::vector<TruthDet>& dets) {
  std::string out = fmt::format(
      R"({{"seq":{},"stamp":{{"sec":{},"nanosec":{}}},"pose":{{"x":{},"y":{},"z":{},"yaw_enu_deg":{},"heading_deg":{}}},"heading_measured_deg":{},"heading_error_deg":{},"detections":[)",
      f.seq, f.stamp.sec, f.stamp.nanosec, Fixed(body.x(), 4), Fixed(body.y(), 4), Fixed(body.z(), 4),
      Fixed(yaw_enu / kDeg, 4), Fixed(heading_true, 4), Fixed(heading_meas, 4),
      Fixed(std::remainder(heading_meas - heading_true, 360.0), 4));
  for (std::size_t i = 0; i < dets.size(); ++i) {
    out += fmt::format(R"({}{{"object_id":{},"class":{},"range_m":{}}})", i ? "," : "", dets[i].object_id,
                       JsonString(dets[i].cls), Fixed(dets[i].range, 3));
  }
  out += "]}\n";
  return out;
}

std::string RealWorldJson(const std::string& name, const std::string& source, const std::vector<RealObject>& objects,
                          const std::vector<std::string>& sessions, const std::string& notes,
                          const std::map<std::string, std::string>& class_map) {
  std::set<std::string> classes;
  for (const RealObject& o : objects) {
    if (!o.dynamic) classes.insert(o.cls);
  }
  std::string out = fmt::format("{{\n  \"format\": \"oltsm-dataset/1\",\n  \"world\": {},\n  \"source\": {},\n",
                                JsonString(name), JsonString(source));
  out += fmt::format("  \"notes\": {},\n  \"north_reference\": \"true\",\n", JsonString(notes));
  std::string cl, ss, cm;
  for (const std::string& c : classes) AppendItem(&cl, JsonString(c));
  for (const std::string& s : sessions) {
    AppendItem(&ss, fmt::format("{{\"name\": {}}}", JsonString(s)));
  }
  for (const auto& [from, to] : class_map) AppendItem(&cm, fmt::format("{}: {}", JsonString(from), JsonString(to)));
  out += fmt::format("  \"landmark_classes\": [{}],\n  \"dynamic_classes\": [\"person\"],\n", cl);
  out += fmt::format("  \"class_map\": {{{}}},\n  \"sessions\": [{}],\n  \"objects\": [\n", cm, ss);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const RealObject& o = objects[i];
    std::string sess;
    for (const std::string& s : o.sessions) AppendItem(&sess, JsonString(s));
    const std::string source_id = o.source_id.empty() ? "" : fmt::format(R"("source_id":{},)", JsonString(o.source_id));
    out += fmt::format(
        R"(    {{"id":{},"class":{},"source_class":{},{}"position":{{"x":{},"y":{},"z":{}}},"dynamic":{},"sessions":[{}]}}{})",
        o.id, JsonString(o.cls), JsonString(o.source_class), source_id, Fixed(o.position.x(), 4),
        Fixed(o.position.y(), 4), Fixed(o.position.z(), 4), o.dynamic ? "true" : "false", sess,
        i + 1 < objects.size() ? ",\n" : "\n");
  }
  out += "  ]\n}\n";
  return out;
}

core::Status BadRow(const std::string& path, std::size_t line) {
  return core::InvalidArgument(fmt::format("malformed row {} of {}", line + 1, path), path);
}

// Reads a CSV with a header; each row's fields as strings.
core::Result<std::vector<std::vector<std::string>>> ReadCsv(const std::string& path, std::size_t min_fields) {
  core::Result<std::vector<std::string>> lines = ReadLines(path);
  if (!lines.ok()) return lines.status();
  std::vector<std::vector<std::string>> rows;
  for (std::size_t i = 1; i < lines->size(); ++i) {
    if ((*lines)[i].empty()) continue;
    std::vector<std::string> row;
    for (const std::string_view f : SplitFields((*lines)[i], ',')) row.emplace_back(f);
    if (row.size() < min_fields) return BadRow(path, i);
    rows.push_back(std::move(row));
  }
  return rows;
}

bool D(const std::string& s, double* v) { return ParseDouble(s, v); }

Eigen::Matrix3d OpticalToBody() {
  Eigen::Matrix3d m;  // body_R_cam: x_b = z_c, y_b = −x_c, z_b = −y_c
  m << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return m;
}

double Wrap360(double d) {
  d = std::fmod(d, 360.0);
  return d < 0 ? d + 360.0 : d;
}

// ------------------------------------------------------------------- TUM

const std::map<int, std::string>& YoloNames() {
  static const std::map<int, std::string> k = {
      {0, "person"},      {4, "airplane"},   {14, "bird"},       {25, "umbrella"},    {32, "sports ball"},
      {39, "bottle"},     {40, "wine glass"}, {41, "cup"},       {42, "fork"},        {43, "knife"},
      {44, "spoon"},      {45, "bowl"},      {47, "apple"},      {56, "chair"},       {58, "potted plant"},
      {60, "dining table"}, {62, "tv"},      {63, "laptop"},     {64, "mouse"},       {65, "remote"},
      {66, "keyboard"},   {67, "cell phone"}, {73, "book"},      {74, "clock"},       {75, "vase"},
      {76, "scissors"},   {77, "teddy bear"}};
  return k;
}

const std::map<std::string, std::string>& TumClassMap() {
  static const std::map<std::string, std::string> k = {
      {"chair", "chair"}, {"potted plant", "plant"}, {"dining table", "table"}, {"tv", "billboard"}};
  return k;
}

std::string TumClass(const std::string& coco) {
  const auto it = TumClassMap().find(coco);
  if (it != TumClassMap().end()) return it->second;
  std::string s = coco;
  std::replace(s.begin(), s.end(), ' ', '_');
  return s;
}

struct MocapPose {
  double t = 0;
  Vector3d p = Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
};

}  // namespace

core::Status ImportTumFr2Desk(const std::string& from, const std::string& out, std::uint64_t seed) {
  // Objects (mocap-frame centres).
  core::Result<std::vector<std::vector<std::string>>> obj_rows = ReadCsv(from + "/objects_fr2_desk.csv", 10);
  if (!obj_rows.ok()) return obj_rows.status();
  std::vector<RealObject> objects;
  std::map<long long, std::size_t> by_source;
  for (std::size_t i = 0; i < obj_rows->size(); ++i) {
    const auto& r = (*obj_rows)[i];
    long long oid = 0;
    RealObject o;
    if (!ParseInt(r[0], &oid) || !D(r[7], &o.position.x()) || !D(r[8], &o.position.y()) || !D(r[9], &o.position.z())) {
      return BadRow(from + "/objects_fr2_desk.csv", i + 1);
    }
    o.id = static_cast<int>(oid) + 1;
    o.source_class = r[2];
    o.cls = TumClass(r[2]);
    by_source[oid] = objects.size();
    objects.push_back(o);
  }
  // Mocap ground truth (camera optical centre in the mocap frame, z up).
  core::Result<std::vector<std::string>> gt_lines = ReadLines(from + "/original/evo/fr2_desk_groundtruth.txt");
  if (!gt_lines.ok()) return gt_lines.status();
  std::vector<MocapPose> mocap;
  for (const std::string& line : *gt_lines) {
    if (line.empty() || line[0] == '#') continue;
    const auto f = SplitFields(line, ' ');
    if (f.size() < 8) continue;
    double v[8];
    bool ok = true;
    for (int k = 0; k < 8; ++k) ok = ok && ParseDouble(f[static_cast<std::size_t>(k)], &v[k]);
    if (!ok) continue;
    mocap.push_back({v[0], Vector3d(v[1], v[2], v[3]), Eigen::Quaterniond(v[7], v[4], v[5], v[6]).normalized()});
  }
  if (mocap.empty()) return core::NotFound("no mocap poses in " + from);
  core::Result<std::vector<std::string>> kf_lines = ReadLines(from + "/original/goreloc/keyframes_poses_fr2_desk_all_tum.txt");
  if (!kf_lines.ok()) return kf_lines.status();
  std::vector<double> kf_time;
  for (const std::string& line : *kf_lines) {
    const auto f = SplitFields(line, ' ');
    double t = 0;
    if (!f.empty() && ParseDouble(f[0], &t)) kf_time.push_back(t);
  }
  core::Result<std::vector<std::vector<std::string>>> det_rows = ReadCsv(from + "/keyframe_object_graphs.csv", 8);
  if (!det_rows.ok()) return det_rows.status();

  // Camera pose per keyframe: nearest mocap sample (100 Hz).
  auto pose_at = [&](double t) {
    auto it = std::lower_bound(mocap.begin(), mocap.end(), t, [](const MocapPose& m, double v) { return m.t < v; });
    if (it == mocap.end()) return mocap.back();
    if (it != mocap.begin() && t - (it - 1)->t < it->t - t) --it;
    return *it;
  };
  // Fit: pixel residual between the projected mocap object centre and the
  // detection's box centre; σ_px by the median absolute deviation × 1.4826.
  constexpr double fx = 520.9, fy = 521.0, cx = 325.1, cy = 249.7;
  std::vector<double> residuals;
  for (const auto& r : *det_rows) {
    long long kf = 0, oid = 0;
    double x1, y1, x2, y2;
    if (!ParseInt(r[0], &kf) || !ParseInt(r[3], &oid) || !D(r[4], &x1) || !D(r[5], &y1) || !D(r[6], &x2) || !D(r[7], &y2)) continue;
    if (!by_source.count(oid) || kf < 0 || kf >= static_cast<long long>(kf_time.size())) continue;
    const MocapPose m = pose_at(kf_time[static_cast<std::size_t>(kf)]);
    const Vector3d c = m.q.conjugate() * (objects[by_source[oid]].position - m.p);
    if (c.z() <= 0.1) continue;
    residuals.push_back(fx * c.x() / c.z() + cx - 0.5 * (x1 + x2));
    residuals.push_back(fy * c.y() / c.z() + cy - 0.5 * (y1 + y2));
  }
  if (residuals.empty()) return core::InvalidArgument("no associated detections in " + from);
  std::vector<double> sorted = residuals;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  const double median = sorted[sorted.size() / 2];
  for (double& v : sorted) v = std::abs(v - median);
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  const double sigma_px = 1.4826 * sorted[sorted.size() / 2];

  OLTSM_RETURN_IF_ERROR(MakeDirs(out));
  Rng rng(MixSeed(seed, 500));
  std::map<long long, std::vector<const std::vector<std::string>*>> per_kf;
  for (const auto& r : *det_rows) {
    long long kf = 0;
    if (ParseInt(r[0], &kf)) per_kf[kf].push_back(&r);
  }
  core::Extrinsics extrinsics;
  extrinsics.body_T_cam.linear() = OpticalToBody();
  const std::vector<std::string> sessions = {"map", "query"};
  for (int si = 0; si < 2; ++si) {
    const std::string& session = sessions[static_cast<std::size_t>(si)];
    std::ofstream frames(out + "/" + session + ".frames.jsonl", std::ios::binary | std::ios::trunc);
    std::ofstream truth(out + "/" + session + ".truth.jsonl", std::ios::binary | std::ios::trunc);
    if (!frames || !truth) return core::Internal("cannot write into " + out);
    const double session_offset = rng.Uniform(-sensor::kSessionOffsetMaxDeg, sensor::kSessionOffsetMaxDeg);
    const int k0 = si == 0 ? 0 : 99, k1 = si == 0 ? 98 : 197;
    for (int kf = k0; kf <= k1 && kf < static_cast<int>(kf_time.size()); ++kf) {
      const MocapPose m = pose_at(kf_time[static_cast<std::size_t>(kf)]);
      const Eigen::Matrix3d world_R_body = m.q.toRotationMatrix() * OpticalToBody().transpose();
      const double yaw = std::atan2(world_R_body(1, 0), world_R_body(0, 0));
      const double heading_true = core::CompassDegFromYawEnu(yaw);
      const double heading_meas =
          Wrap360(heading_true + session_offset + rng.Normal(0.0, sensor::kHeadingWhiteSigmaDeg));
      // Reported orientation: true roll and pitch, measured yaw.
      const Eigen::Matrix3d meas_R = Eigen::AngleAxisd(core::YawEnuFromCompassDeg(heading_meas) - yaw, Vector3d::UnitZ()).toRotationMatrix() * world_R_body;
      core::Frame f;
      f.robot_id = "tum-fr2-desk";
      f.boot_id = "tum-fr2-desk-" + session;
      f.seq = kf + 1;
      f.stamp = core::Stamp::FromSeconds(kf_time[static_cast<std::size_t>(kf)]);
      f.attitude.compass_heading_deg = heading_meas;
      f.attitude.enu_q_body = Eigen::Quaterniond(meas_R);
      f.extrinsics = extrinsics;
      std::vector<TruthDet> tds;
      for (const auto* rp : per_kf[kf]) {
        const auto& r = *rp;
        long long oid = 0, cat = 0;
        if (!ParseInt(r[3], &oid) || !ParseInt(r[2], &cat) || !by_source.count(oid)) continue;  // not associated
        RealObject& o = objects[by_source[oid]];
        const Vector3d cam = m.q.conjugate() * (o.position - m.p);
        if (cam.z() <= 0.05) continue;
        const double range = cam.norm();
        const double sigma_lat = sigma_px * cam.z() / fx;
        const double z_meas = std::max(0.05, cam.z() + rng.Normal(0.0, sensor::DepthSigma(cam.z())));
        core::Detection d;
        d.centre = cam * (z_meas / cam.z()) + Vector3d(rng.Normal(0.0, sigma_lat), rng.Normal(0.0, sigma_lat), 0.0);
        const auto name = YoloNames().find(static_cast<int>(cat));
        d.class_name = name != YoloNames().end() ? TumClass(name->second) : o.cls;
        d.score = std::clamp(rng.Normal(sensor::kTpScoreMean, sensor::kTpScoreSigma), 0.01, 0.99);
        f.detections.push_back(d);
        tds.push_back({o.id, o.cls, range});
        o.sessions.insert(session);
      }
      frames << EncodeFrame(f) << '\n';
      truth << TruthLine(f, m.p, yaw, heading_true, heading_meas, tds);
    }
  }
  const std::string notes = fmt::format(
      "keyframes 0-98 = map, 99-197 = query; detections = GOReloc associated keyframe objects (unassociated "
      "skipped); centre = mocap object centre in the mocap camera pose + noise: lateral sigma = {:.2f} px * z / f "
      "(fitted: MAD of the box-centre reprojection residual), depth = stereo model; heading = mocap yaw + U(-2,2) "
      "deg per session + N(0, 1 deg); success radius 0.3 m",
      sigma_px);
  return WriteFile(out + "/world.json", RealWorldJson("tum-fr2-desk", from, objects, sessions, notes, TumClassMap()));
}

// ------------------------------------------------------------------- AV2

namespace {

const std::map<std::string, std::string>& Av2ClassMap() {
  static const std::map<std::string, std::string> k = {{"BOLLARD", "pillar"},
                                                       {"SIGN", "sign"},
                                                       {"CONSTRUCTION_CONE", "cone"},
                                                       {"PEDESTRIAN", "person"}};
  return k;
}

constexpr double kAv2MaxRangeM = 40.0;

// AV2 categories of vehicles that can be parked (motor vehicles and
// trailers); bicycles, motorcycles, strollers and wheelchairs are not.
const std::map<std::string, std::string>& Av2VehicleClassMap() {
  static const std::map<std::string, std::string> k = {
      {"REGULAR_VEHICLE", "vehicle"}, {"LARGE_VEHICLE", "vehicle"},     {"BOX_TRUCK", "vehicle"},
      {"TRUCK", "vehicle"},           {"TRUCK_CAB", "vehicle"},         {"VEHICULAR_TRAILER", "vehicle"},
      {"BUS", "vehicle"},             {"SCHOOL_BUS", "vehicle"},        {"ARTICULATED_BUS", "vehicle"}};
  return k;
}

// One track's annotated centres in the city frame, one per sweep.
struct CityTrack {
  std::string category;
  std::vector<Vector3d> centres;
};

// Per track: c_k = city_R_ego(t_k) · ego_c_k + city_t_ego(t_k) over the
// sweeps t_k that annotate it (annotations.csv rows, ego pose of the sweep).
core::Result<std::map<std::string, CityTrack>> CityTracks(const std::vector<std::vector<std::string>>& ann,
                                                          const std::vector<std::vector<std::string>>& ego,
                                                          const std::string& path) {
  std::map<std::string, Eigen::Isometry3d> pose;
  for (const auto& r : ego) {
    double w, x, y, z, tx, ty, tz;
    if (!D(r[1], &w) || !D(r[2], &x) || !D(r[3], &y) || !D(r[4], &z) || !D(r[5], &tx) || !D(r[6], &ty) || !D(r[7], &tz)) {
      continue;
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
    T.translation() = Vector3d(tx, ty, tz);
    pose[r[0]] = T;
  }
  std::map<std::string, CityTrack> tracks;
  for (std::size_t i = 0; i < ann.size(); ++i) {
    const auto& r = ann[i];
    const auto it = pose.find(r[0]);
    Vector3d c;
    if (it == pose.end() || !D(r[10], &c.x()) || !D(r[11], &c.y()) || !D(r[12], &c.z())) return BadRow(path, i + 1);
    CityTrack& t = tracks[r[1]];
    t.category = r[2];
    t.centres.push_back(it->second * c);
  }
  return tracks;
}

// Mean of a track's city centres and its largest distance from that mean
// (the deviation tracks_city_frame.csv calls max_dev_m):
//   c̄ = (1/n) Σ c_k,   dev = max_k ‖c_k − c̄‖.
std::pair<Vector3d, double> MeanAndMaxDeviation(const std::vector<Vector3d>& centres) {
  Vector3d mean = Vector3d::Zero();
  for (const Vector3d& c : centres) mean += c;
  mean /= static_cast<double>(std::max<std::size_t>(1, centres.size()));
  double dev = 0.0;
  for (const Vector3d& c : centres) dev = std::max(dev, (c - mean).norm());
  return {mean, dev};
}

}  // namespace

bool IsParkedAv2Vehicle(const std::string& category, const std::vector<Eigen::Vector3d>& city_centres) {
  if (!Av2VehicleClassMap().count(category)) return false;
  if (static_cast<int>(city_centres.size()) < kAv2ParkedMinSweeps) return false;
  return MeanAndMaxDeviation(city_centres).second < kAv2ParkedMaxDeviationM;
}

core::Status ImportAv2(const std::string& from, const std::string& out, std::uint64_t seed, bool parked_vehicles) {
  std::vector<std::string> logs;
  for (const char* log : {"adcf7d18-0510-35b0-a2fa-b4cea13a6d76", "7fab2350-7eaf-3b7e-a39d-6937a4c1bede"}) {
    if (PathExists(from + "/" + log + "/annotations.csv")) logs.emplace_back(log);
  }
  if (logs.empty()) return core::NotFound("no Argoverse 2 logs in " + from);
  OLTSM_RETURN_IF_ERROR(MakeDirs(out));
  std::vector<RealObject> objects;
  std::vector<std::string> sessions;
  Rng rng(MixSeed(seed, 600));
  // Parked vehicles draw their scores from their own stream, so the heading
  // noise and the other detections are the same with and without them.
  Rng vehicle_rng(MixSeed(seed, 601));
  for (const std::string& log : logs) {
    const std::string dir = from + "/" + log;
    const std::string tag = log.substr(0, 8);
    core::Result<std::vector<std::vector<std::string>>> tracks = ReadCsv(dir + "/tracks_city_frame.csv", 11);
    if (!tracks.ok()) return tracks.status();
    std::map<std::string, std::size_t> track_index;
    for (const auto& r : *tracks) {
      const auto cm = Av2ClassMap().find(r[1]);
      if (cm == Av2ClassMap().end()) continue;
      const bool dynamic = cm->second == "person";
      if (!dynamic && r[10] != "1") continue;  // static landmarks only (max deviation < 0.3 m)
      RealObject o;
      o.id = static_cast<int>(objects.size()) + 1;
      o.source_class = r[1];
      o.cls = cm->second;
      o.dynamic = dynamic;
      if (!D(r[3], &o.position.x()) || !D(r[4], &o.position.y()) || !D(r[5], &o.position.z())) {
        return BadRow(dir + "/tracks_city_frame.csv", 0);
      }
      o.source_id = r[0];
      track_index[r[0]] = objects.size();
      objects.push_back(o);
    }
    core::Result<std::vector<std::vector<std::string>>> sweeps = ReadCsv(dir + "/sweep_poses_city.csv", 5);
    if (!sweeps.ok()) return sweeps.status();
    core::Result<std::vector<std::vector<std::string>>> ego = ReadCsv(dir + "/city_SE3_egovehicle.csv", 8);
    if (!ego.ok()) return ego.status();
    std::map<std::string, Eigen::Quaterniond> ego_q;
    for (const auto& r : *ego) {
      double w, x, y, z;
      if (D(r[1], &w) && D(r[2], &x) && D(r[3], &y) && D(r[4], &z)) ego_q[r[0]] = Eigen::Quaterniond(w, x, y, z).normalized();
    }
    core::Result<std::vector<std::vector<std::string>>> ann = ReadCsv(dir + "/annotations.csv", 14);
    if (!ann.ok()) return ann.status();
    if (parked_vehicles) {
      // Parked vehicles: vehicle tracks whose annotated city-frame centre
      // stays within kAv2ParkedMaxDeviationM of its mean over the log.
      core::Result<std::map<std::string, CityTrack>> city = CityTracks(*ann, *ego, dir + "/annotations.csv");
      if (!city.ok()) return city.status();
      for (const auto& [uuid, track] : *city) {
        if (!IsParkedAv2Vehicle(track.category, track.centres)) continue;
        RealObject o;
        o.id = static_cast<int>(objects.size()) + 1;
        o.source_class = track.category;
        o.source_id = uuid;
        o.cls = Av2VehicleClassMap().at(track.category);
        o.position = MeanAndMaxDeviation(track.centres).first;
        track_index[uuid] = objects.size();
        objects.push_back(o);
      }
    }
    std::map<std::string, std::vector<const std::vector<std::string>*>> per_sweep;
    for (const auto& r : *ann) per_sweep[r[0]].push_back(&r);
    // Camera extrinsics (ring_front_center) when the log ships them.
    core::Extrinsics extrinsics;
    if (core::Result<std::vector<std::vector<std::string>>> cal = ReadCsv(dir + "/egovehicle_SE3_sensor.csv", 8); cal.ok()) {
      for (const auto& r : *cal) {
        double w, x, y, z, tx, ty, tz;
        if (r[0] == "ring_front_center" && D(r[1], &w) && D(r[2], &x) && D(r[3], &y) && D(r[4], &z) && D(r[5], &tx) &&
            D(r[6], &ty) && D(r[7], &tz)) {
          extrinsics.body_T_cam.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
          extrinsics.body_T_cam.translation() = Vector3d(tx, ty, tz);
        }
      }
    }
    const std::size_t n = sweeps->size();
    const std::size_t split = (2 * n) / 3;
    for (int part = 0; part < 2; ++part) {
      const std::string session = tag + (part == 0 ? "_map" : "_query");
      sessions.push_back(session);
      std::ofstream frames(out + "/" + session + ".frames.jsonl", std::ios::binary | std::ios::trunc);
      std::ofstream truth(out + "/" + session + ".truth.jsonl", std::ios::binary | std::ios::trunc);
      if (!frames || !truth) return core::Internal("cannot write into " + out);
      // Heading noise: a per-session bias U(−5°, 5°) + N(0, 1°) per sweep.
      const double bias = rng.Uniform(-5.0, 5.0);
      const std::size_t s0 = part == 0 ? 0 : split, s1 = part == 0 ? split : n;
      for (std::size_t si = s0; si < s1; ++si) {
        const auto& sw = (*sweeps)[si];
        Vector3d body;
        double yaw_file;
        long long ts = 0;
        if (!ParseInt(sw[0], &ts) || !D(sw[1], &body.x()) || !D(sw[2], &body.y()) || !D(sw[3], &body.z()) || !D(sw[4], &yaw_file)) {
          return BadRow(dir + "/sweep_poses_city.csv", si + 1);
        }
        const auto qit = ego_q.find(sw[0]);
        const Eigen::Matrix3d world_R_body = qit != ego_q.end()
                                                 ? qit->second.toRotationMatrix()
                                                 : Eigen::AngleAxisd(yaw_file, Vector3d::UnitZ()).toRotationMatrix();
        const double yaw = std::atan2(world_R_body(1, 0), world_R_body(0, 0));
        const double heading_true = core::CompassDegFromYawEnu(yaw);
        const double heading_meas = Wrap360(heading_true + bias + rng.Normal(0.0, sensor::kHeadingWhiteSigmaDeg));
        const Eigen::Matrix3d meas_R =
            Eigen::AngleAxisd(core::YawEnuFromCompassDeg(heading_meas) - yaw, Vector3d::UnitZ()).toRotationMatrix() *
            world_R_body;
        core::Frame f;
        f.robot_id = "av2-" + tag;
        f.boot_id = "av2-" + session;
        f.seq = static_cast<std::int64_t>(si) + 1;
        f.stamp = core::Stamp{ts / 1000000000LL, static_cast<std::uint32_t>(ts % 1000000000LL)};
        f.attitude.compass_heading_deg = heading_meas;
        f.attitude.enu_q_body = Eigen::Quaterniond(meas_R);
        f.extrinsics = extrinsics;
        f.detections_frame = core::SensorFrame::kBody;
        Eigen::Isometry3d odom = Eigen::Isometry3d::Identity();
        odom.linear() = world_R_body;
        odom.translation() = body;
        f.odom_T_body = odom;  // the vehicle's own localisation (exact)
        std::vector<TruthDet> tds;
        for (const auto* rp : per_sweep[sw[0]]) {
          const auto& r = *rp;
          const auto it = track_index.find(r[1]);
          if (it == track_index.end()) continue;
          double l, w, h, tx, ty, tz;
          if (!D(r[3], &l) || !D(r[4], &w) || !D(r[5], &h) || !D(r[10], &tx) || !D(r[11], &ty) || !D(r[12], &tz)) {
            return BadRow(dir + "/annotations.csv", 0);
          }
          const Vector3d body_p(tx, ty, tz);
          if (body_p.norm() > kAv2MaxRangeM) continue;
          RealObject& o = objects[it->second];
          core::Detection d;
          d.centre = body_p;
          d.class_name = o.cls;
          Rng& score_rng = o.cls == "vehicle" ? vehicle_rng : rng;
          d.score = std::clamp(
              score_rng.Normal(sensor::kTpScoreMean - sensor::kTpScorePerM * std::min(body_p.norm(), 20.0),
                               sensor::kTpScoreSigma),
              0.01, 0.99);
          d.size = Vector3d(l, w, h);
          f.detections.push_back(d);
          tds.push_back({o.id, o.cls, body_p.norm()});
          o.sessions.insert(session);
        }
        frames << EncodeFrame(f, WireNames{"egovehicle", "ring_front_center"}) << '\n';
        truth << TruthLine(f, body, yaw, heading_true, heading_meas, tds);
      }
    }
  }
  const std::string notes =
      "per log: first two thirds of the sweeps = <log>_map, last third = <log>_query; detections = the human "
      "cuboids present in each sweep (real per-sweep visibility), body frame (egovehicle, REP-103), range <= 40 m, "
      "centres unchanged; static landmarks = tracks with max deviation < 0.3 m; heading = pose yaw + U(-5,5) deg per "
      "session + N(0, 1 deg); odometry = the log's city pose; city frame taken as ENU";
  std::map<std::string, std::string> class_map = Av2ClassMap();
  if (parked_vehicles) class_map.insert(Av2VehicleClassMap().begin(), Av2VehicleClassMap().end());
  const std::string vehicle_notes =
      parked_vehicles ? fmt::format("; parked vehicles (--parked-vehicles) = vehicle tracks annotated in >= {} sweeps "
                                    "whose city-frame centre stays < {:.1f} m from its mean over the log, class vehicle",
                                    kAv2ParkedMinSweeps, kAv2ParkedMaxDeviationM)
                      : std::string("; vehicles not imported");
  return WriteFile(out + "/world.json", RealWorldJson("av2", from, objects, sessions, notes + vehicle_notes, class_map));
}

}  // namespace oltsm::dataset
