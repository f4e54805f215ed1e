#pragma once
// Builds a localization query (DESIGN §5 "Query") from a window of a robot's
// recent frames: the frames are mapped into a throw-away local map by the
// same Mapper (same frames, association and edge rule as mapping), and the
// query is that local map's component holding the robot at the last frame,
// positions relative to the robot (the query frame M_q: ENU axes, origin at
// the robot at query time).

#include <vector>

#include "core/frame.h"
#include "core/map_settings.h"
#include "core/query_graph.h"
#include "core/status.h"

namespace oltsm::core {

struct FrameWindowQuery {
  QueryGraph query;
  double heading_deg = 0.0;    // compass heading of the last frame
  std::size_t frames_used = 0;
};

// InvalidArgument if the frames are empty, of more than one robot or boot,
// not in increasing seq order, or invalid (ValidateFrame, field prefixed with
// "/frames/<i>"); FailedPrecondition if they produced no object graph (fewer
// than 2 nodes: nothing seen often enough to become a node).
Result<FrameWindowQuery> BuildQueryFromFrames(const std::vector<Frame>& frames, const MapSettings& settings);

}  // namespace oltsm::core
