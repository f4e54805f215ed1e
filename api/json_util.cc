#include "api/json_util.h"

#include <cmath>
#include <cstdint>

namespace oltsm::api {

using core::InvalidArgument;

template class BasicObjectReader<NlohmannDom>;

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
