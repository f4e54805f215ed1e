#include "api/frame_json.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "api/json_util.h"
#include "api/simdjson_dom.h"

namespace oltsm::api {

using core::InvalidArgument;
using nlohmann::json;

namespace {

// One decoder for both DOMs (BasicObjectReader<Dom>): nlohmann's for a frame
// inside a larger body (localize), simdjson's for the frame path's text.
template <class Dom>
struct FrameDecoder {
  using Reader = BasicObjectReader<Dom>;
  using Value = typename Dom::Value;

  static Eigen::Vector3d ReadVec3(Reader& parent, std::string_view key, bool required) {
    auto v = parent.Object(key, required);
    if (!v) return Eigen::Vector3d::Zero();
    Reader r(*v, parent, std::string(key));
    Eigen::Vector3d out(r.Number("x"), r.Number("y"), r.Number("z"));
    if (core::Status st = r.Finish(); !st.ok()) parent.Fail(st);
    return out;
  }

  static std::optional<Eigen::Quaterniond> ReadQuat(Reader& parent, std::string_view key, bool required) {
    auto v = parent.Object(key, required);
    if (!v) return std::nullopt;
    Reader r(*v, parent, std::string(key));
    const double x = r.Number("x"), y = r.Number("y"), z = r.Number("z"), w = r.Number("w");
    if (core::Status st = r.Finish(); !st.ok()) {
      parent.Fail(st);
      return std::nullopt;
    }
    const double norm = std::sqrt(x * x + y * y + z * z + w * w);
    if (std::abs(norm - 1.0) > 1e-3) {
      parent.Fail(InvalidArgument("quaternion must have unit norm (got " + std::to_string(norm) + ")",
                                  parent.Pointer(key)));
      return std::nullopt;
    }
    return Eigen::Quaterniond(w, x, y, z).normalized();
  }

  static core::Stamp ReadStamp(Reader& parent, std::string_view key, bool required) {
    auto v = parent.Object(key, required);
    if (!v) return {};
    Reader r(*v, parent, std::string(key));
    core::Stamp s;
    s.sec = r.Int("sec", 0, std::int64_t{1} << 40);
    s.nanosec = static_cast<std::uint32_t>(r.Int("nanosec", 0, 999999999));
    if (core::Status st = r.Finish(); !st.ok()) parent.Fail(st);
    return s;
  }

  // covariance: 36 finite numbers, row-major 6x6; the position block kept.
  static void ReadCovariance(Reader& pr, core::Detection* out) {
    auto cov = pr.Array("covariance", false, 36);
    if (!cov) return;
    if (Dom::Size(*cov) != 36) {
      pr.Fail(InvalidArgument("covariance must have 36 numbers (row-major 6x6)", pr.Pointer("covariance")));
      return;
    }
    double e[36];
    Dom::ForEachItem(*cov, [&](std::size_t k, const Value& item) {
      if (!Dom::IsNumber(item) || !std::isfinite(Dom::Double(item))) {
        pr.Fail(InvalidArgument("must be a finite number", pr.Pointer("covariance") + "/" + std::to_string(k)));
        return false;
      }
      e[k] = Dom::Double(item);
      return true;
    });
    if (!pr.ok()) return;
    Eigen::Matrix3d c;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) c(i, j) = e[i * 6 + j];
    }
    out->covariance = c;
  }

  static void ReadDetection(const Value& value, Reader& parent, std::size_t index, core::Detection* out) {
    Reader r(value, parent, std::string("detections/").append(std::to_string(index)));
    auto results = r.Array("results", true, 16);
    if (results && Dom::Size(*results) == 0) {
      r.Fail(InvalidArgument("at least one result is required", r.Pointer("results")));
    }
    if (results && r.ok()) {
      // Further hypotheses (results[1..]) are accepted and ignored.
      Dom::ForEachItem(*results, [&](std::size_t, const Value& first) {
        Reader res(first, r, "results/0");
        if (auto h = res.Object("hypothesis", true)) {
          Reader hr(*h, res, "hypothesis");
          out->class_name = hr.String("class_id", 64);
          out->score = hr.Number("score");
          if (core::Status st = hr.Finish(); !st.ok()) res.Fail(st);
        }
        if (auto p = res.Object("pose", false)) {
          Reader pr(*p, res, "pose");
          if (auto inner = pr.Object("pose", false)) {
            Reader ir(*inner, pr, "pose");
            ReadVec3(ir, "position", false);
            ReadQuat(ir, "orientation", false);
            if (core::Status st = ir.Finish(); !st.ok()) pr.Fail(st);
          }
          ReadCovariance(pr, out);
          if (core::Status st = pr.Finish(); !st.ok()) res.Fail(st);
        }
        if (core::Status st = res.Finish(); !st.ok()) r.Fail(st);
        return false;
      });
    }
    if (auto bbox = r.Object("bbox", true)) {
      Reader br(*bbox, r, "bbox");
      if (auto center = br.Object("center", true)) {
        Reader cr(*center, br, "center");
        out->centre = ReadVec3(cr, "position", true);
        ReadQuat(cr, "orientation", false);
        if (core::Status st = cr.Finish(); !st.ok()) br.Fail(st);
      }
      if (br.Has("size")) out->size = ReadVec3(br, "size", true);
      else br.Accept("size");
      if (core::Status st = br.Finish(); !st.ok()) r.Fail(st);
    }
    r.OptString("id", 128);
    out->colour = r.OptString("colour", 32).value_or("");
    if (core::Status st = r.Finish(); !st.ok()) parent.Fail(st);
  }

  static core::Result<core::Frame> Frame(const Value& value, const std::string& pointer,
                                         const core::MapSettings& settings) {
    core::Frame f;
    Reader r(value, pointer);
    f.robot_id = r.String("robot_id", 128);
    f.boot_id = r.String("boot_id", 128);
    f.seq = r.Int("seq", 0, std::int64_t{1} << 53);
    f.stamp = ReadStamp(r, "stamp", true);
    if (auto heading = r.OptNumber("compass_heading_deg")) f.attitude.compass_heading_deg = *heading;
    if (r.Has("orientation")) f.attitude.enu_q_body = ReadQuat(r, "orientation", true);
    else r.Accept("orientation");
    if (r.ok() && !f.attitude.compass_heading_deg && !f.attitude.enu_q_body) {
      r.Fail(InvalidArgument("a heading is required: compass_heading_deg or orientation",
                             r.Pointer("compass_heading_deg")));
    }

    std::string body_frame = "base_link", camera_frame = "camera";
    if (auto ext = r.Object("extrinsics", true)) {
      Reader er(*ext, r, "extrinsics");
      if (auto header = er.Object("header", true)) {
        Reader hr(*header, er, "header");
        body_frame = hr.String("frame_id", 128);
        ReadStamp(hr, "stamp", false);
        if (core::Status st = hr.Finish(); !st.ok()) er.Fail(st);
      }
      camera_frame = er.String("child_frame_id", 128);
      if (auto tf = er.Object("transform", true)) {
        Reader tr(*tf, er, "transform");
        const Eigen::Vector3d t = ReadVec3(tr, "translation", true);
        const auto q = ReadQuat(tr, "rotation", true);
        if (core::Status st = tr.Finish(); !st.ok()) er.Fail(st);
        f.extrinsics.body_T_cam.setIdentity();
        if (q) f.extrinsics.body_T_cam.linear() = q->toRotationMatrix();
        f.extrinsics.body_T_cam.translation() = t;
      }
      if (core::Status st = er.Finish(); !st.ok()) r.Fail(st);
      if (r.ok() && body_frame == camera_frame) {
        r.Fail(InvalidArgument("body and camera frames must differ", er.Pointer("child_frame_id")));
      }
    }

    if (auto odom = r.Object("odometry", false)) {
      Reader orr(*odom, r, "odometry");
      if (auto pose = orr.Object("pose", true)) {
        Reader pr(*pose, orr, "pose");
        const Eigen::Vector3d p = ReadVec3(pr, "position", true);
        const auto q = ReadQuat(pr, "orientation", true);
        if (core::Status st = pr.Finish(); !st.ok()) orr.Fail(st);
        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
        if (q) T.linear() = q->toRotationMatrix();
        T.translation() = p;
        f.odom_T_body = T;
      }
      if (core::Status st = orr.Finish(); !st.ok()) r.Fail(st);
    }

    if (auto dets = r.Object("detections", true)) {
      Reader dr(*dets, r, "detections");
      if (auto header = dr.Object("header", true)) {
        Reader hr(*header, dr, "header");
        const std::string frame_id = hr.String("frame_id", 128);
        ReadStamp(hr, "stamp", false);
        if (core::Status st = hr.Finish(); !st.ok()) dr.Fail(st);
        if (dr.ok()) {
          if (frame_id == body_frame) f.detections_frame = core::SensorFrame::kBody;
          else if (frame_id == camera_frame) f.detections_frame = core::SensorFrame::kCamera;
          else dr.Fail(InvalidArgument("frame_id must name the body (" + body_frame + ") or the camera (" +
                                           camera_frame + ") frame of the extrinsics",
                                       hr.Pointer("frame_id")));
        }
      }
      if (auto list = dr.Array("detections", true, kMaxDetectionsPerFrame)) {
        f.detections.resize(Dom::Size(*list));
        Dom::ForEachItem(*list, [&](std::size_t i, const Value& item) {
          if (!dr.ok()) return false;
          ReadDetection(item, dr, i, &f.detections[i]);
          return dr.ok();
        });
      }
      if (core::Status st = dr.Finish(); !st.ok()) r.Fail(st);
    }
    OLTSM_RETURN_IF_ERROR(r.Finish());
    if (core::Status st = core::ValidateFrame(f, settings); !st.ok()) return st.WithFieldPrefix(pointer);
    return f;
  }

  // One frame object, or {"frames": [ ... ]}.
  static core::Result<std::vector<core::Frame>> Body(const Value& body, const core::MapSettings& settings,
                                                     bool* batch) {
    std::vector<core::Frame> frames;
    *batch = false;
    if (Dom::IsObject(body)) {
      if (auto list = Dom::Find(body, "frames")) {
        *batch = true;
        core::Status extra;
        Dom::ForEachKey(body, [&](std::string_view key) {
          if (key == "frames") return true;
          extra = InvalidArgument("unknown field", std::string("/").append(key));
          return false;
        });
        OLTSM_RETURN_IF_ERROR(extra);
        if (!Dom::IsArray(*list)) return InvalidArgument("must be an array", "/frames");
        if (Dom::Size(*list) == 0) return InvalidArgument("at least one frame is required", "/frames");
        if (Dom::Size(*list) > kMaxFramesPerBatch) {
          return InvalidArgument("more than " + std::to_string(kMaxFramesPerBatch) + " frames", "/frames");
        }
        frames.reserve(Dom::Size(*list));
        core::Status failed;
        Dom::ForEachItem(*list, [&](std::size_t i, const Value& item) {
          auto f = Frame(item, std::string("/frames/").append(std::to_string(i)), settings);
          if (!f.ok()) {
            failed = f.status();
            return false;
          }
          frames.push_back(std::move(*f));
          return true;
        });
        OLTSM_RETURN_IF_ERROR(failed);
        return frames;
      }
    }
    auto f = Frame(body, "", settings);
    if (!f.ok()) return f.status();
    frames.push_back(std::move(*f));
    return frames;
  }
};

using NlohmannFrames = FrameDecoder<NlohmannDom>;
using SimdjsonFrames = FrameDecoder<SimdjsonDom>;

// The I/O thread's parser: its buffers are kept from one body to the next
// (they grow to the largest body the thread has parsed, at most the body
// limit). Elements it returns are valid until its next parse. It refuses
// nesting deeper than kMaxJsonDepth itself (as CheckJsonDepth would, without
// a second pass over the bytes).
simdjson::dom::parser& ThreadParser() {
  thread_local simdjson::dom::parser parser = [] {
    simdjson::dom::parser p;
    // Only out of memory for 4 KB fails this; the first parse then
    // allocates again, with simdjson's default depth.
    const simdjson::error_code allocated = p.allocate(simdjson::SIMDJSON_PADDING * 64, kMaxJsonDepth);
    (void)allocated;
    return p;
  }();
  return parser;
}

// Parses `text` with simdjson; nullopt when simdjson refuses it (a syntax
// error, nesting past kMaxJsonDepth, an integer past 64 bits): the caller
// hands such a text to ParseJsonBody.
std::optional<simdjson::dom::element> ParseText(std::string_view text) {
  simdjson::dom::element root;
  if (ThreadParser().parse(text.data(), text.size(), true).get(root) != simdjson::SUCCESS) return std::nullopt;
  return root;
}

}  // namespace

core::Result<core::Frame> FrameFromJson(const json& value, const std::string& pointer,
                                        const core::MapSettings& settings) {
  return NlohmannFrames::Frame(value, pointer, settings);
}

core::Result<std::vector<core::Frame>> FramesFromBody(const json& body, const core::MapSettings& settings) {
  bool batch = false;
  return NlohmannFrames::Body(body, settings, &batch);
}

core::Result<std::vector<core::Frame>> FramesFromText(std::string_view text, const core::MapSettings& settings,
                                                      bool* batch) {
  auto parsed = ParseText(text);
  if (!parsed) {
    // simdjson refused it: nlohmann says why (the byte offset), or, for the
    // few documents it accepts that simdjson does not (integers past 64
    // bits), decodes it as any other body is decoded.
    auto body = ParseJsonBody(std::string(text));
    if (!body.ok()) return body.status();
    return NlohmannFrames::Body(*body, settings, batch);
  }
  if (!SimdjsonDom::IsObject(*parsed)) return InvalidArgument("request body must be a JSON object", "");
  return SimdjsonFrames::Body(*parsed, settings, batch);
}

FrameMessage FrameMessageFromText(std::string_view text, const core::MapSettings& settings) {
  FrameMessage m;
  auto parsed = ParseText(text);
  // Reads what the stream needs around the frame, then the frame.
  auto read = [&](auto dom, const auto& value) {
    using Dom = decltype(dom);
    if (!Dom::IsObject(value)) {
      m.status = InvalidArgument("message must be a JSON object", "");
      return;
    }
    m.is_object = true;
    if (auto id = Dom::Find(value, "robot_id"); id && Dom::IsString(*id)) m.robot_id = std::string(Dom::String(*id));
    std::int64_t seq = 0;
    if (auto s = Dom::Find(value, "seq"); s && Dom::IsInteger(*s) && Dom::Int64(*s, &seq)) m.seq = seq;
    auto f = FrameDecoder<Dom>::Frame(value, "", settings);
    if (!f.ok()) m.status = f.status();
    else m.frame = std::move(*f);
  };
  if (parsed) {
    read(SimdjsonDom{}, *parsed);
    return m;
  }
  auto body = ParseJsonBody(std::string(text), kMaxJsonDepth, false);
  if (!body.ok()) {
    m.status = body.status();
    return m;
  }
  read(NlohmannDom{}, *body);
  return m;
}

}  // namespace oltsm::api
