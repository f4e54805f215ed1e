#include "clients/dataset/sensor_model.h"

#include <cmath>

namespace oltsm::dataset::sensor {

double Recall(double range_m) {
  return kKittiRecallMax / (1.0 + std::exp((kKittiRangeScale * range_m - kKittiR50M) / kKittiWidthM));
}

double LateralSigma(double range_m) { return kKittiLateralAM + kKittiLateralB * range_m; }

double DepthSigma(double depth_m) { return depth_m * depth_m * kDisparitySigmaPx / (kFocalPx * kBaselineM); }

}  // namespace oltsm::dataset::sensor
