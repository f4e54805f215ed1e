#pragma once
// Answers as JSON: a frame's mapping result, a robot's pose, a localization
// answer (DESIGN §5 "Answer", §6). Poses are geometry_msgs shapes:
// PoseWithCovarianceStamped in the component frame oltsm/<map>/c<component>.

#include <nlohmann/json_fwd.hpp>
#include <string>

#include "api/map_runtime.h"
#include "core/graph.h"
#include "core/map_settings.h"
#include "core/place_recognizer.h"
#include "core/session.h"

namespace oltsm::api {

// "oltsm/<map>/c<component>".
std::string ComponentFrameId(const std::string& map, core::ComponentId component);

nlohmann::json RobotPoseToJson(const core::RobotPose& pose, const std::string& map);
nlohmann::json FrameOutcomeToJson(const FrameOutcome& outcome, const std::string& map);
nlohmann::json LocalizationToJson(const core::LocalizationResult& result, const std::string& map,
                                  const core::Graph& graph);
nlohmann::json NodeToJson(const core::Node& node, const core::MapSettings& settings, const core::Graph& graph);
nlohmann::json EdgeToJson(const core::Edge& edge);
// With `frames` placing the pose's anchor (core/layout.h PlaceInFrames: its
// own position, or through its edges to nodes they hold), the pose is placed
// in them (the anchor's position plus anchor_p_robot; "layout_revision" says
// which); otherwise it is the mapper's incremental layout (layout_version).
nlohmann::json RobotViewToJson(const RobotView& robot, const std::string& map,
                               const core::Graph* graph = nullptr, const core::ComponentFrames* frames = nullptr);

}  // namespace oltsm::api
