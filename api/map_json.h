#pragma once
// JSON ⇄ map settings (POST /v1/maps body, GET /v1/maps/{map} answer).
// Free functions, as Spark-DSG keeps its codecs.

#include <nlohmann/json_fwd.hpp>

#include "core/map_settings.h"
#include "core/status.h"

namespace oltsm::api {

// Decodes a create-map body strictly:
// {"name", "landmark_classes"?: [..] (default: the paper's ten),
//  "dynamic_classes"?: [..] (default ["person"]), "aliases"?: {detector: class},
//  "thresholds"?: {...}, "north_reference"?: "magnetic"|"true",
//  "geo_anchor"?: {"node", "lat", "lon", "declination"}}.
// InvalidArgument naming the field on any fault, unknown fields included.
core::Result<core::MapSettings> MapSettingsFromJson(const nlohmann::json& body);

nlohmann::json MapSettingsToJson(const core::MapSettings& settings);

}  // namespace oltsm::api
