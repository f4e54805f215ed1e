#pragma once
// The frame wire shape (DESIGN §6; docs/DATASETS.md "frames file"), written
// with fixed precision through fmt so that the bytes do not depend on the
// locale, the compiler or the standard library: positions %.4f (0.1 mm),
// quaternions %.6f, angles %.4f, scores %.4f, covariances %.6e.

#include <cstdint>
#include <string>
#include <string_view>

#include "core/frame.h"

namespace oltsm::dataset {

// `value` with `precision` decimals; "-0.0000" is written "0.0000".
std::string Fixed(double value, int precision);
// `value` in %.{precision}e form, negative zero written as zero.
std::string Scientific(double value, int precision);
// A JSON string literal (quotes, backslash and control characters escaped).
std::string JsonString(std::string_view text);

struct WireNames {
  std::string body_frame = "base_link";
  std::string camera_frame = "camera";
};

// One frame as the server's POST /v1/maps/{map}/frames body for one frame
// (and one WebSocket message), on one line, without a trailing newline.
// Detections are written in the frame named by frame.detections_frame; the
// covariance (position block of a 6×6 row-major matrix, orientation variance
// 1e6) only when a detection carries one; "odometry" only when
// frame.odom_T_body is set; "orientation" only when attitude.enu_q_body is set.
std::string EncodeFrame(const core::Frame& frame, const WireNames& names = {});

// FNV-1a 64-bit over bytes, chained through `state` (start with kFnvOffset).
inline constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ULL;
std::uint64_t Fnv1a64(std::string_view bytes, std::uint64_t state = kFnvOffset);

}  // namespace oltsm::dataset
