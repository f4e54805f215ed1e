#include "clients/oltsm/perceive.h"

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <iostream>

#include "clients/dataset/wire_json.h"
#include "clients/oltsm/commands.h"
#include "clients/perception/perception.h"
#include "core/frame.h"
#include "core/map_settings.h"

namespace oltsm::tool {
namespace {

// body_T_cam of an optical camera at the body origin looking along body x:
// body x = cam z, body y = −cam x, body z = −cam y.
Eigen::Isometry3d OpticalAtOrigin() {
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  return T;
}

core::Result<Eigen::Isometry3d> ExtrinsicsFrom(const std::vector<double>& v) {
  if (v.empty()) return OpticalAtOrigin();
  if (v.size() != 7) return core::InvalidArgument("--extrinsics needs 7 numbers: tx,ty,tz,qx,qy,qz,qw", "--extrinsics");
  const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  if (std::abs(q.norm() - 1.0) > 1e-3) return core::InvalidArgument("--extrinsics quaternion must have unit norm", "--extrinsics");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return T;
}

}  // namespace

core::Result<std::vector<std::string>> PerceiveFrames(const PerceiveArgs& args, std::vector<std::string>* warnings) {
  using core::InvalidArgument;
  if (args.robot.empty()) return InvalidArgument("--robot is required", "--robot");
  if (args.depth.empty() || args.depth.size() != args.detections.size()) {
    return InvalidArgument("give one --detections per --depth (got " + std::to_string(args.depth.size()) + " and " +
                               std::to_string(args.detections.size()) + ")",
                           "--detections");
  }
  if (!args.images.empty() && args.images.size() != args.depth.size()) {
    return InvalidArgument("give no --image or one per --depth", "--image");
  }
  if (args.headings.size() != 1 && args.headings.size() != args.depth.size()) {
    return InvalidArgument("give one --heading for all frames or one per --depth", "--heading");
  }
  for (const double h : args.headings) {
    if (!std::isfinite(h)) return InvalidArgument("--heading must be finite", "--heading");
  }
  auto camera = perception::LoadCameraModel(args.camera);
  if (!camera.ok()) return camera.status();
  auto body_T_cam = ExtrinsicsFrom(args.extrinsics);
  if (!body_T_cam.ok()) return body_T_cam.status();

  perception::PerceptionSettings settings;
  if (args.baseline_m > 0.0) {
    camera->baseline_m = args.baseline_m;
  }
  if (args.disparity_sigma_px > 0.0) settings.stereo.disparity_sigma_px = args.disparity_sigma_px;
  perception::DetectionsOptions det_options;
  det_options.image_id = args.image_id;

  dataset::WireNames names;
  names.body_frame = args.body_frame;
  names.camera_frame = !args.camera_frame.empty() ? args.camera_frame
                                                  : (!camera->frame_id.empty() ? camera->frame_id : "camera");
  if (names.camera_frame == names.body_frame) {
    return InvalidArgument("the camera frame and the body frame must differ (" + names.body_frame + ")", "--camera-frame");
  }
  const core::MapSettings map_settings;
  std::vector<std::string> lines;
  for (std::size_t i = 0; i < args.depth.size(); ++i) {
    auto depth = perception::LoadDepthImage(args.depth[i]);
    if (!depth.ok()) return depth.status();
    auto boxes = perception::LoadDetections(args.detections[i], det_options);
    if (!boxes.ok()) return boxes.status();
    std::optional<cv::Mat> bgr;
    if (!args.images.empty()) {
      auto image = perception::LoadColourImage(args.images[i]);
      if (!image.ok()) return image.status();
      bgr = std::move(*image);
    }
    OLTSM_RETURN_IF_ERROR(perception::CheckFrameInputs(*camera, args.camera, *depth, args.depth[i],
                                                       bgr ? &*bgr : nullptr, bgr ? args.images[i] : ""));
    core::Frame frame;
    frame.robot_id = args.robot;
    frame.boot_id = args.boot_id;
    frame.seq = args.seq + static_cast<std::int64_t>(i);
    const double t = args.stamp_s + args.period_s * static_cast<double>(i);
    frame.stamp.sec = static_cast<std::int64_t>(std::floor(t));
    frame.stamp.nanosec = static_cast<std::uint32_t>(std::llround((t - std::floor(t)) * 1e9) % 1000000000);
    frame.attitude.compass_heading_deg = args.headings.size() == 1 ? args.headings[0] : args.headings[i];
    frame.extrinsics.body_T_cam = *body_T_cam;
    frame.detections_frame = core::SensorFrame::kCamera;
    auto objects = perception::PerceiveBoxes(*camera, *depth, bgr ? &*bgr : nullptr, *boxes, settings, args.depth[i]);
    for (std::size_t k = 0; k < objects.size(); ++k) {
      if (!objects[k].ok()) {
        const core::Status& st = objects[k].status();
        // A box without depth is normal on a robot (too close, glass, sky);
        // a box outside the image means the inputs do not belong together.
        if (args.strict || st.code() != core::StatusCode::kFailedPrecondition) return st;
        if (warnings) warnings->push_back("dropped " + st.message());
        continue;
      }
      frame.detections.push_back(perception::ToCoreDetection(*objects[k]));
    }
    if (core::Status st = core::ValidateFrame(frame, map_settings); !st.ok()) {
      return InvalidArgument(args.depth[i] + ": the frame would be refused by the service: " + st.ToString());
    }
    lines.push_back(dataset::EncodeFrame(frame, names));
  }
  return lines;
}

int RunPerceiveCommand(int argc, char** argv) {
  CLI::App app{"oltsm perceive — detector boxes + depth images → frames in the service's shape (JSON Lines)"};
  PerceiveArgs args;
  app.add_option("--camera", args.camera, "calibration: CameraInfo .json or OpenCV/ROS .yaml")->required();
  app.add_option("--depth", args.depth, "depth image per frame (16-bit PNG mm or 32-bit float TIFF/EXR m)")
      ->required();
  app.add_option("--detections", args.detections, "detector output per frame (Ultralytics or COCO results JSON)")
      ->required();
  app.add_option("--image", args.images, "colour image per frame (for the object colour)");
  app.add_option("--heading", args.headings, "compass heading, degrees clockwise from north (one, or one per frame)")
      ->required();
  app.add_option("--robot", args.robot, "robot id")->required();
  app.add_option("--boot-id", args.boot_id, "boot id")->capture_default_str();
  app.add_option("--seq", args.seq, "seq of the first frame")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--stamp", args.stamp_s, "stamp of the first frame, seconds")->check(CLI::NonNegativeNumber);
  app.add_option("--period", args.period_s, "seconds between frames")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--extrinsics", args.extrinsics, "body_T_cam: tx,ty,tz,qx,qy,qz,qw (default: optical camera at the body origin)")
      ->delimiter(',');
  app.add_option("--body-frame", args.body_frame, "body frame id")->capture_default_str();
  app.add_option("--camera-frame", args.camera_frame, "camera frame id (default: the calibration's, else camera)");
  long long image_id = -1;
  app.add_option("--image-id", image_id, "COCO image_id to read from a multi-image results file")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--baseline", args.baseline_m, "stereo baseline, metres (default: the calibration's, else 0.12)")
      ->check(CLI::PositiveNumber);
  app.add_option("--disparity-sigma", args.disparity_sigma_px, "stereo disparity σ, pixels (default 0.1)")
      ->check(CLI::PositiveNumber);
  app.add_flag("--strict", args.strict, "fail on a box without valid depth instead of dropping it");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitUsage;
  }
  if (image_id >= 0) args.image_id = image_id;
  std::vector<std::string> warnings;
  auto lines = PerceiveFrames(args, &warnings);
  for (const std::string& w : warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  if (!lines.ok()) {
    std::fprintf(stderr, "error: %s\n", lines.status().ToString().c_str());
    return kExitRefused;
  }
  for (const std::string& line : *lines) std::cout << line << '\n';
  std::cout.flush();
  return kExitOk;
}

}  // namespace oltsm::tool
