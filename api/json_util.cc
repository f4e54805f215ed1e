#include "api/json_util.h"

#include <cmath>
#include <cstdint>

namespace oltsm::api {

using core::InvalidArgument;

core::Status CheckJsonDepth(std::string_view body, int max_depth) {
  // Depth pre-scan outside strings: refuses deep nesting before a parser
  // allocates anything for it.
  int depth = 0;
  bool in_string = false, escape = false;
  for (char c : body) {
    if (in_string) {
      if (escape) escape = false;
      else if (c == '\\') escape = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') {
      if (++depth > max_depth) {
        return InvalidArgument("JSON nested deeper than " + std::to_string(max_depth) + " levels", "");
      }
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return core::Status::Ok();
}

core::Result<nlohmann::json> ParseJsonBody(const std::string& body, int max_depth, bool require_object) {
  OLTSM_RETURN_IF_ERROR(CheckJsonDepth(body, max_depth));
  nlohmann::json parsed;
  try {
    parsed = nlohmann::json::parse(body);
  } catch (const nlohmann::json::parse_error& e) {
    return InvalidArgument("request body is not valid JSON (at byte " + std::to_string(e.byte) + ")", "");
  } catch (const std::exception& e) {
    return InvalidArgument(std::string("request body is not valid JSON: ") + e.what(), "");
  }
  if (require_object && !parsed.is_object()) return InvalidArgument("request body must be a JSON object", "");
  return parsed;
}

core::Status CheckJsonContentType(const std::string& content_type) {
  if (content_type.empty()) return core::Status::Ok();
  std::string base = content_type.substr(0, content_type.find(';'));
  while (!base.empty() && base.back() == ' ') base.pop_back();
  for (char& c : base) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (base == "application/json") return core::Status::Ok();
  return core::Status(core::StatusCode::kUnsupportedMediaType,
                      "content type must be application/json, got " + base.substr(0, 64));
}

ObjectReader::ObjectReader(const nlohmann::json& object, std::string pointer)
    : object_(object), pointer_(std::move(pointer)) {
  if (!object_.is_object()) status_ = InvalidArgument("must be an object", pointer_.empty() ? "/" : pointer_);
}

bool ObjectReader::Has(const std::string& key) const {
  return object_.is_object() && object_.contains(key) && !object_.at(key).is_null();
}

const nlohmann::json* ObjectReader::Get(const std::string& key, bool required) {
  known_.insert(key);
  if (!status_.ok()) return nullptr;
  auto it = object_.find(key);
  if (it == object_.end() || it->is_null()) {
    if (required) Fail(InvalidArgument("required field is missing", Pointer(key)));
    return nullptr;
  }
  return &*it;
}

std::optional<std::string> ObjectReader::OptString(const std::string& key, std::size_t max_len) {
  const nlohmann::json* v = Get(key, false);
  if (!v) return std::nullopt;
  if (!v->is_string()) {
    Fail(InvalidArgument("must be a string", Pointer(key)));
    return std::nullopt;
  }
  const auto& s = v->get_ref<const std::string&>();
  if (s.size() > max_len) {
    Fail(InvalidArgument("longer than " + std::to_string(max_len) + " bytes", Pointer(key)));
    return std::nullopt;
  }
  return s;
}

std::string ObjectReader::String(const std::string& key, std::size_t max_len) {
  if (!Has(key) && status_.ok()) {
    known_.insert(key);
    Fail(InvalidArgument("required field is missing", Pointer(key)));
    return {};
  }
  return OptString(key, max_len).value_or("");
}

std::optional<double> ObjectReader::OptNumber(const std::string& key) {
  const nlohmann::json* v = Get(key, false);
  if (!v) return std::nullopt;
  if (!v->is_number()) {
    Fail(InvalidArgument("must be a number", Pointer(key)));
    return std::nullopt;
  }
  const double d = v->get<double>();
  if (!std::isfinite(d)) {
    Fail(InvalidArgument("must be finite", Pointer(key)));
    return std::nullopt;
  }
  return d;
}

double ObjectReader::Number(const std::string& key) {
  if (!Has(key) && status_.ok()) {
    known_.insert(key);
    Fail(InvalidArgument("required field is missing", Pointer(key)));
    return 0;
  }
  return OptNumber(key).value_or(0.0);
}

std::optional<std::int64_t> ObjectReader::OptInt(const std::string& key, std::int64_t lo, std::int64_t hi) {
  const nlohmann::json* v = Get(key, false);
  if (!v) return std::nullopt;
  if (!v->is_number_integer()) {
    Fail(InvalidArgument("must be an integer", Pointer(key)));
    return std::nullopt;
  }
  std::int64_t i;
  if (v->is_number_unsigned()) {
    const auto u = v->get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(INT64_MAX)) {
      Fail(InvalidArgument("out of range", Pointer(key)));
      return std::nullopt;
    }
    i = static_cast<std::int64_t>(u);
  } else {
    i = v->get<std::int64_t>();
  }
  if (i < lo || i > hi) {
    Fail(InvalidArgument("must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", Pointer(key)));
    return std::nullopt;
  }
  return i;
}

std::int64_t ObjectReader::Int(const std::string& key, std::int64_t lo, std::int64_t hi) {
  if (!Has(key) && status_.ok()) {
    known_.insert(key);
    Fail(InvalidArgument("required field is missing", Pointer(key)));
    return 0;
  }
  return OptInt(key, lo, hi).value_or(0);
}

std::optional<bool> ObjectReader::OptBool(const std::string& key) {
  const nlohmann::json* v = Get(key, false);
  if (!v) return std::nullopt;
  if (!v->is_boolean()) {
    Fail(InvalidArgument("must be a boolean", Pointer(key)));
    return std::nullopt;
  }
  return v->get<bool>();
}

const nlohmann::json* ObjectReader::Object(const std::string& key, bool required) {
  const nlohmann::json* v = Get(key, required);
  if (!v) return nullptr;
  if (!v->is_object()) {
    Fail(InvalidArgument("must be an object", Pointer(key)));
    return nullptr;
  }
  return v;
}

const nlohmann::json* ObjectReader::Array(const std::string& key, bool required, std::size_t max_items) {
  const nlohmann::json* v = Get(key, required);
  if (!v) return nullptr;
  if (!v->is_array()) {
    Fail(InvalidArgument("must be an array", Pointer(key)));
    return nullptr;
  }
  if (v->size() > max_items) {
    Fail(InvalidArgument("more than " + std::to_string(max_items) + " items", Pointer(key)));
    return nullptr;
  }
  return v;
}

std::vector<std::string> ObjectReader::StringArray(const std::string& key, bool required, std::size_t max_items,
                                                   std::size_t max_len) {
  std::vector<std::string> out;
  const nlohmann::json* v = Array(key, required, max_items);
  if (!v) return out;
  for (std::size_t i = 0; i < v->size(); ++i) {
    const auto& item = (*v)[i];
    const std::string field = Pointer(key) + "/" + std::to_string(i);
    if (!item.is_string()) {
      Fail(InvalidArgument("must be a string", field));
      return {};
    }
    if (item.get_ref<const std::string&>().size() > max_len) {
      Fail(InvalidArgument("longer than " + std::to_string(max_len) + " bytes", field));
      return {};
    }
    out.push_back(item.get<std::string>());
  }
  return out;
}

core::Status ObjectReader::Finish() {
  if (!status_.ok()) return status_;
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    if (!known_.count(it.key())) return InvalidArgument("unknown field", Pointer(it.key()));
  }
  return core::Status::Ok();
}

namespace {

// The length of the well-formed UTF-8 sequence starting at s[k] (a byte ≥
// 0x80), or 0 when none starts there (RFC 3629: no overlong forms, no
// surrogates, nothing past U+10FFFF).
std::size_t Utf8SequenceLength(std::string_view s, std::size_t k) {
  const auto c = static_cast<unsigned char>(s[k]);
  std::size_t len = 0;
  std::uint32_t cp = 0;
  if (c >= 0xC2 && c <= 0xDF) {
    len = 2, cp = c & 0x1Fu;
  } else if (c >= 0xE0 && c <= 0xEF) {
    len = 3, cp = c & 0x0Fu;
  } else if (c >= 0xF0 && c <= 0xF4) {
    len = 4, cp = c & 0x07u;
  } else {
    return 0;
  }
  if (k + len > s.size()) return 0;
  for (std::size_t m = 1; m < len; ++m) {
    const auto b = static_cast<unsigned char>(s[k + m]);
    if ((b & 0xC0u) != 0x80u) return 0;
    cp = (cp << 6) | (b & 0x3Fu);
  }
  if (len == 3 && (cp < 0x800 || (cp >= 0xD800 && cp <= 0xDFFF))) return 0;
  if (len == 4 && (cp < 0x10000 || cp > 0x10FFFF)) return 0;
  return len;
}

}  // namespace

void AppendJsonString(std::string& out, std::string_view s) {
  static constexpr char kHex[] = "0123456789abcdef";
  out += '"';
  for (std::size_t k = 0; k < s.size();) {
    const auto c = static_cast<unsigned char>(s[k]);
    if (c >= 0x80) {
      const std::size_t len = Utf8SequenceLength(s, k);
      if (len == 0) {
        out += "\\ufffd";
        ++k;
      } else {
        out.append(s, k, len);
        k += len;
      }
      continue;
    }
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
          out += "\\u00";
          out += kHex[c >> 4];
          out += kHex[c & 0xF];
        } else {
          out += static_cast<char>(c);
        }
    }
    ++k;
  }
  out += '"';
}

}  // namespace oltsm::api
