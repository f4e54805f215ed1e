#pragma once
// `oltsm perceive` (issue 11, docs/PERCEPTION.md): recorded detector output
// plus depth images → frames in the service's wire shape (DESIGN §6, one
// JSON object per line), ready for `oltsm replay` as a session's
// <S>.frames.jsonl. Has its own parser, like `oltsm dataset`.
//
//   oltsm perceive --camera CAM --depth D.png --detections DET.json --heading DEG --robot ID
//                  [--image RGB.png] [--depth D2.png --detections DET2.json ...]

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"

namespace oltsm::tool {

struct PerceiveArgs {
  std::string camera;                    // CameraInfo JSON or calibration YAML
  std::vector<std::string> depth;        // one depth image per frame
  std::vector<std::string> detections;   // one detector output per frame (same count)
  std::vector<std::string> images;       // colour images, none or one per frame
  std::vector<double> headings;          // compass heading (deg), one for all or one per frame
  std::string robot;
  std::string boot_id = "perceive";
  std::int64_t seq = 0;                  // seq of the first frame
  double stamp_s = 0.0;                  // stamp of the first frame, seconds
  double period_s = 0.1;                 // between frames
  // body_T_cam as tx,ty,tz,qx,qy,qz,qw (TransformStamped, header = body);
  // empty: the optical camera at the body origin looking forward.
  std::vector<double> extrinsics;
  std::string body_frame = "base_link";
  std::string camera_frame;              // default: the calibration's frame_id, else "camera"
  std::optional<long long> image_id;     // COCO results holding several images
  double baseline_m = 0.0;               // 0: the calibration's, else the stereo model default
  double disparity_sigma_px = 0.0;       // 0: the stereo model default
  bool strict = false;                   // a box without depth fails the run (default: dropped, warned)
};

// The frames, one wire-shape JSON line each (without newlines), checked by
// core::ValidateFrame. Boxes without valid depth are dropped with a line in
// `warnings` (an error with `strict`). Errors name the input file.
core::Result<std::vector<std::string>> PerceiveFrames(const PerceiveArgs& args, std::vector<std::string>* warnings);

// Parses argv (argv[0] is "perceive"), prints the frames to stdout and the
// warnings to stderr; returns 0 ok, 1 an input was refused, 2 usage.
int RunPerceiveCommand(int argc, char** argv);

}  // namespace oltsm::tool
