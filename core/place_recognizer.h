#pragma once
// The answer of every place recognizer (DESIGN §5 "Answer") and the common
// interface that ours and both baselines implement, so the evaluation runs
// them side by side on the same query graphs.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/ids.h"
#include "core/query_graph.h"
#include "core/status.h"

namespace oltsm::core {

// Never renumber: serialized by the API.
enum class LocalizationStatus : int { kLocalized = 0, kAmbiguous = 1, kNotLocalized = 2 };

// "localized" / "ambiguous" / "not_localized".
const char* LocalizationStatusName(LocalizationStatus status);

struct LocalizeOptions {
  // The query frame is heading-aligned (compass heading used). false = the
  // heading is withheld: yaw is searched over the full circle.
  bool heading_known = true;
  // Yaw offset searched around the heading when it is known, degrees (±).
  double yaw_window_deg = 20.0;
  // The robot's yaw in the query frame (radians, ENU, counter-clockwise from
  // east): 90° − compass heading when heading_known, else the robot's yaw in
  // its own level frame (usually 0).
  double query_yaw_enu_rad = 0.0;
  // Map nodes never matched (loop closure excludes the session's WG).
  std::vector<NodeId> excluded;
  // How many alternatives to report beside the best.
  int max_alternatives = 3;
  // Use the exact max-clique reference instead of the RANSAC fast path.
  bool use_max_clique = false;
};

// One verified correspondence.
struct MatchedPair {
  int query_index = 0;     // index into QueryGraph::nodes()
  NodeId node;             // map node
  double residual_m = 0.0; // |map position − posed query position|
  double s_theta = 0.0;    // mean edge cosine S^θ of its best walk pair (eq. 4)
  double similarity = 0.0; // node score (eq. 6 × metric term), [0, 1]
};

// A pose hypothesis at one place.
struct PlaceHypothesis {
  ComponentId component;
  NodeId anchor;                                       // best inlier map node
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // robot in the component frame
  Eigen::Vector3d anchor_p_robot = Eigen::Vector3d::Zero();  // robot − anchor, ENU
  double yaw_correction_deg = 0.0;                     // see LocalizationResult
  double score = 0.0;                                  // [0, 1]
  int inliers = 0;
};

struct LocalizationResult {
  LocalizationStatus status = LocalizationStatus::kNotLocalized;
  // [0, 1]: Σ over inliers of their node similarity / number of query nodes.
  double score = 0.0;
  std::vector<MatchedPair> pairs;  // the inliers of the best hypothesis
  // Query nodes the best pose puts among the region's objects with none of
  // their class within τ (negative evidence; core/localizer.h step 4).
  int contradictions = 0;

  // Pose of the robot (the query frame's origin) in the component frame
  // oltsm/<map>/c<component> (ENU axes). Valid unless kNotLocalized.
  ComponentId component;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  // Robot yaw in the component frame, radians ENU: query_yaw_enu_rad plus the
  // rotation found (map_p = Rz(yaw_offset) · query_p + t).
  double yaw_enu_rad = 0.0;
  // Correction to add to the robot's compass heading (degrees clockwise from
  // north): heading_true = heading_reported + yaw_correction_deg. With the
  // heading withheld, the full rotation found, in the same convention.
  double yaw_correction_deg = 0.0;
  // Row-major 6×6 covariance over (x, y, z, roll, pitch, yaw) as in
  // geometry_msgs/PoseWithCovariance; roll/pitch variance 1e6 (not estimated).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e6;

  // The same pose relative to the anchor node: robot − anchor, ENU axes.
  NodeId anchor;
  Eigen::Vector3d anchor_p_robot = Eigen::Vector3d::Zero();

  // Other places considered, best first (the runner-up decides AMBIGUOUS).
  std::vector<PlaceHypothesis> alternatives;

  // Work counters (core has no clocks; timing is measured by callers).
  std::int64_t postings_read = 0;        // inverted-index entries read
  std::int64_t candidates_verified = 0;  // candidate pairs entering verification
  std::int64_t hypotheses = 0;           // places verified
};

// Key/value list of every parameter a recognizer uses, for reports.
using ParameterList = std::vector<std::pair<std::string, std::string>>;

// A global place recognizer over one map snapshot. Implementations are
// immutable after construction: Localize may run concurrently on one object.
class PlaceRecognizer {
 public:
  virtual ~PlaceRecognizer() = default;
  // Short stable name ("oltsm", "xview", "semantic_histogram").
  virtual std::string Name() const = 0;
  // Every parameter in use, with its value.
  virtual ParameterList Parameters() const = 0;
  // Localizes `query` against the map. InvalidArgument for a malformed
  // query; an empty or unmatched query is kNotLocalized, not an error.
  virtual Result<LocalizationResult> Localize(const QueryGraph& query,
                                              const LocalizeOptions& options) const = 0;
};

}  // namespace oltsm::core
