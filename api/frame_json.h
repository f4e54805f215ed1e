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
#include <optional>
#include <string>
#include <string_view>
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

// The frame path (POST /maps/{map}/frames, the robot stream): the same
// decoding from the body's text, parsed with simdjson instead of into
// nlohmann's DOM (a tenth of the time: docs/PERFORMANCE.md). Faults are
// those of ParseJsonBody + FramesFromBody, with one more: a field given
// twice is refused ("duplicate field"; nlohmann's DOM keeps the
// last). A body simdjson refuses goes to nlohmann, which names the byte of a
// syntax error or decodes the few documents only it accepts. `*batch` tells
// whether the body was {"frames": [...]}.
core::Result<std::vector<core::Frame>> FramesFromText(std::string_view text, const core::MapSettings& settings,
                                                      bool* batch);

// One robot-stream message: a frame object, decoded as FramesFromText does,
// and what the stream answers with even when it does not decode.
struct FrameMessage {
  bool is_object = false;               // false: not a JSON object (status says why)
  std::optional<std::string> robot_id;  // the "robot_id" member, when a string
  std::optional<std::int64_t> seq;      // the "seq" member, when an int64
  core::Status status;                  // why the frame did not decode
  core::Frame frame;                    // when status is ok
};
FrameMessage FrameMessageFromText(std::string_view text, const core::MapSettings& settings);

}  // namespace oltsm::api
