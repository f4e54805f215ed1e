#pragma once
// BasicObjectReader's view of a simdjson DOM (api/json_util.h): the frame
// path parses with simdjson (api/frame_json.h), about ten times faster than
// nlohmann's DOM on a frame (docs/PERFORMANCE.md, "Twenty-second session").
// A dom::element is a handle into its parser's tape: valid while that
// parser is not reused.

#include <simdjson.h>

#include <cstdint>
#include <optional>
#include <string_view>

namespace oltsm::api {

struct SimdjsonDom {
  // The handles, copied out of their simdjson_result (a range-for over
  // `get_object().value_unsafe()` would walk a destroyed temporary). Called
  // on an element of that type only.
  static simdjson::dom::object AsObject(const simdjson::dom::element& v) {
    simdjson::dom::object o;
    const simdjson::error_code err = v.get_object().get(o);
    (void)err;
    return o;
  }
  static simdjson::dom::array AsArray(const simdjson::dom::element& v) {
    simdjson::dom::array a;
    const simdjson::error_code err = v.get_array().get(a);
    (void)err;
    return a;
  }

  using Value = simdjson::dom::element;
  using Ref = simdjson::dom::element;
  using Opt = std::optional<simdjson::dom::element>;
  static Ref RefOf(const Value& v) { return v; }
  static const Value& Deref(const Ref& r) { return r; }
  static bool IsObject(const Value& v) { return v.type() == simdjson::dom::element_type::OBJECT; }
  static bool IsArray(const Value& v) { return v.type() == simdjson::dom::element_type::ARRAY; }
  static bool IsString(const Value& v) { return v.type() == simdjson::dom::element_type::STRING; }
  static bool IsNumber(const Value& v) { return IsInteger(v) || v.type() == simdjson::dom::element_type::DOUBLE; }
  static bool IsInteger(const Value& v) {
    const auto t = v.type();
    return t == simdjson::dom::element_type::INT64 || t == simdjson::dom::element_type::UINT64;
  }
  static bool IsBool(const Value& v) { return v.type() == simdjson::dom::element_type::BOOL; }
  static bool IsNull(const Value& v) { return v.type() == simdjson::dom::element_type::NULL_VALUE; }
  static std::string_view String(const Value& v) {
    std::string_view s;
    const simdjson::error_code err = v.get_string().get(s);
    (void)err;
    return s;
  }
  static double Double(const Value& v) {
    double d = 0;
    const simdjson::error_code err = v.get_double().get(d);
    (void)err;
    return d;
  }
  static bool Bool(const Value& v) {
    bool b = false;
    const simdjson::error_code err = v.get_bool().get(b);
    (void)err;
    return b;
  }
  static bool Int64(const Value& v, std::int64_t* out) {
    if (v.type() == simdjson::dom::element_type::INT64) {
      return v.get_int64().get(*out) == simdjson::SUCCESS;
    }
    std::uint64_t u = 0;
    if (v.get_uint64().get(u) != simdjson::SUCCESS) return false;
    if (u > static_cast<std::uint64_t>(INT64_MAX)) return false;
    *out = static_cast<std::int64_t>(u);
    return true;
  }
  static std::size_t Size(const Value& v) {
    return IsArray(v) ? AsArray(v).size() : AsObject(v).size();
  }
  static Opt FindMember(const Value& object, std::string_view key, std::string_view* held) {
    const simdjson::dom::object o = AsObject(object);
    for (simdjson::dom::key_value_pair kv : o) {
      if (kv.key == key) {
        *held = kv.key;
        return kv.value;
      }
    }
    return std::nullopt;
  }
  static Opt Find(const Value& object, std::string_view key) {
    std::string_view held;
    return FindMember(object, key, &held);
  }
  template <class F>
  static void ForEachKey(const Value& object, F&& f) {
    const simdjson::dom::object o = AsObject(object);
    for (simdjson::dom::key_value_pair kv : o) {
      if (!f(kv.key)) return;
    }
  }
  template <class F>
  static void ForEachItem(const Value& array, F&& f) {
    std::size_t i = 0;
    const simdjson::dom::array a = AsArray(array);
    for (simdjson::dom::element item : a) {
      if (!f(i++, item)) return;
    }
  }
};

}  // namespace oltsm::api
