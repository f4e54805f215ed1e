#include "clients/eval/frame_decoder.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace oltsm::eval {
namespace {

using nlohmann::json;

// nlohmann throws on a missing key or a wrong type; every access goes through
// these helpers inside the one try block of DecodeFrameJson.
Eigen::Vector3d Vec3(const json& v) { return {v.at("x").get<double>(), v.at("y").get<double>(), v.at("z").get<double>()}; }

Eigen::Quaterniond Quat(const json& v) {
  Eigen::Quaterniond q(v.at("w").get<double>(), v.at("x").get<double>(), v.at("y").get<double>(),
                       v.at("z").get<double>());
  return q.normalized();
}

core::Stamp StampOf(const json& v) {
  core::Stamp s;
  s.sec = v.at("sec").get<std::int64_t>();
  s.nanosec = v.at("nanosec").get<std::uint32_t>();
  return s;
}

Eigen::Isometry3d Pose(const json& translation, const json& rotation) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Quat(rotation).toRotationMatrix();
  T.translation() = Vec3(translation);
  return T;
}

}  // namespace

core::Result<core::Frame> DecodeFrameJson(const json& value, const core::MapSettings& settings) {
  core::Frame f;
  try {
    f.robot_id = value.at("robot_id").get<std::string>();
    f.boot_id = value.at("boot_id").get<std::string>();
    f.seq = value.at("seq").get<std::int64_t>();
    f.stamp = StampOf(value.at("stamp"));
    if (value.contains("compass_heading_deg")) f.attitude.compass_heading_deg = value["compass_heading_deg"].get<double>();
    if (value.contains("orientation")) f.attitude.enu_q_body = Quat(value["orientation"]);
    const json& ext = value.at("extrinsics");
    const std::string body_frame = ext.at("header").at("frame_id").get<std::string>();
    const std::string camera_frame = ext.at("child_frame_id").get<std::string>();
    const json& tf = ext.at("transform");
    f.extrinsics.body_T_cam = Pose(tf.at("translation"), tf.at("rotation"));
    if (value.contains("odometry")) {
      const json& pose = value["odometry"].at("pose");
      f.odom_T_body = Pose(pose.at("position"), pose.at("orientation"));
    }
    const json& dets = value.at("detections");
    const std::string frame_id = dets.at("header").at("frame_id").get<std::string>();
    if (frame_id == body_frame) {
      f.detections_frame = core::SensorFrame::kBody;
    } else if (frame_id == camera_frame) {
      f.detections_frame = core::SensorFrame::kCamera;
    } else {
      return core::InvalidArgument("frame_id names neither the body nor the camera", "/detections/header/frame_id");
    }
    for (const json& d : dets.at("detections")) {
      core::Detection det;
      const json& result = d.at("results").at(0);
      det.class_name = result.at("hypothesis").at("class_id").get<std::string>();
      det.score = result.at("hypothesis").at("score").get<double>();
      det.centre = Vec3(d.at("bbox").at("center").at("position"));
      if (d.at("bbox").contains("size")) det.size = Vec3(d["bbox"]["size"]);
      if (result.contains("pose") && result["pose"].contains("covariance")) {
        const json& cov = result["pose"]["covariance"];
        if (cov.size() != 36) return core::InvalidArgument("covariance must have 36 numbers", "/detections");
        Eigen::Matrix3d c;
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) c(i, j) = cov.at(static_cast<std::size_t>(i * 6 + j)).get<double>();
        det.covariance = c;
      }
      det.colour = d.value("colour", "");
      f.detections.push_back(std::move(det));
    }
  } catch (const json::exception& e) {
    return core::InvalidArgument(std::string("malformed frame: ") + e.what());
  }
  if (core::Status st = core::ValidateFrame(f, settings); !st.ok()) return st;
  return f;
}

core::Result<core::Frame> DecodeFrame(const std::string& line, const core::MapSettings& settings) {
  json value = json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) return core::InvalidArgument("frame is not valid JSON");
  return DecodeFrameJson(value, settings);
}

}  // namespace oltsm::eval
