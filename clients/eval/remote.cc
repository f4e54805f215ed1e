#include "clients/eval/remote.h"

#include <fmt/format.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

#include "clients/client/client.h"

namespace oltsm::eval {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Frames and localize bodies are limited to 64 KB by the server (DESIGN §6).
constexpr std::size_t kBodyBudget = 60 * 1024;
constexpr std::size_t kMaxFramesPerBatch = 64;

json ParseOrNull(const std::string& text) { return json::parse(text, nullptr, /*allow_exceptions=*/false); }

core::Status Refused(const std::string& what, const client::HttpResponse& r) {
  return core::Status(core::StatusCode::kFailedPrecondition,
                      fmt::format("{}: HTTP {} {}", what, r.status, r.body.substr(0, 400)));
}

core::LocalizationStatus StatusFromName(const std::string& s) {
  if (s == "localized") return core::LocalizationStatus::kLocalized;
  if (s == "ambiguous") return core::LocalizationStatus::kAmbiguous;
  return core::LocalizationStatus::kNotLocalized;
}

// "oltsm/<map>/c<N>" → N; 0 if the id has another shape.
std::int64_t ComponentOfFrameId(const std::string& frame_id) {
  const std::size_t at = frame_id.rfind("/c");
  if (at == std::string::npos) return 0;
  try {
    return std::stoll(frame_id.substr(at + 2));
  } catch (const std::exception&) {
    return 0;
  }
}

Eigen::Vector3d Vec(const json& p) {
  return {p.value("x", 0.0), p.value("y", 0.0), p.value("z", 0.0)};
}

class HttpRemote : public RemoteOurs {
 public:
  HttpRemote(std::string url, std::unique_ptr<client::HttpClient> http, std::string map)
      : url_(std::move(url)), http_(std::move(http)), map_(std::move(map)) {}

  std::string Describe() const override { return url_; }

  core::Result<RemoteMap> MapBase(const SessionData& base, const core::MapSettings& settings) override {
    classes_ = settings.landmark_classes;
    const json create = {{"name", map_},
                         {"landmark_classes", settings.landmark_classes},
                         {"dynamic_classes", settings.dynamic_classes}};
    auto created = http_->Post("/v1/maps", create.dump());
    if (!created.ok()) return created.status();
    if (!created->ok()) return Refused("POST /v1/maps", *created);
    created_ = true;

    RemoteMap out;
    out.map = map_;
    out.associations.resize(base.frame_lines.size());
    std::int64_t revision = 0;
    const auto start = Clock::now();
    // Batches of up to 64 frames within the body budget, in session order.
    std::size_t next = 0;
    while (next < base.frame_lines.size()) {
      const std::size_t first = next;
      std::string body = "{\"frames\":[";
      while (next < base.frame_lines.size() && next - first < kMaxFramesPerBatch &&
             (next == first || body.size() + base.frame_lines[next].size() + 3 <= kBodyBudget)) {
        body += (next == first ? "" : ",") + base.frame_lines[next];
        ++next;
      }
      body += "]}";
      // Refused for now (429, 503 past capacity): sent again after retry_after_ms.
      auto r = client::PostResending(*http_, "/v1/maps/" + map_ + "/frames", body, 1000, nullptr);
      if (!r.ok()) return r.status();
      if (!r->ok()) return Refused(fmt::format("POST frames {}–{}", first + 1, next), *r);
      const json a = ParseOrNull(r->body);
      if (a.is_discarded() || !a.contains("frames") || !a["frames"].is_array() || a["frames"].size() != next - first) {
        return core::Internal("frames answer without one outcome per frame");
      }
      for (std::size_t k = 0; k < a["frames"].size(); ++k) {
        const json& o = a["frames"][k];
        revision = std::max<std::int64_t>(revision, o.value("revision", std::int64_t{0}));
        if (!o.contains("associations")) continue;
        for (const json& p : o["associations"]) {
          out.associations[first + k].emplace_back(p.value("detection", std::size_t{0}), p.value("node", std::int64_t{0}));
        }
      }
    }
    out.mapping_ms_per_frame =
        base.frame_lines.empty()
            ? 0.0
            : std::chrono::duration<double, std::milli>(Clock::now() - start).count() / base.frame_lines.size();

    // The export, once the published snapshot holds the last commit.
    json exported;
    for (int attempt = 0;; ++attempt) {
      auto r = http_->Get("/v1/maps/" + map_ + "/export?format=json");
      if (!r.ok()) return r.status();
      if (!r->ok()) return Refused("GET export", *r);
      exported = ParseOrNull(r->body);
      if (exported.is_discarded()) return core::Internal("export is not JSON");
      out.export_bytes = static_cast<std::int64_t>(r->body.size());
      if (exported.value("revision", std::int64_t{0}) >= revision) break;
      if (attempt >= 200) return core::Internal(fmt::format("export still at an older revision than {}", revision));
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    // Localization reads the walk index, which follows the map on a thread of
    // its own and may trail it (docs/API.md `index_current`: by up to a round,
    // 4 s while the server sheds its background work): the queries wait until
    // it holds every frame, as they wait above for the export.
    for (int attempt = 0;; ++attempt) {
      auto r = http_->Get("/v1/maps/" + map_);
      if (!r.ok()) return r.status();
      if (!r->ok()) return Refused("GET map", *r);
      const json view = ParseOrNull(r->body);
      if (!view.is_discarded() && view.value("index_current", false)) break;
      if (attempt >= 400) return core::Internal("the map's walk index did not catch up with it in 20 s");
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    for (const json& n : exported.value("nodes", json::array())) {
      RemoteMap::Node node;
      node.id = n.value("id", std::int64_t{0});
      node.cls = n.value("class", "");
      if (n.contains("position") && n["position"].is_object()) {
        node.component = n["position"].value("component", std::int64_t{0});
        node.position = Vec(n["position"]);
      }
      out.nodes.push_back(std::move(node));
    }
    for (const json& a : exported.value("aliases", json::array())) {
      out.aliases[a.value("alias", std::int64_t{0})] = a.value("survivor", std::int64_t{0});
    }
    out.components = static_cast<std::int64_t>(exported.value("components", json::array()).size());
    out.edges = static_cast<std::int64_t>(exported.value("edges", json::array()).size());
    auto stats = http_->Get("/v1/maps/" + map_ + "/stats");
    if (stats.ok() && stats->ok()) {
      const json s = ParseOrNull(stats->body);
      if (!s.is_discarded() && s.contains("file_bytes") && s["file_bytes"].is_number()) {
        out.map_bytes = s["file_bytes"].get<std::int64_t>();
      }
    }
    return out;
  }

  core::Result<core::LocalizationResult> Localize(const core::QueryGraph& query, const core::LocalizeOptions& options,
                                                  double heading_deg) override {
    json nodes = json::array();
    for (const core::QueryNode& n : query.nodes()) {
      const auto cls = static_cast<std::size_t>(n.class_id.value);
      if (cls >= classes_.size()) return core::InvalidArgument("query node of an unknown class");
      json node = {{"class", classes_[cls]},
                   {"position", {{"x", n.position.x()}, {"y", n.position.y()}, {"z", n.position.z()}}}};
      if (!n.colour.empty()) node["colour"] = n.colour;
      nodes.push_back(std::move(node));
    }
    json edges = json::array();
    for (const core::QueryEdge& e : query.edges()) edges.push_back({e.a, e.b});
    json body = {{"graph", {{"nodes", nodes}, {"edges", edges}}},
                 {"heading_known", options.heading_known},
                 {"max_alternatives", options.max_alternatives}};
    if (options.heading_known) body["compass_heading_deg"] = heading_deg;
    auto r = http_->Post("/v1/maps/" + map_ + "/localize", body.dump());
    if (!r.ok()) return r.status();
    if (!r->ok()) return Refused("POST localize", *r);
    const json a = ParseOrNull(r->body);
    if (a.is_discarded()) return core::Internal("localize answer is not JSON");
    core::LocalizationResult out;
    out.status = StatusFromName(a.value("status", ""));
    out.score = a.value("score", 0.0);
    if (a.contains("pose")) {
      out.component = core::ComponentId{ComponentOfFrameId(a["pose"]["header"].value("frame_id", ""))};
      out.position = Vec(a["pose"]["pose"]["pose"]["position"]);
    }
    if (a.contains("anchor")) out.anchor = core::NodeId{a["anchor"].value("node", std::int64_t{0})};
    return out;
  }

  core::Status Cleanup() override {
    if (!created_) return core::Status::Ok();
    auto r = http_->Request("DELETE", "/v1/maps/" + map_);
    if (!r.ok()) return r.status();
    if (!r->ok()) return Refused("DELETE map", *r);
    created_ = false;
    return core::Status::Ok();
  }

 private:
  std::string url_;
  std::unique_ptr<client::HttpClient> http_;
  std::string map_;
  std::vector<std::string> classes_;
  bool created_ = false;
};

}  // namespace

core::Result<std::unique_ptr<RemoteOurs>> ConnectServer(const std::string& url, const std::string& token,
                                                        const std::string& map_name) {
  auto http = client::HttpClient::Connect(url, token, 120.0);
  if (!http.ok()) return http.status();
  auto health = (*http)->Get("/healthz");
  if (!health.ok()) return health.status();
  if (!health->ok()) return core::Unavailable(fmt::format("{}/healthz: HTTP {}", url, health->status));
  return std::unique_ptr<RemoteOurs>(new HttpRemote(url, std::move(*http), map_name));
}

}  // namespace oltsm::eval
