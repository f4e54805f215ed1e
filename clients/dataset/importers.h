#pragma once
// Converters of the real recordings in ../shared/data (DESIGN §7,
// docs/DATASETS.md "Real recordings"). Each writes a dataset folder in the
// generator's format (world.json, <S>.frames.jsonl, <S>.truth.jsonl), except
// KITTI, which has no ego poses and yields only the detector-noise fit.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace oltsm::dataset {

// TUM RGB-D fr2/desk (GOReloc object graphs + mocap): sessions "map"
// (keyframes 0–98) and "query" (99–197). NotFound if a source file is missing.
[[nodiscard]] core::Status ImportTumFr2Desk(const std::string& from, const std::string& out, std::uint64_t seed);

// Argoverse 2: a vehicle track counts as parked when it is annotated in at
// least kAv2ParkedMinSweeps sweeps (1 s: a track seen once shows no motion
// just because it is seen once) and its city-frame centre stays within
// kAv2ParkedMaxDeviationM of its mean over the log — the same 0.3 m as the
// static flag of tracks_city_frame.csv for bollards, signs and cones.
inline constexpr int kAv2ParkedMinSweeps = 10;
inline constexpr double kAv2ParkedMaxDeviationM = 0.3;

// True if `category` is an AV2 vehicle category (REGULAR_VEHICLE,
// LARGE_VEHICLE, BOX_TRUCK, TRUCK, TRUCK_CAB, VEHICULAR_TRAILER, BUS,
// SCHOOL_BUS, ARTICULATED_BUS) and its annotated city-frame centres (one per
// sweep) make it parked by the rule above.
bool IsParkedAv2Vehicle(const std::string& category, const std::vector<Eigen::Vector3d>& city_centres);

// Argoverse 2 sensor logs: per log "<log8>_map" (first two thirds of the
// sweeps) and "<log8>_query" (last third). With `parked_vehicles`, parked
// vehicles are landmarks of class "vehicle" too (off by default: DESIGN §1
// makes nodes long-term static objects, which a parked car is not).
// NotFound if a source file is missing.
[[nodiscard]] core::Status ImportAv2(const std::string& from, const std::string& out, std::uint64_t seed,
                                     bool parked_vehicles = false);

// KITTI tracking (detections ≥ the PointRCNN logit `score_threshold`): writes kitti_fit.json, kitti_fit.md and kitti_fit.svg.
[[nodiscard]] core::Status ImportKittiTracking(const std::string& from, const std::string& out,
                                                double score_threshold = 2.0);

}  // namespace oltsm::dataset
