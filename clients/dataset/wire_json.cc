#include "clients/dataset/wire_json.h"

#include <fmt/format.h>

#include <cmath>

namespace oltsm::dataset {
namespace {

bool IsNegativeZeroText(const std::string& s) {
  if (s.empty() || s[0] != '-') return false;
  for (std::size_t i = 1; i < s.size(); ++i) {
    const char c = s[i];
    if (c == 'e' || c == 'E') break;
    if (c != '0' && c != '.') return false;
  }
  return true;
}

std::string Vec3(const Eigen::Vector3d& v) {
  return fmt::format(R"({{"x":{},"y":{},"z":{}}})", Fixed(v.x(), 4), Fixed(v.y(), 4), Fixed(v.z(), 4));
}

std::string Quat(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  // One sign per rotation: w ≥ 0 keeps the text unique.
  if (q.w() < 0) q.coeffs() *= -1.0;
  return fmt::format(R"({{"x":{},"y":{},"z":{},"w":{}}})", Fixed(q.x(), 6), Fixed(q.y(), 6),
                     Fixed(q.z(), 6), Fixed(q.w(), 6));
}

std::string StampJson(const core::Stamp& s) { return fmt::format(R"({{"sec":{},"nanosec":{}}})", s.sec, s.nanosec); }

std::string Covariance36(const Eigen::Matrix3d& position_cov) {
  std::string out = "[";
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 6; ++c) {
      double v = 0.0;
      if (r < 3 && c < 3) v = position_cov(r, c);
      if (r >= 3 && r == c) v = 1e6;  // orientation unknown
      if (r + c > 0) out += ',';
      out += Scientific(v, 6);
    }
  }
  out += ']';
  return out;
}

}  // namespace

std::string Fixed(double value, int precision) {
  std::string s = fmt::format("{:.{}f}", value, precision);
  if (IsNegativeZeroText(s)) s.erase(0, 1);
  return s;
}

std::string Scientific(double value, int precision) {
  std::string s = fmt::format("{:.{}e}", value, precision);
  if (IsNegativeZeroText(s)) s.erase(0, 1);
  return s;
}

std::string JsonString(std::string_view text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          out += fmt::format("\\u{:04x}", static_cast<int>(c));
        } else {
          out += c;
        }
    }
  }
  out += '"';
  return out;
}

std::string EncodeFrame(const core::Frame& frame, const WireNames& names) {
  std::string out = fmt::format(R"({{"robot_id":{},"boot_id":{},"seq":{},"stamp":{})",
                                JsonString(frame.robot_id), JsonString(frame.boot_id), frame.seq,
                                StampJson(frame.stamp));
  if (frame.attitude.compass_heading_deg) {
    out += fmt::format(R"(,"compass_heading_deg":{})", Fixed(*frame.attitude.compass_heading_deg, 4));
  }
  if (frame.attitude.enu_q_body) out += fmt::format(R"(,"orientation":{})", Quat(*frame.attitude.enu_q_body));
  const Eigen::Isometry3d& T = frame.extrinsics.body_T_cam;
  out += fmt::format(
      R"(,"extrinsics":{{"header":{{"frame_id":{}}},"child_frame_id":{},"transform":{{"translation":{},"rotation":{}}}}})",
      JsonString(names.body_frame), JsonString(names.camera_frame), Vec3(T.translation()),
      Quat(Eigen::Quaterniond(T.rotation())));
  if (frame.odom_T_body) {
    out += fmt::format(R"(,"odometry":{{"pose":{{"position":{},"orientation":{}}}}})",
                       Vec3(frame.odom_T_body->translation()),
                       Quat(Eigen::Quaterniond(frame.odom_T_body->rotation())));
  }
  const std::string& det_frame =
      frame.detections_frame == core::SensorFrame::kCamera ? names.camera_frame : names.body_frame;
  out += fmt::format(R"(,"detections":{{"header":{{"stamp":{},"frame_id":{}}},"detections":[)",
                     StampJson(frame.stamp), JsonString(det_frame));
  const std::string identity = R"({"x":0,"y":0,"z":0,"w":1})";
  for (std::size_t i = 0; i < frame.detections.size(); ++i) {
    const core::Detection& d = frame.detections[i];
    if (i > 0) out += ',';
    out += fmt::format(R"({{"results":[{{"hypothesis":{{"class_id":{},"score":{}}})", JsonString(d.class_name),
                       Fixed(d.score, 4));
    if (d.covariance) {
      out += fmt::format(R"(,"pose":{{"pose":{{"position":{},"orientation":{}}},"covariance":{}}})",
                         Vec3(d.centre), identity, Covariance36(*d.covariance));
    }
    out += fmt::format(R"(}}],"bbox":{{"center":{{"position":{},"orientation":{}}})", Vec3(d.centre), identity);
    if (d.size) out += fmt::format(R"(,"size":{})", Vec3(*d.size));
    out += '}';
    if (!d.colour.empty()) out += fmt::format(R"(,"colour":{})", JsonString(d.colour));
    out += '}';
  }
  out += "]}}";
  return out;
}

std::uint64_t Fnv1a64(std::string_view bytes, std::uint64_t state) {
  for (const char c : bytes) {
    state ^= static_cast<unsigned char>(c);
    state *= 0x100000001b3ULL;
  }
  return state;
}

}  // namespace oltsm::dataset
