#pragma once
// What the store writes: a robot's row, a component's layout version, and
// the batch of final rows one frame (or one import, one merge) changed.

#include <cstdint>
#include <string>
#include <vector>

#include "core/graph_delta.h"
#include "core/ids.h"

namespace oltsm::storage {

// A robot's row: what makes frames idempotent on (robot, boot_id, seq).
struct RobotRecord {
  std::string robot_id;
  std::string boot_id;
  std::int64_t last_seq = -1;  // last committed seq of boot_id; -1 = none
  int session_state = 0;       // the API's session state enum, stored as is
  core::Stamp last_seen;
  std::string pose_json;       // opaque text the API writes ("" = none)
};

// A component's published layout version (DESIGN §1: every published layout
// has a version; versions keep growing across restarts). Positions are
// derived from the edges and not stored.
struct LayoutRecord {
  core::ComponentId component;
  std::int64_t version = 0;
};

// What one frame (or one import, one merge) wrote. Rows are final values
// (upserts), so applying a batch twice gives the same file.
struct WriteBatch {
  core::GraphDelta delta;
  std::vector<RobotRecord> robots;        // robots whose row changes (upsert)
  std::vector<std::string> new_classes;   // appended to the class table, in order
  std::vector<LayoutRecord> layouts;      // components whose layout version changes
  std::vector<core::ComponentId> removed_layouts;  // components merged away
};

}  // namespace oltsm::storage
