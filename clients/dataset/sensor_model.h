#pragma once
// The generator's sensor, heading, odometry and detector parameters
// (docs/DATASETS.md "Sensor"). Committed before any method is compared and
// never tuned toward a result. The detector numbers come from the KITTI fit
// (kitti_fit.h, `oltsm dataset import kitti-tracking`, PointRCNN logit ≥ 2);
// a test recomputes the fit and checks these constants against it.

namespace oltsm::dataset::sensor {

// ZED2-class stereo camera at HD720.
inline constexpr double kHfovDeg = 110.0;
inline constexpr double kVfovDeg = 70.0;
inline constexpr double kMinRangeM = 0.3;
inline constexpr double kMaxRangeM = 20.0;
inline constexpr double kFocalPx = 448.0;       // 640 / tan(55°): 110° over 1280 px
inline constexpr double kBaselineM = 0.12;
inline constexpr double kDisparitySigmaPx = 0.15;
// Camera in the body: 0.3 m forward, 1.2 m up, pitched 5° down.
inline constexpr double kCamForwardM = 0.3;
inline constexpr double kCamUpM = 1.2;
inline constexpr double kCamPitchDownDeg = 5.0;

// KITTI fit (3908 frames of the 11 validation sequences).
inline constexpr double kKittiRecallMax = 0.830;
inline constexpr double kKittiR50M = 62.5;
inline constexpr double kKittiWidthM = 5.25;
// KITTI's effective range (recall ≈ 0.5 near 60 m) is mapped onto the
// camera's 20 m: r_kitti = 3 · r.
inline constexpr double kKittiRangeScale = 3.0;
inline constexpr double kKittiRecallOccluded0 = 0.868;
inline constexpr double kKittiRecallOccluded2 = 0.573;   // "largely occluded"
inline constexpr double kKittiRecallTruncated0 = 0.819;
inline constexpr double kKittiRecallTruncated1 = 0.750;  // "partly truncated"
inline constexpr double kKittiFpPerTp = 0.140;
inline constexpr double kKittiLateralAM = 0.0406;
inline constexpr double kKittiLateralB = 0.00145;

// Detection recall at range r (m): the KITTI logistic with range scaled.
//   recall(r) = R_max / (1 + exp((s·r − r50) / w))
double Recall(double range_m);
// Lateral centre error σ at range r (m): σ_lat = a + b·r (metres, KITTI fit).
double LateralSigma(double range_m);
// Stereo depth error σ_z = z²·σ_d / (f·B).
double DepthSigma(double depth_m);

// Objects within this angle of a field-of-view edge are "truncated":
// recall × kKittiRecallTruncated1 / kKittiRecallTruncated0.
inline constexpr double kTruncationMarginDeg = 5.0;
// An occluded detection: recall × kKittiRecallOccluded2 / kKittiRecallOccluded0,
// centre noise × 1.5, score − 0.10.
inline constexpr double kOccludedNoiseScale = 1.5;
inline constexpr double kOccludedScoreDrop = 0.10;
// False detections per frame ~ Poisson(kKittiFpPerTp · n_true + kFpFloor).
inline constexpr double kFpFloorPerFrame = 0.02;
inline constexpr double kFpMinRangeM = 0.5;
inline constexpr double kFpMaxRangeM = 15.0;

// Scores (chosen, not fitted: PointRCNN logits are not probabilities):
// true detections N(0.88 − 0.008·r, 0.06), false ones N(0.62, 0.10),
// both clamped to [0.01, 0.99], plus the session's offset.
inline constexpr double kTpScoreMean = 0.88;
inline constexpr double kTpScorePerM = 0.008;
inline constexpr double kTpScoreSigma = 0.06;
inline constexpr double kFpScoreMean = 0.62;
inline constexpr double kFpScoreSigma = 0.10;
// Colour reported wrong (a random palette colour) with this probability.
inline constexpr double kColourErrorP = 0.05;

// Heading: measured = true + bias_field(x, y) + drift(t) + white noise.
//   bias_field = 2°·sin(x/11 m)·cos(y/7 m) + Σ_k A_k exp(−|p − c_k|² / 2 s_k²)
//   (steel zones, |A_k| ≤ 15°), drift(t) = d0 + random walk.
inline constexpr double kBackgroundBiasDeg = 2.0;
inline constexpr double kSessionOffsetMaxDeg = 2.0;      // d0 ~ U(−2°, 2°)
inline constexpr double kDriftWalkDegPerSqrtS = 0.05;
inline constexpr double kHeadingWhiteSigmaDeg = 1.0;

// Odometry (sessions that have it): wheel distance scale error N(0, 1 %),
// yaw-rate scale error N(0, 1 %), gyro bias N(0, 0.3°/min) per session;
// per-frame white noise 2 mm and 0.05°.
inline constexpr double kOdomScaleSigma = 0.01;
inline constexpr double kOdomYawScaleSigma = 0.01;
inline constexpr double kOdomGyroBiasDegPerMin = 0.3;
inline constexpr double kOdomStepSigmaM = 0.002;
inline constexpr double kOdomStepSigmaDeg = 0.05;

// Motion.
inline constexpr double kTurnRateDegPerS = 60.0;   // turning in place at corners
inline constexpr double kPedestrianSpeedMin = 0.8;
inline constexpr double kPedestrianSpeedMax = 1.4;

}  // namespace oltsm::dataset::sensor
