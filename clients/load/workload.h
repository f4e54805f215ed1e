#pragma once
// The load client's workload (docs/LOAD.md): request bodies built before a
// run starts, so that sending costs only a write. Each simulated robot walks
// its own stretch of a generated session (oltsm-dataset frames files, the
// server's wire shape), under its own robot id and boot id, seq from 1.

#include <cstddef>
#include <string>
#include <vector>

#include "core/status.h"

namespace oltsm::load {

struct WorkloadOptions {
  std::vector<std::string> frames_files;  // <S>.frames.jsonl; robots are dealt over them
  std::size_t robots = 1;
  std::size_t frames_per_robot = 0;       // bodies to build per robot
  std::string robot_prefix = "load-";     // robot k is robot_prefix + k
  std::string boot_suffix = "b0";         // boot id = robot id + "-" + boot_suffix (+ "-wN" after a wrap)
};

// One robot's frames, in send order: each a complete one-frame JSON body.
struct RobotWork {
  std::string robot_id;
  std::vector<std::string> bodies;
};

// Robot k uses frames file k mod F, starting at an even share of that file
// (robots sharing a file start (its length / sharers) frames apart), so
// trajectories are distinct; reaching the end it wraps to the start under a
// new boot id (a new session). robot_id, boot_id and seq are rewritten;
// stamps, detections and headings are the file's. InvalidArgument when a
// file cannot be read or holds no frame.
[[nodiscard]] core::Result<std::vector<RobotWork>> BuildRobotWork(const WorkloadOptions& options);

// Localization request bodies from a frames file: windows of every
// `stride`-th frame of the last `span` frames, ending every `every` frames,
// shrunk from the oldest until the body is ≤ `max_bytes`; robot_id set to
// `robot_id` (a fresh robot: localize writes nothing). At most `count`.
[[nodiscard]] core::Result<std::vector<std::string>> BuildLocalizeBodies(const std::string& frames_file,
                                                                         std::size_t count, std::size_t span,
                                                                         std::size_t stride, std::size_t every,
                                                                         std::size_t max_bytes,
                                                                         const std::string& robot_id);

}  // namespace oltsm::load
