#pragma once
// Ours through a running server (`oltsm eval --server URL`): the base session
// is mapped by the server (frames over HTTP) and ours' queries are answered by
// its POST /localize; the evaluation scores the answers exactly as in process
// (evaluation.h). The baselines stay in process on the same query graphs.
//
// RemoteOurs is the seam: the evaluation (core only) talks to it, and
// ConnectServer implements it with the HTTP client library (clients/client).

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "clients/eval/eval_dataset.h"
#include "core/map_settings.h"
#include "core/place_recognizer.h"
#include "core/query_graph.h"
#include "core/status.h"

namespace oltsm::eval {

// The base session as the server mapped it.
struct RemoteMap {
  struct Node {
    std::int64_t id = 0;
    std::string cls;               // landmark class name
    std::int64_t component = 0;    // 0 = no position
    Eigen::Vector3d position = Eigen::Vector3d::Zero();  // component frame
  };
  std::string map;                  // the temporary map's name
  std::vector<Node> nodes;          // every node of the export
  std::map<std::int64_t, std::int64_t> aliases;  // merged-away id → survivor
  // Per base frame, in order: the server's (detection index, node id) pairs.
  std::vector<std::vector<std::pair<std::size_t, std::int64_t>>> associations;
  std::int64_t components = 0;
  std::int64_t edges = 0;
  std::optional<std::int64_t> map_bytes;  // the map file (GET /stats file_bytes)
  std::int64_t export_bytes = 0;          // GET /export?format=json, bytes
  double mapping_ms_per_frame = 0.0;      // HTTP round trips included
};

class RemoteOurs {
 public:
  virtual ~RemoteOurs() = default;
  // Where the answers come from (the server URL), for the report.
  virtual std::string Describe() const = 0;
  // Creates a fresh map with `settings` and replays `base` into it.
  [[nodiscard]] virtual core::Result<RemoteMap> MapBase(const SessionData& base, const core::MapSettings& settings) = 0;
  // Ours' answer to `query` (class ids of `settings`) with `options`
  // (heading_known, query_yaw_enu_rad as in process); `heading_deg` is the
  // compass heading sent when the heading is known.
  [[nodiscard]] virtual core::Result<core::LocalizationResult> Localize(const core::QueryGraph& query,
                                                                        const core::LocalizeOptions& options,
                                                                        double heading_deg) = 0;
  // Deletes the temporary map (best effort).
  virtual core::Status Cleanup() = 0;
};

// A RemoteOurs over HTTP to `url` with bearer `token` (may be empty). The
// temporary map is named `map_name`. Unavailable when the server does not
// answer GET /healthz.
[[nodiscard]] core::Result<std::unique_ptr<RemoteOurs>> ConnectServer(const std::string& url, const std::string& token,
                                                                      const std::string& map_name);

}  // namespace oltsm::eval
