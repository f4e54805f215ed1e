#pragma once
// Strict JSON reading for request bodies: parse with limits, then read fields
// through ObjectReader, which names every fault by its JSON pointer and
// refuses unknown fields. The only place the API touches nlohmann's
// exceptions.

#include <nlohmann/json.hpp>
#include <optional>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::api {

// InvalidArgument if `body` nests brackets deeper than `max_depth` (counted
// outside strings), checked before anything is parsed or built for it.
core::Status CheckJsonDepth(std::string_view body, int max_depth);

// Parses `body` as JSON. InvalidArgument for invalid JSON (with the byte
// offset), nesting deeper than `max_depth`, or a non-object top level when
// `require_object`.
inline constexpr int kMaxJsonDepth = 32;
core::Result<nlohmann::json> ParseJsonBody(const std::string& body, int max_depth = kMaxJsonDepth,
                                           bool require_object = true);

// Appends `s` to `out` as a JSON string literal (quotes included), as
// nlohmann writes one: '"', '\\' and control characters escaped (\b \f \n \r
// \t, else \u00xx), well-formed UTF-8 kept as it is. Any other byte — `s`
// may be whatever a client sent — becomes \ufffd, so the result is valid
// JSON for any input.
void AppendJsonString(std::string& out, std::string_view s);

// UnsupportedMediaType unless the content type is application/json (parameters
// such as charset=utf-8 allowed). An empty content type is accepted.
core::Status CheckJsonContentType(const std::string& content_type);

// How BasicObjectReader sees a DOM. NlohmannDom is nlohmann::json's; the
// frame path's simdjson DOM has its own (api/simdjson_dom.h). `Value` is a
// node, `Opt` what a lookup returns (false when absent, `*opt` the node).
struct NlohmannDom {
  using Value = nlohmann::json;
  using Ref = const nlohmann::json*;  // what a reader holds
  using Opt = const nlohmann::json*;  // nullptr: absent
  static Ref RefOf(const Value& v) { return &v; }
  static const Value& Deref(Ref r) { return *r; }
  static bool IsObject(const Value& v) { return v.is_object(); }
  static bool IsArray(const Value& v) { return v.is_array(); }
  static bool IsString(const Value& v) { return v.is_string(); }
  static bool IsNumber(const Value& v) { return v.is_number(); }
  static bool IsInteger(const Value& v) { return v.is_number_integer(); }
  static bool IsBool(const Value& v) { return v.is_boolean(); }
  static bool IsNull(const Value& v) { return v.is_null(); }
  static std::string_view String(const Value& v) { return v.get_ref<const std::string&>(); }
  static double Double(const Value& v) { return v.get<double>(); }
  static bool Bool(const Value& v) { return v.get<bool>(); }
  // An integer as int64; false when it is above INT64_MAX.
  static bool Int64(const Value& v, std::int64_t* out) {
    if (v.is_number_unsigned()) {
      const auto u = v.get<std::uint64_t>();
      if (u > static_cast<std::uint64_t>(INT64_MAX)) return false;
      *out = static_cast<std::int64_t>(u);
      return true;
    }
    *out = v.get<std::int64_t>();
    return true;
  }
  static std::size_t Size(const Value& v) { return v.size(); }
  // The member `key`, also giving the key as the DOM holds it (it outlives
  // the caller's).
  static Opt FindMember(const Value& object, std::string_view key, std::string_view* held) {
    auto it = object.find(key);
    if (it == object.end()) return nullptr;
    *held = it.key();
    return &*it;
  }
  static Opt Find(const Value& object, std::string_view key) {
    std::string_view held;
    return FindMember(object, key, &held);
  }
  // f(key) for every member, in the DOM's order, until f returns false. The
  // key lives as long as the DOM.
  template <class F>
  static void ForEachKey(const Value& object, F&& f) {
    for (auto it = object.begin(); it != object.end(); ++it) {
      if (!f(std::string_view(it.key()))) return;
    }
  }
  // f(index, item) for every item of an array, until f returns false.
  template <class F>
  static void ForEachItem(const Value& array, F&& f) {
    for (std::size_t i = 0; i < array.size(); ++i) {
      if (!f(i, array[i])) return;
    }
  }
};

// Reads the fields of one JSON object. Each getter records the field as known;
// Finish() fails on any field not read (unknown fields are refused) and on a
// field given twice (a DOM that keeps duplicates shows them). The first error
// sticks: later getters return defaults, status() reports it. A reader made
// for a member of another reader's object (the (value, parent, segment)
// constructor) builds its JSON pointer only when an error needs it; the
// parent must outlive it.
template <class Dom>
class BasicObjectReader {
 public:
  using Value = typename Dom::Value;
  using Opt = typename Dom::Opt;

  // `pointer` is this object's JSON pointer ("" for the root).
  BasicObjectReader(const Value& object, std::string pointer)
      : object_(Dom::RefOf(object)), base_(std::move(pointer)) {
    CheckObject();
  }
  // The object at `segment` ("bbox", "detections/3") under `parent`'s.
  BasicObjectReader(const Value& object, const BasicObjectReader& parent, std::string segment)
      : object_(Dom::RefOf(object)), parent_(&parent), base_(std::move(segment)) {
    CheckObject();
  }
  BasicObjectReader(const BasicObjectReader&) = delete;
  BasicObjectReader& operator=(const BasicObjectReader&) = delete;

  bool Has(std::string_view key) const {
    if (!Dom::IsObject(value())) return false;
    Opt v = Dom::Find(value(), key);
    return v && !Dom::IsNull(*v);
  }
  std::string String(std::string_view key, std::size_t max_len = 256) {
    return ReadString(key, true, max_len).value_or("");
  }
  std::optional<std::string> OptString(std::string_view key, std::size_t max_len = 256) {
    return ReadString(key, false, max_len);
  }
  double Number(std::string_view key) { return ReadNumber(key, true).value_or(0.0); }  // finite only
  std::optional<double> OptNumber(std::string_view key) { return ReadNumber(key, false); }
  std::int64_t Int(std::string_view key, std::int64_t lo, std::int64_t hi) {
    return ReadInt(key, true, lo, hi).value_or(0);
  }
  std::optional<std::int64_t> OptInt(std::string_view key, std::int64_t lo, std::int64_t hi) {
    return ReadInt(key, false, lo, hi);
  }
  std::optional<bool> OptBool(std::string_view key) {
    Opt v = Get(key, false);
    if (!v) return std::nullopt;
    if (!Dom::IsBool(*v)) return Fail(core::InvalidArgument("must be a boolean", Pointer(key))), std::nullopt;
    return Dom::Bool(*v);
  }
  // A nested object (absent if so and optional; error if not an object).
  Opt Object(std::string_view key, bool required) {
    Opt v = Get(key, required);
    if (v && !Dom::IsObject(*v)) return Fail(core::InvalidArgument("must be an object", Pointer(key))), Opt{};
    return v;
  }
  Opt Array(std::string_view key, bool required, std::size_t max_items) {
    Opt v = Get(key, required);
    if (!v) return v;
    if (!Dom::IsArray(*v)) return Fail(core::InvalidArgument("must be an array", Pointer(key))), Opt{};
    if (Dom::Size(*v) > max_items) {
      return Fail(core::InvalidArgument("more than " + std::to_string(max_items) + " items", Pointer(key))), Opt{};
    }
    return v;
  }
  std::vector<std::string> StringArray(std::string_view key, bool required, std::size_t max_items,
                                       std::size_t max_len = 64) {
    std::vector<std::string> out;
    Opt v = Array(key, required, max_items);
    if (!v) return out;
    Dom::ForEachItem(*v, [&](std::size_t i, const Value& item) {
      if (!Dom::IsString(item)) {
        Fail(core::InvalidArgument("must be a string", Pointer(key) + "/" + std::to_string(i)));
        return false;
      }
      const std::string_view s = Dom::String(item);
      if (s.size() > max_len) {
        Fail(core::InvalidArgument("longer than " + std::to_string(max_len) + " bytes",
                                   Pointer(key) + "/" + std::to_string(i)));
        return false;
      }
      out.emplace_back(s);
      return true;
    });
    if (!status_.ok()) out.clear();
    return out;
  }
  // Marks a key as known without reading it.
  void Accept(std::string_view key) { Get(key, false); }

  // This object's JSON pointer, and a member's.
  std::string Pointer() const {
    if (!parent_) return base_;
    std::string p = parent_->Pointer();
    p.push_back('/');
    p.append(base_);
    return p;
  }
  std::string Pointer(std::string_view key) const {
    std::string p = Pointer();
    p.push_back('/');
    p.append(key);
    return p;
  }
  void Fail(core::Status status) {
    if (status_.ok()) status_ = std::move(status);
  }
  bool ok() const { return status_.ok(); }
  const core::Status& status() const { return status_; }
  // Unknown-field and repeated-field check; returns the first error.
  core::Status Finish() {
    if (!status_.ok()) return status_;
    bool seen[kInline] = {};
    std::vector<char> seen_more(known_count_ > kInline ? known_count_ - kInline : 0, 0);
    Dom::ForEachKey(value(), [&](std::string_view key) {
      std::size_t k = 0;
      while (k < known_count_ && KnownAt(k) != key) ++k;
      if (k == known_count_) {
        Fail(core::InvalidArgument("unknown field", Pointer(key)));
        return false;
      }
      const bool was = k < kInline ? seen[k] : seen_more[k - kInline] != 0;
      if (was) {
        Fail(core::InvalidArgument("duplicate field", Pointer(key)));
        return false;
      }
      if (k < kInline) seen[k] = true;
      else seen_more[k - kInline] = 1;
      return true;
    });
    return status_;
  }

 private:
  static constexpr std::size_t kInline = 16;

  const Value& value() const { return Dom::Deref(object_); }
  std::optional<std::string> ReadString(std::string_view key, bool required, std::size_t max_len) {
    Opt v = Get(key, required);
    if (!v) return std::nullopt;
    if (!Dom::IsString(*v)) return Fail(core::InvalidArgument("must be a string", Pointer(key))), std::nullopt;
    const std::string_view s = Dom::String(*v);
    if (s.size() > max_len) {
      Fail(core::InvalidArgument("longer than " + std::to_string(max_len) + " bytes", Pointer(key)));
      return std::nullopt;
    }
    return std::string(s);
  }
  std::optional<double> ReadNumber(std::string_view key, bool required) {
    Opt v = Get(key, required);
    if (!v) return std::nullopt;
    if (!Dom::IsNumber(*v)) return Fail(core::InvalidArgument("must be a number", Pointer(key))), std::nullopt;
    const double d = Dom::Double(*v);
    if (!std::isfinite(d)) return Fail(core::InvalidArgument("must be finite", Pointer(key))), std::nullopt;
    return d;
  }
  std::optional<std::int64_t> ReadInt(std::string_view key, bool required, std::int64_t lo, std::int64_t hi) {
    Opt v = Get(key, required);
    if (!v) return std::nullopt;
    if (!Dom::IsInteger(*v)) return Fail(core::InvalidArgument("must be an integer", Pointer(key))), std::nullopt;
    std::int64_t i = 0;
    if (!Dom::Int64(*v, &i)) return Fail(core::InvalidArgument("out of range", Pointer(key))), std::nullopt;
    if (i < lo || i > hi) {
      Fail(core::InvalidArgument("must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", Pointer(key)));
      return std::nullopt;
    }
    return i;
  }
  void CheckObject() {
    if (!Dom::IsObject(value())) {
      std::string p = Pointer();
      status_ = core::InvalidArgument("must be an object", p.empty() ? "/" : p);
    }
  }
  std::string_view KnownAt(std::size_t k) const { return k < kInline ? known_[k] : more_[k - kInline]; }
  // Records `key` (as the DOM holds it) when present: absent keys need no
  // record, Finish only walks the members there are. A key read twice is
  // recorded twice (Finish matches the first).
  Opt Get(std::string_view key, bool required) {
    if (!Dom::IsObject(value())) return Opt{};
    std::string_view held;
    Opt v = Dom::FindMember(value(), key, &held);
    if (v) {
      if (known_count_ < kInline) known_[known_count_] = held;
      else more_.push_back(held);
      ++known_count_;
    }
    if (!status_.ok()) return Opt{};
    if (!v || Dom::IsNull(*v)) {
      if (required) Fail(core::InvalidArgument("required field is missing", Pointer(key)));
      return Opt{};
    }
    return v;
  }

  typename Dom::Ref object_;
  const BasicObjectReader* parent_ = nullptr;
  std::string base_;  // the whole pointer (root) or the segment under parent_
  std::string_view known_[kInline];
  std::vector<std::string_view> more_;
  std::size_t known_count_ = 0;
  core::Status status_;
};

extern template class BasicObjectReader<NlohmannDom>;  // built once, in json_util.cc
using ObjectReader = BasicObjectReader<NlohmannDom>;

}  // namespace oltsm::api
