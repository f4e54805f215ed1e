#pragma once
// Baseline: semantic histogram graph matching (Guo et al., RA-L 2021),
// implemented from its published description (BASELINES.md), at its
// published parameters. Heading withheld: it estimates rotation.
//
// - Graph: neighbours when closer than neighbour_distance (20, the authors'
//   units).
// - Descriptor of node i: a histogram over label triples (l_i, l_j, l_k) for
//   every neighbour j of i and every neighbour k of j (returns to i
//   included), bin l_i·k² + l_j·k + l_k with k = num_classes (11 in the code).
// - Matching: cosine of histograms, same label only; each query node takes
//   its best map node, accepted when ≥ min_cosine (0.5).
// - Verification: RANSAC, 1000 iterations of 4 correspondences, rigid
//   transform by SVD, inliers within 10; ≥ 5 inliers and ≥ 1 % of the pairs;
//   final transform refitted on the inliers.

#include <cstdint>
#include <vector>

#include "core/graph.h"
#include "core/layout.h"
#include "core/place_recognizer.h"

namespace oltsm::core::baselines {

struct SemanticHistogramOptions {
  double neighbour_distance = 20.0;
  int num_classes = 11;
  double min_cosine = 0.5;
  int ransac_iterations = 1000;
  int ransac_sample = 4;
  double inlier_distance = 10.0;
  int min_inliers = 5;
  double min_inlier_fraction = 0.01;
  std::uint64_t seed = 1;
};

class SemanticHistogram : public PlaceRecognizer {
 public:
  SemanticHistogram(const Graph& graph, const Positions& layout,
                    SemanticHistogramOptions options = {});
  std::string Name() const override { return "semantic_histogram"; }
  ParameterList Parameters() const override;
  Result<LocalizationResult> Localize(const QueryGraph& query,
                                      const LocalizeOptions& options) const override;
  std::size_t ApproxBytes() const;

  struct Vertex {
    NodeId node;
    ComponentId component;
    int label = 0;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    std::vector<std::pair<std::uint32_t, float>> histogram;  // sparse, sorted by bin
    double norm = 0.0;
  };

 private:
  SemanticHistogramOptions options_;
  std::vector<Vertex> vertices_;
  std::vector<std::vector<int>> by_label_;
};

}  // namespace oltsm::core::baselines
