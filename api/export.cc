#include "api/export.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <deque>
#include <numbers>
#include <nlohmann/json.hpp>
#include <set>
#include <unordered_set>

#include "api/json_util.h"
#include "api/map_json.h"
#include "api/result_json.h"
#include "core/edge_rule.h"
#include "core/layout.h"

namespace oltsm::api {

using nlohmann::json;

std::string ShortestNumber(double v) {
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  if (ec != std::errc()) return "0";
  return std::string(buf, end);
}

namespace {


const char* StateName(core::NodeState s) { return s == core::NodeState::kActive ? "active" : "retired"; }

// Positions rounded to 1 nm: the solver's last bits depend on the order its
// edges were inserted, which a restart may change; the export should not.
double RoundNm(double v) { return std::round(v * 1e9) / 1e9; }


std::string XmlEscape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default:
        // XML 1.0 refuses most control characters even escaped.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n' && c != '\r') out += ' ';
        else out += c;
    }
  }
  return out;
}

std::string ClassName(const core::MapSettings& settings, core::ClassId id) {
  const auto k = static_cast<std::size_t>(id.value);
  return k < settings.landmark_classes.size() ? settings.landmark_classes[k] : std::string("?");
}

core::Status CheckInput(const ExportInput& in) {
  if (!in.settings || !in.graph) return core::Internal("export input without settings or graph");
  return core::Status::Ok();
}

}  // namespace

Placements PlaceComponents(const core::ComponentFrames& frames) {
  Placements out;
  out.reserve(frames.component.size());
  for (const auto& [n, c] : frames.component) {
    auto it = frames.positions.find(n);
    const Eigen::Vector3d p = it == frames.positions.end() ? Eigen::Vector3d::Zero() : it->second;
    out[n] = Placement{c, Eigen::Vector3d(RoundNm(p.x()), RoundNm(p.y()), RoundNm(p.z()))};
  }
  return out;
}

core::Result<Placements> PlaceComponents(const core::Graph& graph) {
  auto frames = core::SolveComponentFrames(graph);
  if (!frames.ok()) return frames.status();
  return PlaceComponents(*frames);
}

namespace {

// The input's frames when they are of its revision, else a solve now.
core::Result<Placements> PlacementsOf(const ExportInput& in) {
  if (in.frames && in.frames->revision == in.revision) return PlaceComponents(*in.frames);
  return PlaceComponents(*in.graph);
}

}  // namespace

namespace {

// The JSON export written straight into one reserved string. A DOM of a
// 20k-node map (nlohmann's objects are std::maps) cost millions of small
// allocations and, with the dump growing its string, about a second and
// twice the export's size in memory; this writes the same document —
// nlohmann's layout: keys in byte order, no spaces, a double always with a
// '.' or an exponent, NaN and infinities as null — at a fraction of it.
class JsonOut {
 public:
  explicit JsonOut(std::size_t reserve) { s_.reserve(reserve); }
  std::string Take() { return std::move(s_); }

  JsonOut& Raw(std::string_view text) {
    s_ += text;
    return *this;
  }
  // `"key":` (keys are this file's literals: nothing to escape).
  JsonOut& Key(std::string_view key) {
    s_ += '"';
    s_ += key;
    s_ += "\":";
    return *this;
  }
  JsonOut& Int(std::int64_t v) {
    char buf[24];
    auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
    s_.append(buf, ec == std::errc() ? end : buf);
    return *this;
  }
  // The shortest digits that read back as `v` (std::to_chars), placed as
  // nlohmann places them: fixed notation while the decimal point falls
  // within 15 digits of the first (and no more than 3 zeros follow "0."),
  // else d.ddde±XX.
  JsonOut& Double(double v) {
    if (!std::isfinite(v)) return Raw("null");
    char sci[40];
    auto [end, ec] = std::to_chars(sci, sci + sizeof sci, v, std::chars_format::scientific);
    if (ec != std::errc()) return Raw("null");
    const std::string_view text(sci, static_cast<std::size_t>(end - sci));
    std::size_t i = 0;
    if (text[0] == '-') {
      s_ += '-';
      i = 1;
    }
    const std::size_t e = text.find('e');
    char digit_buf[24];  // at most 17 significant digits
    std::size_t n_digits = 0;
    for (std::size_t k = i; k < e; ++k) {
      if (text[k] != '.') digit_buf[n_digits++] = text[k];
    }
    const std::string_view digits(digit_buf, n_digits);
    int exp10 = 0;
    std::from_chars(text.data() + e + 1 + (text[e + 1] == '+'), text.data() + text.size(), exp10);
    // v = 0.d₁d₂…dₙ × 10^point
    const int n = static_cast<int>(digits.size());
    const int point = exp10 + 1;
    if (0 < point && point <= 15) {
      if (point >= n) {
        s_ += digits;
        s_.append(static_cast<std::size_t>(point - n), '0');
        s_ += ".0";
      } else {
        s_.append(digits, 0, static_cast<std::size_t>(point));
        s_ += '.';
        s_.append(digits, static_cast<std::size_t>(point));
      }
    } else if (-4 < point && point <= 0) {
      s_ += "0.";
      s_.append(static_cast<std::size_t>(-point), '0');
      s_ += digits;
    } else {
      s_ += digits[0];
      if (n > 1) {
        s_ += '.';
        s_.append(digits, 1);
      }
      const int x = point - 1;
      s_ += x < 0 ? "e-" : "e+";
      const int ax = x < 0 ? -x : x;
      if (ax < 10) s_ += '0';
      Int(ax);
    }
    return *this;
  }
  // A JSON string as nlohmann writes one (api/json_util.h).
  JsonOut& Str(std::string_view v) {
    AppendJsonString(s_, v);
    return *this;
  }

 private:
  std::string s_;
};

void WriteSeen(JsonOut& o, const core::Stamp& t, const std::string& robot) {
  o.Raw("{").Key("nanosec").Int(t.nanosec).Raw(",").Key("robot").Str(robot).Raw(",").Key("sec").Int(t.sec).Raw("}");
}

void WriteVector(JsonOut& o, const Eigen::Vector3d& v) {
  o.Raw("{").Key("x").Double(v.x()).Raw(",").Key("y").Double(v.y()).Raw(",").Key("z").Double(v.z()).Raw("}");
}

}  // namespace

core::Result<std::string> ExportJson(const ExportInput& in) {
  OLTSM_RETURN_IF_ERROR(CheckInput(in));
  const core::Graph& g = *in.graph;
  const core::MapSettings& settings = *in.settings;
  auto placements = PlacementsOf(in);
  if (!placements.ok()) return placements.status();

  // About 700 bytes an edge and 450 a node on the campus map.
  JsonOut o(512 * g.node_count() + 768 * g.edge_count() + 4096);
  std::map<std::int64_t, std::int64_t> component_sizes;
  for (core::NodeId id : g.NodeIds()) ++component_sizes[placements->at(id).component.value];

  o.Raw("{").Key("aliases").Raw("[");
  bool first = true;
  for (std::int64_t id = 1; id <= g.max_id().value; ++id) {
    const core::NodeId nid{id};
    if (!g.IsAlias(nid)) continue;
    o.Raw(first ? "{" : ",{").Key("alias").Int(id).Raw(",").Key("survivor").Int(g.Resolve(nid).value).Raw("}");
    first = false;
  }
  o.Raw("],").Key("classes").Raw(json(settings.landmark_classes).dump()).Raw(",").Key("components").Raw("[");
  first = true;
  for (const auto& [c, size] : component_sizes) {
    o.Raw(first ? "{" : ",{").Key("frame_id").Str(ComponentFrameId(settings.name, core::ComponentId{c}));
    o.Raw(",").Key("id").Int(c).Raw(",").Key("nodes").Int(size).Raw("}");
    first = false;
  }
  o.Raw("],").Key("edges").Raw("[");
  first = true;
  for (const core::Edge& e : g.Edges()) {
    o.Raw(first ? "{" : ",{").Key("covariance").Raw("[");
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        if (r + c > 0) o.Raw(",");
        o.Double(e.cov(r, c));
      }
    }
    o.Raw("],").Key("d");
    WriteVector(o, e.d);
    o.Raw(",").Key("i").Int(e.i.value).Raw(",").Key("j").Int(e.j.value);
    o.Raw(",").Key("n_obs").Int(e.n_obs).Raw(",").Key("rejected").Int(e.rejected).Raw("}");
    first = false;
  }
  o.Raw("],").Key("format").Str(kExportFormatName).Raw(",").Key("format_version").Int(kExportFormatVersion);
  o.Raw(",").Key("map").Raw(MapSettingsToJson(settings).dump()).Raw(",").Key("nodes").Raw("[");
  first = true;
  for (core::NodeId id : g.NodeIds()) {
    const core::Node& n = *g.FindNode(id);
    const Placement& p = placements->at(id);
    o.Raw(first ? "{" : ",{").Key("class").Str(ClassName(settings, n.class_id));
    o.Raw(",").Key("colour").Str(n.colour).Raw(",").Key("existence_belief").Double(n.existence_belief);
    if (!n.extra_json.empty()) {
      const json extra = json::parse(n.extra_json, nullptr, false);
      if (!extra.is_discarded()) o.Raw(",").Key("extra").Raw(extra.dump());
    }
    o.Raw(",").Key("first_seen");
    WriteSeen(o, n.first_seen, n.first_robot);
    o.Raw(",").Key("id").Int(id.value).Raw(",").Key("last_seen");
    WriteSeen(o, n.last_seen, n.last_robot);
    o.Raw(",").Key("mean_score").Double(n.mean_score).Raw(",").Key("miss_passes").Int(n.miss_passes);
    o.Raw(",").Key("miss_sessions").Int(n.miss_sessions).Raw(",").Key("observations").Int(n.observations);
    o.Raw(",").Key("position").Raw("{").Key("component").Int(p.component.value);
    o.Raw(",").Key("frame_id").Str(ComponentFrameId(settings.name, p.component));
    o.Raw(",").Key("x").Double(p.position.x()).Raw(",").Key("y").Double(p.position.y());
    o.Raw(",").Key("z").Double(p.position.z()).Raw("}");
    o.Raw(",").Key("state").Str(StateName(n.state)).Raw("}");
    first = false;
  }
  o.Raw("],").Key("revision").Int(in.revision).Raw("}");
  return o.Take();
}

core::Result<std::string> ExportGraphMl(const ExportInput& in) {
  OLTSM_RETURN_IF_ERROR(CheckInput(in));
  const core::Graph& g = *in.graph;
  const core::MapSettings& settings = *in.settings;
  auto placements = PlacementsOf(in);
  if (!placements.ok()) return placements.status();
  std::string x;
  x.reserve(256 * (g.node_count() + g.edge_count()) + 2048);
  x += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  x += "<graphml xmlns=\"http://graphml.graphdrawing.org/xmlns\" "
       "xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
       "xsi:schemaLocation=\"http://graphml.graphdrawing.org/xmlns "
       "http://graphml.graphdrawing.org/xmlns/1.0/graphml.xsd\">\n";
  struct Key {
    const char* id;
    const char* domain;
    const char* type;
  };
  const Key keys[] = {
      {"class", "node", "string"},  {"state", "node", "string"}, {"colour", "node", "string"},
      {"component", "node", "long"}, {"frame_id", "node", "string"}, {"x", "node", "double"},
      {"y", "node", "double"},      {"z", "node", "double"},     {"observations", "node", "long"},
      {"dx", "edge", "double"},     {"dy", "edge", "double"},    {"dz", "edge", "double"},
      {"n_obs", "edge", "long"},
  };
  for (const Key& k : keys) {
    x += "  <key id=\"";
    x += k.id;
    x += "\" for=\"";
    x += k.domain;
    x += "\" attr.name=\"";
    x += k.id;
    x += "\" attr.type=\"";
    x += k.type;
    x += "\"/>\n";
  }
  x += "  <graph id=\"" + XmlEscape(settings.name) + "\" edgedefault=\"directed\">\n";
  x += "    <desc>OLTSM map " + XmlEscape(settings.name) + " revision " + std::to_string(in.revision) +
       "; an edge i -&gt; j carries d = p_j - p_i (metres, ENU)</desc>\n";
  auto data = [&x](const char* key, const std::string& value) {
    x += "      <data key=\"";
    x += key;
    x += "\">";
    x += value;
    x += "</data>\n";
  };
  for (core::NodeId id : g.NodeIds()) {
    const core::Node& n = *g.FindNode(id);
    const Placement& p = placements->at(id);
    x += "    <node id=\"n" + std::to_string(id.value) + "\">\n";
    data("class", XmlEscape(ClassName(settings, n.class_id)));
    data("state", StateName(n.state));
    data("colour", XmlEscape(n.colour));
    data("component", std::to_string(p.component.value));
    data("frame_id", XmlEscape(ComponentFrameId(settings.name, p.component)));
    data("x", ShortestNumber(p.position.x()));
    data("y", ShortestNumber(p.position.y()));
    data("z", ShortestNumber(p.position.z()));
    data("observations", std::to_string(n.observations));
    x += "    </node>\n";
  }
  for (const core::Edge& e : g.Edges()) {
    x += "    <edge source=\"n" + std::to_string(e.i.value) + "\" target=\"n" + std::to_string(e.j.value) + "\">\n";
    data("dx", ShortestNumber(e.d.x()));
    data("dy", ShortestNumber(e.d.y()));
    data("dz", ShortestNumber(e.d.z()));
    data("n_obs", std::to_string(e.n_obs));
    x += "    </edge>\n";
  }
  x += "  </graph>\n</graphml>\n";
  return x;
}

core::Result<std::string> ExportGeoJson(const ExportInput& in) {
  OLTSM_RETURN_IF_ERROR(CheckInput(in));
  const core::Graph& g = *in.graph;
  const core::MapSettings& settings = *in.settings;
  if (!settings.geo_anchor) {
    return core::FailedPrecondition(
        "map '" + settings.name +
        "' has no geo_anchor: GeoJSON needs one node fixed to the Earth (settings.geo_anchor: node, lat, lon, "
        "declination); export json or graphml instead");
  }
  const core::GeoAnchor& anchor = *settings.geo_anchor;
  const core::NodeId anchor_id = g.Resolve(anchor.node);
  if (!anchor_id.valid() || !g.FindNode(anchor_id)) {
    return core::FailedPrecondition("the geo_anchor node " + std::to_string(anchor.node.value) +
                                    " is not in map '" + settings.name + "' (yet): nothing can be georeferenced");
  }
  auto placements = PlacementsOf(in);
  if (!placements.ok()) return placements.status();
  const Placement& ap = placements->at(anchor_id);

  // Local tangent plane at the anchor (WGS84). With x east, y north in the
  // map's reference (magnetic unless north_reference is true), the true-north
  // components rotate by the declination D (true bearing = magnetic + D):
  //   e_t = e_m cos D + n_m sin D,   n_t = −e_m sin D + n_m cos D
  // then  lat = lat0 + n_t / R_N,  lon = lon0 + e_t / (R_E cos lat0), with
  //   R_N = a (1 − e²) / (1 − e² sin² lat0)^(3/2),  R_E = a / √(1 − e² sin² lat0).
  constexpr double kA = 6378137.0;
  constexpr double kE2 = 6.69437999014e-3;
  constexpr double kDegPerRad = 180.0 / std::numbers::pi;
  const double lat0 = anchor.lat_deg / kDegPerRad;
  const double s = std::sin(lat0);
  const double w = 1.0 - kE2 * s * s;
  const double r_n = kA * (1.0 - kE2) / (w * std::sqrt(w));
  const double r_e = kA / std::sqrt(w);
  const double cos_lat0 = std::cos(lat0);
  if (cos_lat0 < 1e-6) return core::FailedPrecondition("the geo_anchor is at a pole: longitudes are undefined there");
  const double decl = settings.north_reference == core::NorthReference::kMagnetic ? anchor.declination_deg / kDegPerRad
                                                                                   : 0.0;
  auto lon_lat = [&](JsonOut& o, const Eigen::Vector3d& p) {
    const Eigen::Vector3d rel = p - ap.position;
    const double e_t = rel.x() * std::cos(decl) + rel.y() * std::sin(decl);
    const double n_t = -rel.x() * std::sin(decl) + rel.y() * std::cos(decl);
    o.Raw("[").Double(anchor.lon_deg + e_t / (r_e * cos_lat0) * kDegPerRad).Raw(",");
    o.Double(anchor.lat_deg + n_t / r_n * kDegPerRad).Raw("]");
  };

  // Written as ExportJson is (JsonOut: keys in byte order, no DOM).
  JsonOut o(320 * g.node_count() + 256 * g.edge_count() + 1024);
  o.Raw("{").Key("features").Raw("[");
  bool first = true;
  std::size_t unplaced = 0;
  for (core::NodeId id : g.NodeIds()) {
    const Placement& p = placements->at(id);
    if (p.component != ap.component) {
      ++unplaced;
      continue;
    }
    const core::Node& n = *g.FindNode(id);
    o.Raw(first ? "{" : ",{").Key("geometry").Raw("{").Key("coordinates");
    lon_lat(o, p.position);
    o.Raw(",").Key("type").Str("Point").Raw("},").Key("id").Int(id.value).Raw(",").Key("properties").Raw("{");
    o.Key("class").Str(ClassName(settings, n.class_id)).Raw(",").Key("colour").Str(n.colour);
    o.Raw(",").Key("id").Int(id.value).Raw(",").Key("kind").Str("node");
    o.Raw(",").Key("observations").Int(n.observations).Raw(",").Key("state").Str(StateName(n.state));
    o.Raw(",").Key("z_m").Double(p.position.z() - ap.position.z()).Raw("},").Key("type").Str("Feature").Raw("}");
    first = false;
  }
  for (const core::Edge& e : g.Edges()) {
    const Placement& pi = placements->at(e.i);
    if (pi.component != ap.component) continue;
    const Placement& pj = placements->at(e.j);
    o.Raw(first ? "{" : ",{").Key("geometry").Raw("{").Key("coordinates").Raw("[");
    lon_lat(o, pi.position);
    o.Raw(",");
    lon_lat(o, pj.position);
    o.Raw("],").Key("type").Str("LineString").Raw("},").Key("properties").Raw("{");
    o.Key("dis_m").Double(e.d.norm()).Raw(",").Key("i").Int(e.i.value).Raw(",").Key("j").Int(e.j.value);
    o.Raw(",").Key("kind").Str("edge").Raw(",").Key("n_obs").Int(e.n_obs).Raw("},").Key("type").Str("Feature").Raw("}");
    first = false;
  }
  o.Raw("],").Key("oltsm").Raw("{").Key("component").Int(ap.component.value);
  o.Raw(",").Key("frame_id").Str(ComponentFrameId(settings.name, ap.component));
  o.Raw(",").Key("geo_anchor").Raw("{").Key("declination").Double(anchor.declination_deg);
  o.Raw(",").Key("lat").Double(anchor.lat_deg).Raw(",").Key("lon").Double(anchor.lon_deg);
  o.Raw(",").Key("node").Int(anchor_id.value).Raw("},").Key("map").Str(settings.name);
  o.Raw(",").Key("nodes_in_other_components").Int(static_cast<std::int64_t>(unplaced));
  o.Raw(",").Key("north_reference").Str(settings.north_reference == core::NorthReference::kTrue ? "true" : "magnetic");
  o.Raw(",").Key("revision").Int(in.revision).Raw("},").Key("type").Str("FeatureCollection").Raw("}");
  return o.Take();
}

core::Result<ImportOutcome> ApplyImport(const ImportPlan& plan, core::Graph& graph) {
  ImportOutcome out;
  core::DeltaRecorder recorder;
  for (const ImportNode& in : plan.nodes) {
    const core::NodeId id = graph.AddNode(in.node);
    out.id_map[in.file_id] = id;
    recorder.TouchNode(id);
  }
  for (const ImportEdge& e : plan.edges) {
    core::Edge edge;
    edge.i = out.id_map.at(e.i);
    edge.j = out.id_map.at(e.j);
    edge.d = e.d;
    edge.cov = e.cov;
    edge.n_obs = e.n_obs;
    edge.rejected = e.rejected;
    OLTSM_RETURN_IF_ERROR(graph.SetEdge(edge));
    recorder.TouchEdge(edge.i, edge.j);
    ++out.edges;
  }
  for (auto [alias, survivor] : plan.aliases) out.id_map[alias] = out.id_map.at(survivor);
  out.delta = recorder.Collect(graph);
  return out;
}

}  // namespace oltsm::api
