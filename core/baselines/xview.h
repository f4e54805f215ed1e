#pragma once
// Baseline: X-View (Gawel et al., RA-L 2018), random-walk semantic graph
// descriptors, implemented from its published description (BASELINES.md),
// at its published parameters. Heading withheld: it estimates rotation.
//
// - Graph: one vertex per object (label, centre); edges between vertices
//   within edge_distance_m; disconnected parts joined through their closest
//   vertex pair.
// - Descriptor: num_walks random walks of walk_length steps per vertex; a
//   walk's key is the labels of the visited vertices (start excluded) read as
//   a base-(number of classes) integer; a multiset of keys.
// - Similarity (same label only): "weighted" Σ_shared min(m1, m2) / Σ m1, or
//   "surface" Σ_shared (m1 + m2) / (Σ m1 + Σ m2); a dense query × map matrix;
//   each query vertex keeps its top_candidates best map vertices.
// - Verification: geometric consistency grouping on pairwise distances
//   (resolution consistency_resolution_m, min cluster min_cluster_size),
//   the first cluster kept; rigid transform by SVD.

#include <cstdint>
#include <vector>

#include "core/graph.h"
#include "core/layout.h"
#include "core/place_recognizer.h"

namespace oltsm::core::baselines {

enum class XViewWalkMode { kUniform, kAvoiding, kNonReturning };
enum class XViewScore { kWeighted, kSurface };

struct XViewOptions {
  int num_walks = 500;                   // 400 in the authors' example config
  int walk_length = 3;                   // steps
  XViewWalkMode mode = XViewWalkMode::kNonReturning;
  XViewScore score = XViewScore::kWeighted;
  double edge_distance_m = 8.0;          // 3D proximity edge
  int top_candidates = 1;
  double consistency_resolution_m = 2.0;
  int min_cluster_size = 5;
  int num_classes = 0;                   // 0 = 1 + largest class id seen
  std::uint64_t seed = 1;
};

// X-View over a snapshot: `graph` classes, `layout` positions (each node in
// its component frame). Descriptors are computed once at construction.
class XView : public PlaceRecognizer {
 public:
  XView(const Graph& graph, const Positions& layout, XViewOptions options = {});
  std::string Name() const override { return "xview"; }
  ParameterList Parameters() const override;
  Result<LocalizationResult> Localize(const QueryGraph& query,
                                      const LocalizeOptions& options) const override;
  std::size_t ApproxBytes() const;

  struct Vertex {
    NodeId node;
    ComponentId component;
    int label = 0;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keys;  // sorted multiset
    std::uint32_t total = 0;
  };

 private:
  XViewOptions options_;
  int num_classes_ = 1;
  std::vector<Vertex> vertices_;
  std::vector<std::vector<int>> by_label_;
};

}  // namespace oltsm::core::baselines
