#pragma once
// Converters of the real recordings in ../shared/data (DESIGN §7,
// docs/DATASETS.md "Real recordings"). Each writes a dataset folder in the
// generator's format (world.json, <S>.frames.jsonl, <S>.truth.jsonl), except
// KITTI, which has no ego poses and yields only the detector-noise fit.

#include <string>

#include "core/status.h"

namespace oltsm::dataset {

// TUM RGB-D fr2/desk (GOReloc object graphs + mocap): sessions "map"
// (keyframes 0–98) and "query" (99–197). NotFound if a source file is missing.
[[nodiscard]] core::Status ImportTumFr2Desk(const std::string& from, const std::string& out, std::uint64_t seed);

// Argoverse 2 sensor logs: per log "<log8>_map" (first two thirds of the
// sweeps) and "<log8>_query" (last third). NotFound if a source file is missing.
[[nodiscard]] core::Status ImportAv2(const std::string& from, const std::string& out, std::uint64_t seed);

// KITTI tracking (detections ≥ the PointRCNN logit `score_threshold`): writes kitti_fit.json, kitti_fit.md and kitti_fit.svg.
[[nodiscard]] core::Status ImportKittiTracking(const std::string& from, const std::string& out,
                                                double score_threshold = 2.0);

}  // namespace oltsm::dataset
