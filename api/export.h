#pragma once
// Map exchange codecs (DESIGN §6 "export and import"): the committed map as
// JSON, GraphML or GeoJSON, and a JSON import decoded strictly into nodes and
// edges. Free functions over values (STYLE.md: codecs live beside, not inside,
// the model). The formats are written down in docs/API.md.
//
// Positions are derived (DESIGN §1): per connected component, the weighted
// least-squares layout (core/layout.h SolveLayout) with the component's
// oldest node pinned at the origin of frame oltsm/<map>/c<component>.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/graph.h"
#include "core/graph_delta.h"
#include "core/ids.h"
#include "core/layout.h"
#include "core/map_settings.h"
#include "core/status.h"

namespace oltsm::api {

inline constexpr int kExportFormatVersion = 1;
inline constexpr const char* kExportFormatName = "oltsm-map-export";  // the "format" field
// Import limits (docs/API.md "Import"): coordinates, edge length, one node's
// `extra` text.
inline constexpr double kImportMaxCoordinateM = 1e6;
inline constexpr double kImportMaxEdgeM = 1e4;
inline constexpr std::size_t kImportMaxExtraBytes = 4096;

// The shortest text that reads back as `v` (std::to_chars), as every number
// of the exports is written.
std::string ShortestNumber(double v);
inline constexpr std::size_t kMaxImportNodes = 100000;
inline constexpr std::size_t kMaxImportEdges = 1000000;

// Where a node sits: its component and its position in that component's frame.
struct Placement {
  core::ComponentId component;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};
using Placements = std::unordered_map<core::NodeId, Placement>;

// Every live node's component (smallest live id reachable through edges) and
// its position from SolveLayout with that node pinned at the origin
// (core/layout.h SolveComponentFrames), rounded to the nanometre as exported.
// Deterministic for a given graph. Errors from the solver pass through.
core::Result<Placements> PlaceComponents(const core::Graph& graph);
// The same from frames already solved.
Placements PlaceComponents(const core::ComponentFrames& frames);

// What an export reads: one committed state of one map.
struct ExportInput {
  const core::MapSettings* settings = nullptr;
  const core::Graph* graph = nullptr;
  std::int64_t revision = 0;
  // The published component frames (api/layout_publisher.h): used when they
  // are of `revision` (the same positions a solve would give), else solved.
  const core::ComponentFrames* frames = nullptr;
};

// The JSON export (docs/API.md "Export"): {format, format_version, map,
// revision, classes, components, nodes (every attribute + position), edges
// (i < j, d, covariance, n_obs, rejected), aliases}. Same input → same bytes
// (keys sorted, ids ascending, shortest round-trip numbers).
core::Result<std::string> ExportJson(const ExportInput& in);

// GraphML (directed: an edge goes i → j, the direction of d = p_j − p_i):
// node data class, state, colour, component, x, y, z, observations; edge data
// dx, dy, dz, n_obs. Readable by networkx.read_graphml.
core::Result<std::string> ExportGraphMl(const ExportInput& in);

// GeoJSON FeatureCollection of the geo-anchor's component: a Point per node
// and a LineString per edge, positions converted to WGS84 lon/lat on the
// local tangent plane at the anchor node. FailedPrecondition (409) if the
// map has no geo_anchor or its anchor node is not in the map.
core::Result<std::string> ExportGeoJson(const ExportInput& in);

// One node to import, by the id it had in the file.
struct ImportNode {
  std::int64_t file_id = 0;
  core::Node node;  // id ignored: the graph assigns a new one
  std::optional<std::int64_t> component;  // file's component (frame) of `position`
  std::optional<Eigen::Vector3d> position;
};

// One edge to import, between file ids (i < j after decoding).
struct ImportEdge {
  std::int64_t i = 0;
  std::int64_t j = 0;
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();
  std::int64_t n_obs = 1;
  std::int64_t rejected = 0;
  bool from_rule = false;  // made by the edge rule over the positions
};

// A decoded, fully validated import: applying it cannot fail on input.
struct ImportPlan {
  std::vector<ImportNode> nodes;  // ascending file id
  std::vector<ImportEdge> edges;
  // Aliases of the file: merged-away file id → survivor file id.
  std::vector<std::pair<std::int64_t, std::int64_t>> aliases;
  std::size_t rule_edges = 0;
};

// An import body (the JSON export shape; docs/API.md "Import") is decoded
// into an ImportPlan as it streams in (api/import_decoder.h), against the
// target map's settings: classes by name (aliases applied), positions
// required for nodes without a given edge; when "edges" is absent every edge
// comes from the edge rule (core/edge_rule.h, the map's knn and
// edge_max_range_m) over the positions, within each file component, with
// d = p_j − p_i and covariance diag((0.05 m + 0.01·|d|)²). InvalidArgument
// naming the field (a JSON pointer) on any fault; unknown fields refused.

struct ImportOutcome {
  core::GraphDelta delta;
  std::map<std::int64_t, core::NodeId> id_map;  // file id (aliases too) → new id
  std::size_t edges = 0;
};

// Appends the plan's nodes (in ascending file id, so ages keep their order)
// and edges to `graph`. Errors only from the graph (a bug): the caller then
// drops the graph copy.
core::Result<ImportOutcome> ApplyImport(const ImportPlan& plan, core::Graph& graph);

}  // namespace oltsm::api
