#include "api/frame_json.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "api/json_util.h"

namespace oltsm::api {

using core::InvalidArgument;
using nlohmann::json;

namespace {

Eigen::Vector3d ReadVec3(ObjectReader& parent, const std::string& key, bool required) {
  const json* v = parent.Object(key, required);
  if (!v) return Eigen::Vector3d::Zero();
  ObjectReader r(*v, parent.Pointer(key));
  Eigen::Vector3d out(r.Number("x"), r.Number("y"), r.Number("z"));
  if (core::Status st = r.Finish(); !st.ok()) parent.Fail(st);
  return out;
}

std::optional<Eigen::Quaterniond> ReadQuat(ObjectReader& parent, const std::string& key, bool required) {
  const json* v = parent.Object(key, required);
  if (!v) return std::nullopt;
  ObjectReader r(*v, parent.Pointer(key));
  const double x = r.Number("x"), y = r.Number("y"), z = r.Number("z"), w = r.Number("w");
  if (core::Status st = r.Finish(); !st.ok()) {
    parent.Fail(st);
    return std::nullopt;
  }
  const double norm = std::sqrt(x * x + y * y + z * z + w * w);
  if (std::abs(norm - 1.0) > 1e-3) {
    parent.Fail(InvalidArgument("quaternion must have unit norm (got " + std::to_string(norm) + ")",
                                parent.Pointer(key)));
    return std::nullopt;
  }
  return Eigen::Quaterniond(w, x, y, z).normalized();
}

core::Stamp ReadStamp(ObjectReader& parent, const std::string& key, bool required) {
  const json* v = parent.Object(key, required);
  if (!v) return {};
  ObjectReader r(*v, parent.Pointer(key));
  core::Stamp s;
  s.sec = r.Int("sec", 0, std::int64_t{1} << 40);
  s.nanosec = static_cast<std::uint32_t>(r.Int("nanosec", 0, 999999999));
  if (core::Status st = r.Finish(); !st.ok()) parent.Fail(st);
  return s;
}

void ReadDetection(const json& value, const std::string& pointer, const core::Frame& frame,
                   core::Detection* out, ObjectReader& parent) {
  (void)frame;
  ObjectReader r(value, pointer);
  const json* results = r.Array("results", true, 16);
  if (results && results->empty()) r.Fail(InvalidArgument("at least one result is required", pointer + "/results"));
  if (results && r.ok()) {
    ObjectReader res((*results)[0], pointer + "/results/0");
    if (const json* h = res.Object("hypothesis", true)) {
      ObjectReader hr(*h, pointer + "/results/0/hypothesis");
      out->class_name = hr.String("class_id", 64);
      out->score = hr.Number("score");
      if (core::Status st = hr.Finish(); !st.ok()) res.Fail(st);
    }
    if (const json* p = res.Object("pose", false)) {
      ObjectReader pr(*p, pointer + "/results/0/pose");
      if (const json* inner = pr.Object("pose", false)) {
        ObjectReader ir(*inner, pointer + "/results/0/pose/pose");
        ReadVec3(ir, "position", false);
        ReadQuat(ir, "orientation", false);
        if (core::Status st = ir.Finish(); !st.ok()) pr.Fail(st);
      }
      if (const json* cov = pr.Array("covariance", false, 36)) {
        if (cov->size() != 36) {
          pr.Fail(InvalidArgument("covariance must have 36 numbers (row-major 6x6)", pr.Pointer("covariance")));
        } else {
          Eigen::Matrix3d c;
          for (int i = 0; i < 3 && pr.ok(); ++i) {
            for (int j = 0; j < 3; ++j) {
              const json& e = (*cov)[static_cast<std::size_t>(i * 6 + j)];
              if (!e.is_number() || !std::isfinite(e.get<double>())) {
                pr.Fail(InvalidArgument("must be a finite number",
                                        pr.Pointer("covariance") + "/" + std::to_string(i * 6 + j)));
                break;
              }
              c(i, j) = e.get<double>();
            }
          }
          for (std::size_t k = 0; k < 36 && pr.ok(); ++k) {
            if (!(*cov)[k].is_number() || !std::isfinite((*cov)[k].get<double>())) {
              pr.Fail(InvalidArgument("must be a finite number", pr.Pointer("covariance") + "/" + std::to_string(k)));
            }
          }
          if (pr.ok()) out->covariance = c;
        }
      }
      if (core::Status st = pr.Finish(); !st.ok()) res.Fail(st);
    }
    if (core::Status st = res.Finish(); !st.ok()) r.Fail(st);
    // Further hypotheses (results[1..]) are accepted and ignored.
  }
  if (const json* bbox = r.Object("bbox", true)) {
    ObjectReader br(*bbox, pointer + "/bbox");
    if (const json* center = br.Object("center", true)) {
      ObjectReader cr(*center, pointer + "/bbox/center");
      out->centre = ReadVec3(cr, "position", true);
      ReadQuat(cr, "orientation", false);
      if (core::Status st = cr.Finish(); !st.ok()) br.Fail(st);
    }
    if (br.Has("size")) out->size = ReadVec3(br, "size", true);
    else br.Accept("size");
    if (core::Status st = br.Finish(); !st.ok()) r.Fail(st);
  }
  r.OptString("id", 128);
  out->colour = r.OptString("colour", 32).value_or("");
  if (core::Status st = r.Finish(); !st.ok()) parent.Fail(st);
}

}  // namespace

core::Result<core::Frame> FrameFromJson(const json& value, const std::string& pointer,
                                        const core::MapSettings& settings) {
  core::Frame f;
  ObjectReader r(value, pointer);
  f.robot_id = r.String("robot_id", 128);
  f.boot_id = r.String("boot_id", 128);
  f.seq = r.Int("seq", 0, std::int64_t{1} << 53);
  f.stamp = ReadStamp(r, "stamp", true);
  if (auto heading = r.OptNumber("compass_heading_deg")) f.attitude.compass_heading_deg = *heading;
  if (r.Has("orientation")) f.attitude.enu_q_body = ReadQuat(r, "orientation", true);
  else r.Accept("orientation");
  if (r.ok() && !f.attitude.compass_heading_deg && !f.attitude.enu_q_body) {
    r.Fail(InvalidArgument("a heading is required: compass_heading_deg or orientation", pointer + "/compass_heading_deg"));
  }

  std::string body_frame = "base_link", camera_frame = "camera";
  if (const json* ext = r.Object("extrinsics", true)) {
    ObjectReader er(*ext, pointer + "/extrinsics");
    if (const json* header = er.Object("header", true)) {
      ObjectReader hr(*header, pointer + "/extrinsics/header");
      body_frame = hr.String("frame_id", 128);
      ReadStamp(hr, "stamp", false);
      if (core::Status st = hr.Finish(); !st.ok()) er.Fail(st);
    }
    camera_frame = er.String("child_frame_id", 128);
    if (const json* tf = er.Object("transform", true)) {
      ObjectReader tr(*tf, pointer + "/extrinsics/transform");
      const Eigen::Vector3d t = ReadVec3(tr, "translation", true);
      const auto q = ReadQuat(tr, "rotation", true);
      if (core::Status st = tr.Finish(); !st.ok()) er.Fail(st);
      f.extrinsics.body_T_cam.setIdentity();
      if (q) f.extrinsics.body_T_cam.linear() = q->toRotationMatrix();
      f.extrinsics.body_T_cam.translation() = t;
    }
    if (core::Status st = er.Finish(); !st.ok()) r.Fail(st);
    if (r.ok() && body_frame == camera_frame) {
      r.Fail(InvalidArgument("body and camera frames must differ", pointer + "/extrinsics/child_frame_id"));
    }
  }

  if (const json* odom = r.Object("odometry", false)) {
    ObjectReader orr(*odom, pointer + "/odometry");
    if (const json* pose = orr.Object("pose", true)) {
      ObjectReader pr(*pose, pointer + "/odometry/pose");
      const Eigen::Vector3d p = ReadVec3(pr, "position", true);
      const auto q = ReadQuat(pr, "orientation", true);
      if (core::Status st = pr.Finish(); !st.ok()) orr.Fail(st);
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      if (q) T.linear() = q->toRotationMatrix();
      T.translation() = p;
      f.odom_T_body = T;
    }
    if (core::Status st = orr.Finish(); !st.ok()) r.Fail(st);
  }

  if (const json* dets = r.Object("detections", true)) {
    ObjectReader dr(*dets, pointer + "/detections");
    if (const json* header = dr.Object("header", true)) {
      ObjectReader hr(*header, pointer + "/detections/header");
      const std::string frame_id = hr.String("frame_id", 128);
      ReadStamp(hr, "stamp", false);
      if (core::Status st = hr.Finish(); !st.ok()) dr.Fail(st);
      if (dr.ok()) {
        if (frame_id == body_frame) f.detections_frame = core::SensorFrame::kBody;
        else if (frame_id == camera_frame) f.detections_frame = core::SensorFrame::kCamera;
        else dr.Fail(InvalidArgument("frame_id must name the body (" + body_frame + ") or the camera (" + camera_frame +
                                         ") frame of the extrinsics",
                                     pointer + "/detections/header/frame_id"));
      }
    }
    if (const json* list = dr.Array("detections", true, kMaxDetectionsPerFrame)) {
      f.detections.resize(list->size());
      for (std::size_t i = 0; i < list->size() && dr.ok(); ++i) {
        ReadDetection((*list)[i], pointer + "/detections/detections/" + std::to_string(i), f, &f.detections[i], dr);
      }
    }
    if (core::Status st = dr.Finish(); !st.ok()) r.Fail(st);
  }
  OLTSM_RETURN_IF_ERROR(r.Finish());
  if (core::Status st = core::ValidateFrame(f, settings); !st.ok()) return st.WithFieldPrefix(pointer);
  return f;
}

core::Result<std::vector<core::Frame>> FramesFromBody(const json& body, const core::MapSettings& settings) {
  std::vector<core::Frame> frames;
  if (body.is_object() && body.contains("frames")) {
    if (body.size() != 1) {
      for (auto it = body.begin(); it != body.end(); ++it) {
        if (it.key() != "frames") return InvalidArgument("unknown field", "/" + it.key());
      }
    }
    const json& list = body["frames"];
    if (!list.is_array()) return InvalidArgument("must be an array", "/frames");
    if (list.empty()) return InvalidArgument("at least one frame is required", "/frames");
    if (list.size() > kMaxFramesPerBatch) {
      return InvalidArgument("more than " + std::to_string(kMaxFramesPerBatch) + " frames", "/frames");
    }
    for (std::size_t i = 0; i < list.size(); ++i) {
      auto f = FrameFromJson(list[i], "/frames/" + std::to_string(i), settings);
      if (!f.ok()) return f.status();
      frames.push_back(std::move(*f));
    }
    return frames;
  }
  auto f = FrameFromJson(body, "", settings);
  if (!f.ok()) return f.status();
  frames.push_back(std::move(*f));
  return frames;
}

}  // namespace oltsm::api
