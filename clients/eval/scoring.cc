#include "clients/eval/scoring.h"

#include <algorithm>

namespace oltsm::eval {
namespace {

// LOCALIZED answers, highest score first.
std::vector<const ScoredQuery*> Ranked(const std::vector<ScoredQuery>& queries) {
  std::vector<const ScoredQuery*> out;
  for (const ScoredQuery& q : queries) {
    if (q.localized) out.push_back(&q);
  }
  std::stable_sort(out.begin(), out.end(), [](const ScoredQuery* a, const ScoredQuery* b) { return a->score > b->score; });
  return out;
}

int InMapCount(const std::vector<ScoredQuery>& queries) {
  return static_cast<int>(std::count_if(queries.begin(), queries.end(), [](const ScoredQuery& q) { return q.in_map; }));
}

}  // namespace

std::vector<PrPoint> PrCurve(const std::vector<ScoredQuery>& queries) {
  const std::vector<const ScoredQuery*> ranked = Ranked(queries);
  const int in_map = InMapCount(queries);
  std::vector<PrPoint> curve;
  int accepted = 0, correct = 0, correct_in_map = 0;
  for (std::size_t i = 0; i < ranked.size();) {
    const double s = ranked[i]->score;
    // Tied scores are accepted together: a threshold cannot split them.
    for (; i < ranked.size() && ranked[i]->score == s; ++i) {
      ++accepted;
      if (ranked[i]->correct) {
        ++correct;
        if (ranked[i]->in_map) ++correct_in_map;
      }
    }
    PrPoint p;
    p.threshold = s;
    p.precision = static_cast<double>(correct) / accepted;
    p.recall = in_map > 0 ? static_cast<double>(correct_in_map) / in_map : 0.0;
    curve.push_back(p);
  }
  return curve;
}

double AveragePrecision(const std::vector<ScoredQuery>& queries) {
  if (InMapCount(queries) == 0) return 0.0;
  // AP = Σ_k (R_k − R_{k−1}) · P_k   (step integration, R_0 = 0)
  double ap = 0.0, previous_recall = 0.0;
  for (const PrPoint& p : PrCurve(queries)) {
    ap += (p.recall - previous_recall) * p.precision;
    previous_recall = p.recall;
  }
  return ap;
}

OperatingPoint AtThreshold(const std::vector<ScoredQuery>& queries, double threshold) {
  OperatingPoint op;
  op.threshold = threshold;
  for (const ScoredQuery& q : queries) {
    if (q.in_map) ++op.in_map;
    if (!q.localized || !(q.score >= threshold)) continue;
    ++op.accepted;
    if (q.correct) {
      ++op.correct;
      if (q.in_map) ++op.correct_in_map;
    }
  }
  op.precision = op.accepted > 0 ? static_cast<double>(op.correct) / op.accepted : 0.0;
  op.recall = op.in_map > 0 ? static_cast<double>(op.correct_in_map) / op.in_map : 0.0;
  return op;
}

Calibration ChooseOperatingThreshold(const std::vector<ScoredQuery>& base_queries, double target_precision) {
  Calibration c;
  // The curve runs from the highest threshold down; the last point that
  // keeps the target is the smallest such threshold.
  for (const PrPoint& p : PrCurve(base_queries)) {
    if (p.precision >= target_precision) {
      c.threshold = p.threshold;
      c.target_met = true;
    }
  }
  c.base = AtThreshold(base_queries, c.threshold);
  return c;
}

}  // namespace oltsm::eval
