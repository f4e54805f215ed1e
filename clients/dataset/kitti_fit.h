#pragma once
// KITTI tracking detector-noise fit (DESIGN §7; docs/DATASETS.md "KITTI fit"):
// PointRCNN validation detections (pointrcnn_val/) against the label_02
// ground truth, per frame, on the sequences of evaluate_tracking.seqmap.val.
// KITTI has no ego poses, so this is the only thing it is used for: recall
// against range, occlusion and truncation, the false-positive rate and the
// lateral centre error, which feed the generator's miss/false-detection
// model (sensor_model.h). KITTI locations are box bottom centres in the
// rectified camera frame (x right, y down, z forward): centres are lifted by
// h/2 (y − h/2) before anything is compared.

#include <array>
#include <string>
#include <vector>

#include "core/status.h"

namespace oltsm::dataset {

struct KittiRangeBin {
  double lo_m = 0.0;
  double hi_m = 0.0;
  int ground_truth = 0;   // Car, Pedestrian, Cyclist boxes in the bin
  int matched = 0;        // of those, matched by a detection
  double recall = 0.0;
  double lateral_rms_m = 0.0;       // error ⟂ to the viewing ray, horizontal
  double longitudinal_rms_m = 0.0;  // error along the ray (reported only)
};

struct KittiFitOptions {
  double score_threshold = 2.0;   // PointRCNN logit; 2 = probability 0.88
  double gate_car_m = 2.0;        // centre distance gate, Car ↔ Car/Van
  double gate_small_m = 1.0;      // Pedestrian/Cyclist
};

struct KittiFit {
  KittiFitOptions options;
  std::vector<std::string> sequences;
  int frames = 0;
  int detections = 0;        // above the threshold
  int true_positives = 0;
  int false_positives = 0;   // unmatched, not on a DontCare region or a Van/Person_sitting
  double fp_per_frame = 0.0;
  double fp_per_tp = 0.0;
  std::vector<KittiRangeBin> bins;
  // recall(r) = recall_max / (1 + exp((r − r50_m) / width_m)), weighted
  // least squares over the bins (grid search, deterministic).
  double recall_max = 0.0;
  double r50_m = 0.0;
  double width_m = 0.0;
  // Recall by KITTI occlusion level 0 (visible), 1 (partly), 2 (largely).
  std::array<int, 3> occlusion_gt{};
  std::array<double, 3> occlusion_recall{};
  // Recall by truncation level 0 (none), 1 (partly), 2 (largely).
  std::array<int, 3> truncation_gt{};
  std::array<double, 3> truncation_recall{};
  // σ_lat(r) = lateral_a_m + lateral_b · r, weighted least squares on the
  // bins' lateral RMS (bins with ≥ 20 matches).
  double lateral_a_m = 0.0;
  double lateral_b = 0.0;
};

// Fits the model from `root` (the kitti_tracking_labels folder). NotFound if
// its files are missing; InvalidArgument naming the file and line on a
// malformed row.
[[nodiscard]] core::Result<KittiFit> FitKittiTracking(const std::string& root,
                                                      const KittiFitOptions& options = {});

// The fit as JSON (fixed precision), as a Markdown table block, and as a
// small SVG plot (recall per range bin, the logistic fit, lateral RMS).
std::string KittiFitToJson(const KittiFit& fit);
std::string KittiFitToMarkdown(const KittiFit& fit);
std::string KittiFitToSvg(const KittiFit& fit);

}  // namespace oltsm::dataset
