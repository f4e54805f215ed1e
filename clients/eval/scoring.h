#pragma once
// Scoring of place recognition answers exactly as DESIGN §7:
//   precision = correct accepted / accepted;
//   recall    = correct accepted (place in the map) / queries whose place is in the map;
//   AMBIGUOUS and NOT_LOCALIZED are never accepted;
//   AUC       = average precision by step integration over the score threshold:
//               AP = Σ_k (R_k − R_{k−1}) · P_k, thresholds at every distinct score
//               (tied scores enter together);
//   operating threshold = the smallest score threshold whose precision on the
//   base session's own windows is ≥ 0.95, chosen once per method.
// Pure functions over values; no I/O.

#include <limits>
#include <vector>

namespace oltsm::eval {

// One query's answer as scoring sees it.
struct ScoredQuery {
  bool localized = false;  // status LOCALIZED (AMBIGUOUS / NOT_LOCALIZED: false)
  double score = 0.0;      // the method's score, [0, 1]
  bool correct = false;    // position within the dataset's threshold (after alignment)
  bool in_map = false;     // the query's place is in the map
};

struct PrPoint {
  double threshold = 0.0;  // accept score ≥ threshold
  double precision = 0.0;
  double recall = 0.0;
};

// Precision and recall at each distinct score of a LOCALIZED answer, the
// highest threshold first. Empty when nothing is localized.
std::vector<PrPoint> PrCurve(const std::vector<ScoredQuery>& queries);

// Average precision by step integration (above). 0 when no query's place is
// in the map.
double AveragePrecision(const std::vector<ScoredQuery>& queries);

struct OperatingPoint {
  double threshold = 0.0;
  int accepted = 0;
  int correct = 0;         // correct accepted (all queries)
  int correct_in_map = 0;  // correct accepted whose place is in the map
  int in_map = 0;
  double precision = 0.0;  // 0 when nothing is accepted
  double recall = 0.0;     // the success rate; 0 when no place is in the map
};

// Counts at `threshold` (accept LOCALIZED answers with score ≥ threshold).
OperatingPoint AtThreshold(const std::vector<ScoredQuery>& queries, double threshold);

inline constexpr double kNeverAccept = std::numeric_limits<double>::infinity();

struct Calibration {
  double threshold = kNeverAccept;  // kNeverAccept when the target is unreachable
  bool target_met = false;
  OperatingPoint base;  // the base session's own windows at that threshold
};

// The smallest threshold at which precision over `base_queries` is ≥
// `target_precision` (the most recall that keeps the target). When no
// threshold reaches it, nothing is ever accepted (threshold kNeverAccept,
// target_met false): the rule is not bent toward a result.
Calibration ChooseOperatingThreshold(const std::vector<ScoredQuery>& base_queries, double target_precision = 0.95);

}  // namespace oltsm::eval
