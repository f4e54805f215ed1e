#include "core/map_settings.h"

#include <algorithm>
#include <cmath>
#include <set>

namespace oltsm::core {

ClassId MapSettings::Classify(const std::string& detector_class) const {
  std::string name = detector_class;
  if (auto it = aliases.find(name); it != aliases.end()) name = it->second;
  for (std::size_t i = 0; i < landmark_classes.size(); ++i) {
    if (landmark_classes[i] == name) return ClassId{static_cast<std::int32_t>(i)};
  }
  return ClassId{};
}

bool MapSettings::IsDynamic(const std::string& detector_class) const {
  return std::find(dynamic_classes.begin(), dynamic_classes.end(), detector_class) !=
         dynamic_classes.end();
}

bool IsValidMapName(const std::string& name) {
  if (name.empty() || name.size() > 63) return false;
  auto alnum = [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9'); };
  if (!alnum(name[0])) return false;
  return std::all_of(name.begin(), name.end(), [&](char c) { return alnum(c) || c == '_' || c == '-'; });
}

namespace {
bool IsValidClassName(const std::string& c) {
  if (c.empty() || c.size() > 64) return false;
  return std::all_of(c.begin(), c.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' ||
           ch == '-' || ch == ' ' || ch == '.';
  });
}
}  // namespace

Status ValidateMapSettings(const MapSettings& s) {
  if (!IsValidMapName(s.name)) {
    return InvalidArgument("map name must match [a-z0-9][a-z0-9_-]{0,62}", "/name");
  }
  if (s.landmark_classes.empty()) return InvalidArgument("at least one landmark class is required", "/landmark_classes");
  if (s.landmark_classes.size() > 1000) {
    return InvalidArgument("at most 1000 landmark classes", "/landmark_classes");
  }
  std::set<std::string> seen;
  for (std::size_t i = 0; i < s.landmark_classes.size(); ++i) {
    const std::string field = "/landmark_classes/" + std::to_string(i);
    if (!IsValidClassName(s.landmark_classes[i])) return InvalidArgument("invalid class name", field);
    if (!seen.insert(s.landmark_classes[i]).second) return InvalidArgument("duplicate class", field);
  }
  for (std::size_t i = 0; i < s.dynamic_classes.size(); ++i) {
    const std::string field = "/dynamic_classes/" + std::to_string(i);
    if (!IsValidClassName(s.dynamic_classes[i])) return InvalidArgument("invalid class name", field);
    if (seen.count(s.dynamic_classes[i])) return InvalidArgument("class is both landmark and dynamic", field);
  }
  for (const auto& [from, to] : s.aliases) {
    const std::string field = "/aliases/" + from;
    if (!IsValidClassName(from)) return InvalidArgument("invalid alias name", field);
    if (!seen.count(to)) return InvalidArgument("alias target is not a landmark class", field);
  }
  const MappingThresholds& t = s.thresholds;
  auto finite_in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  if (!finite_in(t.min_score, 0, 1)) return InvalidArgument("must be in [0, 1]", "/thresholds/min_score");
  if (!finite_in(t.min_range_m, 0, 1000)) return InvalidArgument("must be in [0, 1000]", "/thresholds/min_range_m");
  if (!finite_in(t.max_range_m, t.min_range_m, 1000)) {
    return InvalidArgument("must be in [min_range_m, 1000]", "/thresholds/max_range_m");
  }
  if (t.promote_frames < 1 || t.promote_frames > 100) {
    return InvalidArgument("must be in [1, 100]", "/thresholds/promote_frames");
  }
  if (!finite_in(t.promote_span_s, 0, 60)) return InvalidArgument("must be in [0, 60]", "/thresholds/promote_span_s");
  if (t.knn < 1 || t.knn > 32) return InvalidArgument("must be in [1, 32]", "/thresholds/knn");
  if (!finite_in(t.edge_max_range_m, 0.1, 100)) {
    return InvalidArgument("must be in [0.1, 100]", "/thresholds/edge_max_range_m");
  }
  if (!finite_in(t.v_max_mps, 0.01, 50)) return InvalidArgument("must be in [0.01, 50]", "/thresholds/v_max_mps");
  if (t.lost_after_frames < 1 || t.lost_after_frames > 10000) {
    return InvalidArgument("must be in [1, 10000]", "/thresholds/lost_after_frames");
  }
  if (!finite_in(t.lost_after_s, 0.1, 3600)) return InvalidArgument("must be in [0.1, 3600]", "/thresholds/lost_after_s");
  if (t.loop_closure_every < 1 || t.loop_closure_every > 100000) {
    return InvalidArgument("must be in [1, 100000]", "/thresholds/loop_closure_every");
  }
  if (!finite_in(t.retire_belief, 0, 1)) return InvalidArgument("must be in [0, 1]", "/thresholds/retire_belief");
  if (s.geo_anchor) {
    const GeoAnchor& g = *s.geo_anchor;
    if (!g.node.valid()) return InvalidArgument("must be a node id > 0", "/geo_anchor/node");
    if (!finite_in(g.lat_deg, -90, 90)) return InvalidArgument("must be in [-90, 90]", "/geo_anchor/lat");
    if (!finite_in(g.lon_deg, -180, 180)) return InvalidArgument("must be in [-180, 180]", "/geo_anchor/lon");
    if (!finite_in(g.declination_deg, -180, 180)) {
      return InvalidArgument("must be in [-180, 180]", "/geo_anchor/declination");
    }
  }
  return Status::Ok();
}

std::vector<std::string> DefaultLandmarkClasses() {
  return {"door", "fire_hydrant", "sign", "billboard", "pillar",
          "chair", "table",        "trash_can", "fire_extinguisher", "plant"};
}

}  // namespace oltsm::core
