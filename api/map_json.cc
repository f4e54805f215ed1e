#include "api/map_json.h"

#include <nlohmann/json.hpp>

#include "api/json_util.h"

namespace oltsm::api {

using nlohmann::json;

core::Result<core::MapSettings> MapSettingsFromJson(const json& body) {
  core::MapSettings s;
  ObjectReader r(body, "");
  s.name = r.String("name", 63);
  if (r.Has("landmark_classes")) {
    s.landmark_classes = r.StringArray("landmark_classes", true, 1000);
  } else {
    r.Accept("landmark_classes");
    s.landmark_classes = core::DefaultLandmarkClasses();
  }
  if (r.Has("dynamic_classes")) {
    s.dynamic_classes = r.StringArray("dynamic_classes", true, 1000);
  } else {
    r.Accept("dynamic_classes");
    s.dynamic_classes = {"person"};
  }
  if (const json* aliases = r.Object("aliases", false)) {
    if (aliases->size() > 1000) r.Fail(core::InvalidArgument("more than 1000 aliases", "/aliases"));
    for (auto it = aliases->begin(); it != aliases->end() && r.ok(); ++it) {
      if (!it->is_string()) {
        r.Fail(core::InvalidArgument("must be a string", "/aliases/" + it.key()));
        break;
      }
      s.aliases[it.key()] = it->get<std::string>();
    }
  }
  if (const json* t = r.Object("thresholds", false)) {
    ObjectReader tr(*t, "/thresholds");
    core::MappingThresholds& th = s.thresholds;
    th.min_score = tr.OptNumber("min_score").value_or(th.min_score);
    th.min_range_m = tr.OptNumber("min_range_m").value_or(th.min_range_m);
    th.max_range_m = tr.OptNumber("max_range_m").value_or(th.max_range_m);
    th.promote_frames = static_cast<int>(tr.OptInt("promote_frames", 1, 100).value_or(th.promote_frames));
    th.promote_span_s = tr.OptNumber("promote_span_s").value_or(th.promote_span_s);
    th.knn = static_cast<int>(tr.OptInt("knn", 1, 32).value_or(th.knn));
    th.edge_max_range_m = tr.OptNumber("edge_max_range_m").value_or(th.edge_max_range_m);
    th.v_max_mps = tr.OptNumber("v_max_mps").value_or(th.v_max_mps);
    th.lost_after_frames = static_cast<int>(tr.OptInt("lost_after_frames", 1, 10000).value_or(th.lost_after_frames));
    th.lost_after_s = tr.OptNumber("lost_after_s").value_or(th.lost_after_s);
    th.loop_closure_every =
        static_cast<int>(tr.OptInt("loop_closure_every", 1, 100000).value_or(th.loop_closure_every));
    th.retire_belief = tr.OptNumber("retire_belief").value_or(th.retire_belief);
    if (core::Status st = tr.Finish(); !st.ok()) r.Fail(st);
  }
  if (auto north = r.OptString("north_reference", 16)) {
    if (*north == "magnetic") s.north_reference = core::NorthReference::kMagnetic;
    else if (*north == "true") s.north_reference = core::NorthReference::kTrue;
    else r.Fail(core::InvalidArgument("must be \"magnetic\" or \"true\"", "/north_reference"));
  }
  if (const json* g = r.Object("geo_anchor", false)) {
    ObjectReader gr(*g, "/geo_anchor");
    core::GeoAnchor a;
    a.node = core::NodeId{gr.Int("node", 1, INT64_MAX)};
    a.lat_deg = gr.Number("lat");
    a.lon_deg = gr.Number("lon");
    a.declination_deg = gr.OptNumber("declination").value_or(0.0);
    if (core::Status st = gr.Finish(); !st.ok()) r.Fail(st);
    s.geo_anchor = a;
  }
  OLTSM_RETURN_IF_ERROR(r.Finish());
  OLTSM_RETURN_IF_ERROR(core::ValidateMapSettings(s));
  return s;
}

json MapSettingsToJson(const core::MapSettings& s) {
  const core::MappingThresholds& t = s.thresholds;
  json out = {
      {"name", s.name},
      {"landmark_classes", s.landmark_classes},
      {"dynamic_classes", s.dynamic_classes},
      {"aliases", s.aliases},
      {"north_reference", s.north_reference == core::NorthReference::kTrue ? "true" : "magnetic"},
      {"thresholds",
       {{"min_score", t.min_score},
        {"min_range_m", t.min_range_m},
        {"max_range_m", t.max_range_m},
        {"promote_frames", t.promote_frames},
        {"promote_span_s", t.promote_span_s},
        {"knn", t.knn},
        {"edge_max_range_m", t.edge_max_range_m},
        {"v_max_mps", t.v_max_mps},
        {"lost_after_frames", t.lost_after_frames},
        {"lost_after_s", t.lost_after_s},
        {"loop_closure_every", t.loop_closure_every},
        {"retire_belief", t.retire_belief}}},
  };
  if (s.geo_anchor) {
    out["geo_anchor"] = {{"node", s.geo_anchor->node.value},
                         {"lat", s.geo_anchor->lat_deg},
                         {"lon", s.geo_anchor->lon_deg},
                         {"declination", s.geo_anchor->declination_deg}};
  }
  return out;
}

}  // namespace oltsm::api
