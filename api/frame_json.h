#pragma once
// JSON → core::Frame: the ROS 2 wire shapes of DESIGN §6 (vision_msgs 4.x
// Detection3DArray, compass heading or Imu-style orientation,
// geometry_msgs/TransformStamped extrinsics, {sec, nanosec} stamps), decoded
// strictly. The wire message is not the domain model: this is the adapter.
//
// {"robot_id", "boot_id", "seq", "stamp": {"sec", "nanosec"},
//  "compass_heading_deg"?, "orientation"?: {"x","y","z","w"},
//  "extrinsics": {"header": {"frame_id": BODY}, "child_frame_id": CAMERA,
//                 "transform": {"translation": {x,y,z}, "rotation": {x,y,z,w}}},
//  "odometry"?: {"pose": {"position": {x,y,z}, "orientation": {x,y,z,w}}},
//  "detections": {"header": {"stamp"?, "frame_id": BODY|CAMERA},
//                 "detections": [{"results": [{"hypothesis": {"class_id", "score"},
//                                              "pose"?: {"pose"?: {...}, "covariance"?: [36]}}],
//                                 "bbox": {"center": {"position": {x,y,z}, "orientation"?},
//                                          "size"?: {x,y,z}},
//                                 "id"?, "colour"?}]}}

#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "core/frame.h"
#include "core/map_settings.h"
#include "core/status.h"

namespace oltsm::api {

inline constexpr std::size_t kMaxDetectionsPerFrame = 256;
inline constexpr std::size_t kMaxFramesPerBatch = 64;

// Decodes one frame at JSON pointer `pointer` ("" for a lone frame,
// "/frames/3" inside a batch), then validates it against the map
// (core::ValidateFrame). InvalidArgument naming the field on any fault.
core::Result<core::Frame> FrameFromJson(const nlohmann::json& value, const std::string& pointer,
                                        const core::MapSettings& settings);

// A frames body: one frame object, or {"frames": [ ... ]} (validated whole:
// the first invalid frame fails everything, naming its index).
core::Result<std::vector<core::Frame>> FramesFromBody(const nlohmann::json& body, const core::MapSettings& settings);

}  // namespace oltsm::api
