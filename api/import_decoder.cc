// The import decoder (api/import_decoder.h). The rules and messages are
// those of the DOM decoder it replaced (same limits, same JSON pointers; the
// format is described in api/export.h). The first fault in document order
// wins; a syntax error anywhere, or nesting deeper than 32, wins over a
// field fault (as when the whole body was parsed first). Checks that need
// the whole file — an edge's ends, duplicate edges, positions for the edge
// rule, aliases — run once the document has ended.
#include "api/import_decoder.h"

#include <Eigen/Core>
#include <algorithm>
#include <charconv>
#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <system_error>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "api/json_push.h"
#include "core/edge_rule.h"

namespace oltsm::api {

using nlohmann::json;

namespace {

constexpr std::size_t kImportMaxClasses = 4096;
constexpr int kImportMaxDepth = 32;


// σ = 5 cm + 1 % of the range on each axis (as api/export.cc): an imported
// survey's vectors are trusted less than repeated co-observations.
Eigen::Matrix3d ImportRuleCovariance(const Eigen::Vector3d& d) {
  const double sigma = 0.05 + 0.01 * d.norm();
  return Eigen::Matrix3d::Identity() * sigma * sigma;
}

// One scalar SAX event.
struct Scalar {
  enum Kind { kNull, kBool, kInt, kUint, kFloat, kString } kind = kNull;
  bool b = false;
  std::int64_t i = 0;
  std::uint64_t u = 0;
  double d = 0;
  const std::string* s = nullptr;
};

// An edge as read, before the checks that need every node.
struct StreamedEdge {
  ImportEdge edge;
  bool has_d = false;
  bool has_cov = false;
};

class ImportSax final : public JsonEvents {
 public:
  explicit ImportSax(core::MapSettings settings) : settings_(std::move(settings)) {}

  // The parser's events. Each returns true: a field fault is kept and the
  // rest of the document only syntax-checked.
  bool null() override { return OnScalar(Scalar{}); }
  bool boolean(bool v) override { return OnScalar(Scalar{Scalar::kBool, v}); }
  bool number_integer(std::int64_t v) override { return OnScalar(Scalar{Scalar::kInt, false, v}); }
  bool number_unsigned(std::uint64_t v) override { return OnScalar(Scalar{Scalar::kUint, false, 0, v}); }
  bool number_float(double v, const std::string&) override { return OnScalar(Scalar{Scalar::kFloat, false, 0, 0, v}); }
  bool string(std::string& v) override { return OnScalar(Scalar{Scalar::kString, false, 0, 0, 0, &v}); }
  bool start_object(std::size_t) override { return OnOpen(true); }
  bool start_array(std::size_t) override { return OnOpen(false); }
  bool key(std::string& k) override { return OnKey(k); }
  bool end_object() override { return OnEnd(); }
  bool end_array() override { return OnEnd(); }

  // After the whole document parsed: the whole-file checks, then the plan.
  core::Result<ImportPlan> Finish();

 private:
  enum class Where {
    kRoot, kSkip, kExtra, kNodes, kNode, kPosition, kSeen, kEdges, kEdge, kD, kCovariance,
    kAliases, kAlias, kClasses, kComponents,
  };
  struct Level {
    Where where;
    bool is_object;
    std::string pointer;            // this container's JSON pointer
    std::string key;                // objects: the member being read
    std::size_t items = 0;          // arrays: items so far
    std::vector<std::string> keys;  // record objects: members seen (few)
  };
  // x, y, z of a position or a d, and a position's component.
  struct Vec3 {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    bool has[3] = {false, false, false};
    std::optional<std::int64_t> component;
  };

  void Fail(core::Status st) {
    if (status_.ok()) status_ = std::move(st);
  }
  bool failed() const { return !status_.ok(); }
  static std::string At(const Level& l, const std::string& key) { return l.pointer + "/" + key; }

  // Scalar conversions with ObjectReader's messages; nullopt after a Fail.
  std::optional<std::string> AsString(const Scalar& v, const std::string& at, std::size_t max_len) {
    if (v.kind != Scalar::kString) return Fail(core::InvalidArgument("must be a string", at)), std::nullopt;
    if (v.s->size() > max_len) {
      return Fail(core::InvalidArgument("longer than " + std::to_string(max_len) + " bytes", at)), std::nullopt;
    }
    return *v.s;
  }
  std::optional<double> AsNumber(const Scalar& v, const std::string& at) {
    switch (v.kind) {
      case Scalar::kInt: return static_cast<double>(v.i);
      case Scalar::kUint: return static_cast<double>(v.u);
      case Scalar::kFloat: return v.d;  // the parser refuses non-finite numbers
      default: return Fail(core::InvalidArgument("must be a number", at)), std::nullopt;
    }
  }
  std::optional<std::int64_t> AsInt(const Scalar& v, const std::string& at, std::int64_t lo, std::int64_t hi) {
    std::int64_t i = 0;
    if (v.kind == Scalar::kInt) {
      i = v.i;
    } else if (v.kind == Scalar::kUint) {
      if (v.u > static_cast<std::uint64_t>(INT64_MAX)) return Fail(core::InvalidArgument("out of range", at)), std::nullopt;
      i = static_cast<std::int64_t>(v.u);
    } else {
      return Fail(core::InvalidArgument("must be an integer", at)), std::nullopt;
    }
    if (i < lo || i > hi) {
      Fail(core::InvalidArgument("must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", at));
      return std::nullopt;
    }
    return i;
  }

  bool OnScalar(const Scalar& v);
  bool OnOpen(bool is_object);
  bool OnKey(const std::string& k);
  bool OnEnd();
  // A member's value is a scalar / a container: what it is, or a Fail.
  void Member(Level& obj, const Scalar& v);
  std::optional<Where> MemberContainer(Level& obj, bool is_object);
  // An array's item is a scalar / a container.
  void Item(Level& arr, const Scalar& v);
  std::optional<Where> ItemContainer(Level& arr, bool is_object);
  // Counts an array item against its limit; false (after a Fail) beyond it.
  bool CountItem(Level& arr);
  void ExtraValue(json value);
  void EndRecord(const Level& done);

  const core::MapSettings settings_;
  core::Status status_;  // the first field fault
  std::vector<Level> stack_;

  bool has_nodes_ = false;
  bool has_edges_ = false;  // "edges" present: exactly those edges
  ImportPlan plan_;
  std::unordered_map<std::int64_t, std::size_t> index_of_;  // file id → index in plan_.nodes (file order)
  std::vector<StreamedEdge> edges_;
  std::vector<std::pair<std::int64_t, std::int64_t>> aliases_;

  // The record being read.
  ImportNode node_;
  bool node_has_id_ = false;
  bool node_has_class_ = false;
  core::Stamp* seen_stamp_ = nullptr;
  std::string* seen_robot_ = nullptr;
  bool seen_has_sec_ = false;
  Vec3 vec_;
  StreamedEdge edge_;
  bool edge_has_i_ = false;
  bool edge_has_j_ = false;
  Eigen::Matrix3d cov_ = Eigen::Matrix3d::Zero();
  std::int64_t alias_ = 0, survivor_ = 0;
  bool has_alias_ = false, has_survivor_ = false;
  // `extra`, built as a small json (bounded: refused once its text must
  // exceed kImportMaxExtraBytes).
  json extra_;
  std::vector<json*> extra_stack_;
  std::size_t extra_min_bytes_ = 0;  // a lower bound on extra_.dump().size()
};

bool ImportSax::OnKey(const std::string& k) {
  if (failed()) return true;
  Level& obj = stack_.back();
  if (obj.where == Where::kSkip) return true;
  if (obj.where == Where::kExtra) {
    extra_min_bytes_ += k.size() + 3;  // "k":
    obj.key = k;
    return true;
  }
  // nlohmann's DOM kept the last of duplicate members; here a record
  // cannot be read twice, so a duplicate is refused.
  if (std::find(obj.keys.begin(), obj.keys.end(), k) != obj.keys.end()) {
    Fail(core::InvalidArgument("duplicate field", At(obj, k.substr(0, 64))));
    return true;
  }
  obj.keys.push_back(k);
  obj.key = k;
  return true;
}

bool ImportSax::OnScalar(const Scalar& v) {
  if (failed()) return true;
  if (stack_.empty()) {
    Fail(core::InvalidArgument("request body must be a JSON object", ""));
    return true;
  }
  Level& top = stack_.back();
  switch (top.where) {
    case Where::kSkip: return true;
    case Where::kExtra: {
      json value;
      switch (v.kind) {
        case Scalar::kNull: break;
        case Scalar::kBool: value = v.b; break;
        case Scalar::kInt: value = v.i; break;
        case Scalar::kUint: value = v.u; break;
        case Scalar::kFloat: value = v.d; break;
        case Scalar::kString: value = *v.s; extra_min_bytes_ += v.s->size() + 1; break;
      }
      extra_min_bytes_ += 1;
      ExtraValue(std::move(value));
      return true;
    }
    default:
      if (top.is_object) Member(top, v);
      else Item(top, v);
      return true;
  }
}

bool ImportSax::OnOpen(bool is_object) {
  if (failed()) return true;
  if (stack_.empty()) {
    if (!is_object) Fail(core::InvalidArgument("request body must be a JSON object", ""));
    else stack_.push_back(Level{Where::kRoot, true, "", {}, 0, {}});
    return true;
  }
  Level& top = stack_.back();
  if (top.where == Where::kSkip) {
    stack_.push_back(Level{Where::kSkip, is_object, {}, {}, 0, {}});
    return true;
  }
  if (top.where == Where::kExtra) {
    extra_min_bytes_ += 2;
    ExtraValue(is_object ? json::object() : json::array());
    stack_.push_back(Level{Where::kExtra, is_object, top.pointer, {}, 0, {}});
    return true;
  }
  std::optional<Where> child = top.is_object ? MemberContainer(top, is_object) : ItemContainer(top, is_object);
  if (!child) return true;
  const std::string pointer = top.is_object ? At(top, top.key) : top.pointer + "/" + std::to_string(top.items - 1);
  stack_.push_back(Level{*child, is_object, pointer, {}, 0, {}});
  return true;
}

void ImportSax::ExtraValue(json value) {
  if (extra_min_bytes_ > kImportMaxExtraBytes) {
    Fail(core::InvalidArgument("longer than " + std::to_string(kImportMaxExtraBytes) + " bytes",
                               stack_.back().pointer));
    return;
  }
  json& parent = *extra_stack_.back();
  json* slot = nullptr;
  if (parent.is_object()) {
    slot = &(parent[stack_.back().key] = std::move(value));
  } else {
    parent.push_back(std::move(value));
    slot = &parent.back();
  }
  if (slot->is_structured()) extra_stack_.push_back(slot);
}

bool ImportSax::CountItem(Level& arr) {
  std::size_t max = 0;
  switch (arr.where) {
    case Where::kNodes: max = kMaxImportNodes; break;
    case Where::kEdges: max = kMaxImportEdges; break;
    case Where::kAliases: max = kMaxImportNodes; break;
    case Where::kComponents: max = kMaxImportNodes; break;
    case Where::kClasses: max = kImportMaxClasses; break;
    case Where::kCovariance: max = 9; break;
    default: max = SIZE_MAX; break;
  }
  if (++arr.items > max) {
    Fail(core::InvalidArgument("more than " + std::to_string(max) + " items", arr.pointer));
    return false;
  }
  return true;
}

void ImportSax::Item(Level& arr, const Scalar& v) {
  if (!CountItem(arr)) return;
  const std::string at = arr.pointer + "/" + std::to_string(arr.items - 1);
  switch (arr.where) {
    case Where::kClasses: AsString(v, at, 64); return;
    case Where::kComponents: return;  // read and ignored
    case Where::kCovariance: {
      std::optional<double> x = v.kind == Scalar::kNull || v.kind == Scalar::kBool || v.kind == Scalar::kString
                                    ? std::nullopt
                                    : AsNumber(v, at);
      if (!x) return Fail(core::InvalidArgument("must be a finite number", at));
      const std::size_t k = arr.items - 1;
      cov_(static_cast<Eigen::Index>(k / 3), static_cast<Eigen::Index>(k % 3)) = *x;
      return;
    }
    default:  // nodes, edges, aliases: records are objects
      Fail(core::InvalidArgument("must be an object", at));
  }
}

std::optional<ImportSax::Where> ImportSax::ItemContainer(Level& arr, bool is_object) {
  if (!CountItem(arr)) return std::nullopt;
  const std::string at = arr.pointer + "/" + std::to_string(arr.items - 1);
  switch (arr.where) {
    case Where::kComponents: return Where::kSkip;
    case Where::kClasses: return Fail(core::InvalidArgument("must be a string", at)), std::nullopt;
    case Where::kCovariance: return Fail(core::InvalidArgument("must be a finite number", at)), std::nullopt;
    default: break;
  }
  if (!is_object) return Fail(core::InvalidArgument("must be an object", at)), std::nullopt;
  if (arr.where == Where::kNodes) {
    node_ = ImportNode{};
    // The defaults of docs/API.md "Import".
    node_.node.mean_score = 1.0;
    node_.node.observations = 1;
    node_.node.existence_belief = 1.0;
    node_has_id_ = node_has_class_ = false;
    return Where::kNode;
  }
  if (arr.where == Where::kEdges) {
    edge_ = StreamedEdge{};
    edge_has_i_ = edge_has_j_ = false;
    return Where::kEdge;
  }
  has_alias_ = has_survivor_ = false;
  return Where::kAlias;
}

void ImportSax::Member(Level& obj, const Scalar& v) {
  const std::string& k = obj.key;
  const std::string at = At(obj, k);
  if (v.kind == Scalar::kNull) return;  // null is absent, as in ObjectReader
  switch (obj.where) {
    case Where::kRoot:
      if (k == "format") {
        if (auto f = AsString(v, at, 64); f && *f != kExportFormatName) {
          Fail(core::InvalidArgument(std::string("must be \"") + kExportFormatName + "\"", at));
        }
      } else if (k == "format_version") {
        if (auto n = AsInt(v, at, 0, INT32_MAX); n && *n != kExportFormatVersion) {
          Fail(core::InvalidArgument("unsupported format version (this server reads " +
                                         std::to_string(kExportFormatVersion) + ")",
                                     at));
        }
      } else if (k == "revision") {
        AsInt(v, at, 0, INT64_MAX);
      } else if (k == "map") {
        Fail(core::InvalidArgument("must be an object", at));
      } else if (k == "classes" || k == "components" || k == "nodes" || k == "edges" || k == "aliases") {
        Fail(core::InvalidArgument("must be an array", at));
      } else {
        Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64))));
      }
      return;
    case Where::kNode:
      if (k == "id") {
        if (auto id = AsInt(v, at, 1, INT64_MAX)) {
          node_.file_id = *id;
          node_has_id_ = true;
        }
      } else if (k == "class") {
        auto cls = AsString(v, at, 64);
        if (!cls) return;
        node_.node.class_id = settings_.Classify(*cls);
        if (!node_.node.class_id.valid()) {
          return Fail(core::InvalidArgument("'" + *cls + "' is not a landmark class of map '" + settings_.name + "'", at));
        }
        node_has_class_ = true;
      } else if (k == "state") {
        auto state = AsString(v, at, 16);
        if (!state) return;
        if (*state == "active") node_.node.state = core::NodeState::kActive;
        else if (*state == "retired") node_.node.state = core::NodeState::kRetired;
        else Fail(core::InvalidArgument("must be \"active\" or \"retired\"", at));
      } else if (k == "colour") {
        if (auto c = AsString(v, at, 32)) node_.node.colour = std::move(*c);
      } else if (k == "mean_score" || k == "existence_belief") {
        auto x = AsNumber(v, at);
        if (!x) return;
        if (*x < 0 || *x > 1) return Fail(core::InvalidArgument("must be in [0, 1]", at));
        (k == "mean_score" ? node_.node.mean_score : node_.node.existence_belief) = *x;
      } else if (k == "observations" || k == "miss_passes" || k == "miss_sessions") {
        auto n = AsInt(v, at, 0, INT32_MAX);
        if (!n) return;
        (k == "observations" ? node_.node.observations
                             : k == "miss_passes" ? node_.node.miss_passes : node_.node.miss_sessions) = *n;
      } else if (k == "first_seen" || k == "last_seen" || k == "extra" || k == "position") {
        Fail(core::InvalidArgument("must be an object", at));
      } else {
        Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64))));
      }
      return;
    case Where::kSeen:
      if (k == "sec") {
        if (auto s = AsInt(v, at, 0, 100000000000ll)) {
          seen_stamp_->sec = *s;
          seen_has_sec_ = true;
        }
      } else if (k == "nanosec") {
        if (auto n = AsInt(v, at, 0, 999999999)) seen_stamp_->nanosec = static_cast<std::uint32_t>(*n);
      } else if (k == "robot") {
        if (auto r = AsString(v, at, 128)) *seen_robot_ = std::move(*r);
      } else {
        Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64))));
      }
      return;
    case Where::kPosition:
    case Where::kD: {
      const int axis = k == "x" ? 0 : k == "y" ? 1 : k == "z" ? 2 : -1;
      if (axis >= 0) {
        if (auto x = AsNumber(v, at)) {
          vec_.p[axis] = *x;
          vec_.has[axis] = true;
        }
      } else if (obj.where == Where::kPosition && k == "component") {
        if (auto c = AsInt(v, at, 0, INT64_MAX)) vec_.component = *c;
      } else if (obj.where == Where::kPosition && k == "frame_id") {
        AsString(v, at, 160);  // informational: the component names the frame
      } else {
        Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64))));
      }
      return;
    }
    case Where::kEdge:
      if (k == "i" || k == "j") {
        if (auto id = AsInt(v, at, 1, INT64_MAX)) {
          (k == "i" ? edge_.edge.i : edge_.edge.j) = *id;
          (k == "i" ? edge_has_i_ : edge_has_j_) = true;
        }
      } else if (k == "n_obs" || k == "rejected") {
        if (auto n = AsInt(v, at, 0, INT32_MAX)) (k == "n_obs" ? edge_.edge.n_obs : edge_.edge.rejected) = *n;
      } else if (k == "d") {
        Fail(core::InvalidArgument("must be an object", at));
      } else if (k == "covariance") {
        Fail(core::InvalidArgument("must be an array", at));
      } else {
        Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64))));
      }
      return;
    case Where::kAlias:
      if (k == "alias" || k == "survivor") {
        if (auto id = AsInt(v, at, 1, INT64_MAX)) {
          (k == "alias" ? alias_ : survivor_) = *id;
          (k == "alias" ? has_alias_ : has_survivor_) = true;
        }
      } else {
        Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64))));
      }
      return;
    default:
      return;
  }
}

std::optional<ImportSax::Where> ImportSax::MemberContainer(Level& obj, bool is_object) {
  const std::string& k = obj.key;
  const std::string at = At(obj, k);
  auto want_object = [&](Where w) -> std::optional<Where> {
    if (!is_object) return Fail(core::InvalidArgument("must be an object", at)), std::nullopt;
    return w;
  };
  auto want_array = [&](Where w) -> std::optional<Where> {
    if (is_object) return Fail(core::InvalidArgument("must be an array", at)), std::nullopt;
    return w;
  };
  switch (obj.where) {
    case Where::kRoot:
      if (k == "map") return want_object(Where::kSkip);
      if (k == "classes") return want_array(Where::kClasses);
      if (k == "components") return want_array(Where::kComponents);
      if (k == "nodes") return has_nodes_ = true, want_array(Where::kNodes);
      if (k == "edges") return has_edges_ = true, want_array(Where::kEdges);
      if (k == "aliases") return want_array(Where::kAliases);
      if (k == "format" || k == "format_version" || k == "revision") break;
      return Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64)))), std::nullopt;
    case Where::kNode:
      if (k == "position") {
        vec_ = Vec3{};
        return want_object(Where::kPosition);
      }
      if (k == "first_seen" || k == "last_seen") {
        seen_stamp_ = k == "first_seen" ? &node_.node.first_seen : &node_.node.last_seen;
        seen_robot_ = k == "first_seen" ? &node_.node.first_robot : &node_.node.last_robot;
        seen_has_sec_ = false;
        return want_object(Where::kSeen);
      }
      if (k == "extra") {
        if (!is_object) return want_object(Where::kExtra);
        extra_ = json::object();
        extra_stack_.clear();
        extra_min_bytes_ = 2;
        extra_stack_.push_back(&extra_);
        return Where::kExtra;
      }
      if (k == "id" || k == "class" || k == "state" || k == "colour" || k == "mean_score" ||
          k == "existence_belief" || k == "observations" || k == "miss_passes" || k == "miss_sessions") {
        break;
      }
      return Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64)))), std::nullopt;
    case Where::kEdge:
      if (k == "d") {
        vec_ = Vec3{};
        return want_object(Where::kD);
      }
      if (k == "covariance") {
        cov_.setZero();
        return want_array(Where::kCovariance);
      }
      if (k == "i" || k == "j" || k == "n_obs" || k == "rejected") break;
      return Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64)))), std::nullopt;
    case Where::kAlias:
      if (k == "alias" || k == "survivor") break;
      return Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64)))), std::nullopt;
    case Where::kSeen:
      if (k == "sec" || k == "nanosec" || k == "robot") break;
      return Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64)))), std::nullopt;
    case Where::kPosition:
    case Where::kD:
      if (k == "x" || k == "y" || k == "z" || (obj.where == Where::kPosition && (k == "component" || k == "frame_id"))) {
        break;
      }
      return Fail(core::InvalidArgument("unknown field", At(obj, k.substr(0, 64)))), std::nullopt;
    default:
      break;
  }
  // A container where a scalar belongs: the scalar's type message.
  Scalar as_container;
  as_container.kind = Scalar::kBool;  // neither string, number nor null
  const bool wants_string = k == "format" || k == "class" || k == "state" || k == "colour" || k == "robot" ||
                            k == "frame_id";
  const bool wants_number = k == "x" || k == "y" || k == "z" || k == "mean_score" || k == "existence_belief";
  Fail(core::InvalidArgument(wants_string ? "must be a string" : wants_number ? "must be a number" : "must be an integer",
                             at));
  return std::nullopt;
}

bool ImportSax::OnEnd() {
  if (failed()) return true;
  Level done = std::move(stack_.back());
  stack_.pop_back();
  if (done.where == Where::kExtra) {
    extra_stack_.pop_back();
    if (extra_stack_.empty()) {  // the extra object itself ended
      node_.node.extra_json = extra_.dump();
      extra_ = json();
      if (node_.node.extra_json.size() > kImportMaxExtraBytes) {
        Fail(core::InvalidArgument("longer than " + std::to_string(kImportMaxExtraBytes) + " bytes", done.pointer));
      }
    }
    return true;
  }
  EndRecord(done);
  return true;
}

void ImportSax::EndRecord(const Level& done) {
  const std::string& at = done.pointer;
  switch (done.where) {
    case Where::kPosition:
    case Where::kD: {
      static const char* kAxis[] = {"x", "y", "z"};
      for (int a = 0; a < 3; ++a) {
        if (!vec_.has[a]) return Fail(core::InvalidArgument("required field is missing", at + "/" + kAxis[a]));
      }
      const double max_abs = done.where == Where::kPosition ? kImportMaxCoordinateM : kImportMaxEdgeM;
      if (vec_.p.cwiseAbs().maxCoeff() > max_abs) {
        return Fail(core::InvalidArgument("a coordinate is larger than " + ShortestNumber(max_abs) + " m", at));
      }
      if (done.where == Where::kPosition) {
        node_.position = vec_.p;
        node_.component = vec_.component;
      } else {
        edge_.edge.d = vec_.p;
        edge_.has_d = true;
      }
      return;
    }
    case Where::kSeen:
      if (!seen_has_sec_) return Fail(core::InvalidArgument("required field is missing", at + "/sec"));
      return;
    case Where::kCovariance: {
      if (done.items != 9) return Fail(core::InvalidArgument("must hold 9 numbers (3×3, row-major)", at));
      const double scale = std::max(1e-12, cov_.diagonal().cwiseAbs().maxCoeff());
      if ((cov_ - cov_.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) {
        return Fail(core::InvalidArgument("must be symmetric", at));
      }
      if (cov_.diagonal().minCoeff() <= 0) {
        return Fail(core::InvalidArgument("variances (the diagonal) must be > 0", at));
      }
      edge_.edge.cov = cov_;
      edge_.has_cov = true;
      return;
    }
    case Where::kNode: {
      if (!node_has_id_) return Fail(core::InvalidArgument("required field is missing", at + "/id"));
      if (!node_has_class_) return Fail(core::InvalidArgument("required field is missing", at + "/class"));
      if (node_.node.last_seen < node_.node.first_seen) {
        return Fail(core::InvalidArgument("must not be before first_seen", at + "/last_seen"));
      }
      if (!index_of_.emplace(node_.file_id, plan_.nodes.size()).second) {
        return Fail(core::InvalidArgument("duplicate node id " + std::to_string(node_.file_id), at + "/id"));
      }
      plan_.nodes.push_back(std::move(node_));
      return;
    }
    case Where::kEdge:
      if (!edge_has_i_) return Fail(core::InvalidArgument("required field is missing", at + "/i"));
      if (!edge_has_j_) return Fail(core::InvalidArgument("required field is missing", at + "/j"));
      edges_.push_back(edge_);
      return;
    case Where::kAlias:
      if (!has_alias_) return Fail(core::InvalidArgument("required field is missing", at + "/alias"));
      if (!has_survivor_) return Fail(core::InvalidArgument("required field is missing", at + "/survivor"));
      aliases_.emplace_back(alias_, survivor_);
      return;
    case Where::kRoot:
      if (!has_nodes_) Fail(core::InvalidArgument("required field is missing", "/nodes"));
      return;
    default:
      return;
  }
}

core::Result<ImportPlan> ImportSax::Finish() {
  if (!status_.ok()) return status_;

  if (has_edges_) {
    // Stored once with i < j (DESIGN §1). A duplicate is the second
    // occurrence of a pair, reported at the first such edge in file order.
    std::vector<std::tuple<std::int64_t, std::int64_t, std::size_t>> pairs;
    pairs.reserve(edges_.size());
    for (std::size_t k = 0; k < edges_.size(); ++k) {
      const auto [lo, hi] = std::minmax(edges_[k].edge.i, edges_[k].edge.j);
      pairs.emplace_back(lo, hi, k);
    }
    std::sort(pairs.begin(), pairs.end());
    std::size_t first_duplicate = SIZE_MAX;
    for (std::size_t q = 1; q < pairs.size(); ++q) {
      if (std::get<0>(pairs[q]) == std::get<0>(pairs[q - 1]) && std::get<1>(pairs[q]) == std::get<1>(pairs[q - 1])) {
        first_duplicate = std::min(first_duplicate, std::get<2>(pairs[q]));
      }
    }
    pairs = {};
    plan_.edges.reserve(edges_.size());
    for (std::size_t k = 0; k < edges_.size(); ++k) {
      const std::string at = "/edges/" + std::to_string(k);
      StreamedEdge& s = edges_[k];
      ImportEdge& e = s.edge;
      auto ii = index_of_.find(e.i);
      if (ii == index_of_.end()) return core::InvalidArgument("no node with this id in the file", at + "/i");
      auto jj = index_of_.find(e.j);
      if (jj == index_of_.end()) return core::InvalidArgument("no node with this id in the file", at + "/j");
      if (e.i == e.j) return core::InvalidArgument("an edge joins two different nodes", at + "/j");
      if (!s.has_d) {
        const ImportNode& ni = plan_.nodes[ii->second];
        const ImportNode& nj = plan_.nodes[jj->second];
        if (!ni.position || !nj.position || ni.component.value_or(0) != nj.component.value_or(0)) {
          return core::InvalidArgument("required unless both ends have positions in the same component", at + "/d");
        }
        e.d = *nj.position - *ni.position;
        if (e.d.norm() > kImportMaxEdgeM) {
          return core::InvalidArgument("longer than " + ShortestNumber(kImportMaxEdgeM) + " m", at + "/d");
        }
      }
      if (e.i > e.j) {
        std::swap(e.i, e.j);
        e.d = -e.d;
      }
      if (!s.has_cov) e.cov = ImportRuleCovariance(e.d);
      if (k == first_duplicate) {
        return core::InvalidArgument("duplicate edge between " + std::to_string(e.i) + " and " + std::to_string(e.j), at);
      }
      plan_.edges.push_back(e);
    }
    edges_ = {};
  } else {
    // No edges given: the edge rule over the positions, per file component
    // (positions of different components are in unrelated frames).
    std::map<std::int64_t, std::vector<std::size_t>> by_component;
    for (std::size_t k = 0; k < plan_.nodes.size(); ++k) {
      if (!plan_.nodes[k].position) {
        return core::InvalidArgument("required when the file has no edges", "/nodes/" + std::to_string(k) + "/position");
      }
      by_component[plan_.nodes[k].component.value_or(0)].push_back(k);
    }
    const core::EdgeRule rule{settings_.thresholds.knn, settings_.thresholds.edge_max_range_m};
    for (const auto& [_, members] : by_component) {
      std::vector<core::EdgeRulePoint> points;
      points.reserve(members.size());
      for (std::size_t k : members) {
        points.push_back({*plan_.nodes[k].position, plan_.nodes[k].node.state == core::NodeState::kActive});
      }
      for (auto [a, b] : core::ConnectByEdgeRule(points, rule)) {
        const ImportNode& na = plan_.nodes[members[a]];
        const ImportNode& nb = plan_.nodes[members[b]];
        ImportEdge e;
        e.i = na.file_id;
        e.j = nb.file_id;
        e.d = *nb.position - *na.position;
        if (e.i > e.j) {
          std::swap(e.i, e.j);
          e.d = -e.d;
        }
        e.cov = ImportRuleCovariance(e.d);
        e.n_obs = 1;
        e.from_rule = true;
        plan_.edges.push_back(e);
        ++plan_.rule_edges;
      }
    }
  }

  std::unordered_set<std::int64_t> seen_alias;
  for (std::size_t k = 0; k < aliases_.size(); ++k) {
    const std::string at = "/aliases/" + std::to_string(k);
    const auto [alias, survivor] = aliases_[k];
    if (index_of_.count(alias)) return core::InvalidArgument("an alias may not also be a node id", at + "/alias");
    if (!index_of_.count(survivor)) return core::InvalidArgument("no node with this id in the file", at + "/survivor");
    if (!seen_alias.insert(alias).second) return core::InvalidArgument("duplicate alias", at + "/alias");
    plan_.aliases.emplace_back(alias, survivor);
  }
  std::sort(plan_.nodes.begin(), plan_.nodes.end(),
            [](const ImportNode& a, const ImportNode& b) { return a.file_id < b.file_id; });
  return std::move(plan_);
}

}  // namespace

struct ImportDecoder::Impl {
  explicit Impl(core::MapSettings settings) : sax(std::move(settings)), parser(sax, kImportMaxDepth) {}
  ImportSax sax;
  JsonPushParser parser;
  bool finished = false;
};

ImportDecoder::ImportDecoder(core::MapSettings settings) : impl_(std::make_unique<Impl>(std::move(settings))) {}
ImportDecoder::~ImportDecoder() = default;

core::Status ImportDecoder::Feed(std::string_view bytes) { return impl_->parser.Feed(bytes); }

core::Result<ImportPlan> ImportDecoder::Finish() {
  if (impl_->finished) return core::Internal("ImportDecoder::Finish called twice");
  impl_->finished = true;
  OLTSM_RETURN_IF_ERROR(impl_->parser.Finish());
  return impl_->sax.Finish();
}

core::Result<ImportPlan> ImportPlanFromText(std::string_view body, const core::MapSettings& settings) {
  ImportDecoder decoder(settings);
  OLTSM_RETURN_IF_ERROR(decoder.Feed(body));
  return decoder.Finish();
}

}  // namespace oltsm::api
