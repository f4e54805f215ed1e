#include "api/json_push.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <system_error>

namespace oltsm::api {
namespace {

constexpr std::size_t kUnknownSize = static_cast<std::size_t>(-1);  // as nlohmann's sax_parse
constexpr char kBom[] = "\xEF\xBB\xBF";

bool IsWhitespace(char c) { return c == ' ' || c == '\n' || c == '\r' || c == '\t'; }
bool IsDigit(char c) { return c >= '0' && c <= '9'; }

// A byte that a string copies as it is: printable ASCII but '"' and '\\'.
bool IsPlainStringByte(unsigned char c) { return c >= 0x20 && c < 0x80 && c != '"' && c != '\\'; }

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// Whether an out-of-range decimal (from_chars said result_out_of_range) is too
// large (true) or too small (false) for a double. With the significand
// 0.d1d2... (d1 its first non-zero digit) and value = 0.d1d2... x 10^E,
// E = (digits before the point, or minus the zeros after "0.") + exponent;
// out-of-range values have E >= 309 or E <= -323, so E's sign decides.
bool Overflows(const std::string& text) {
  std::size_t i = text[0] == '-' ? 1 : 0;
  std::int64_t e = 0;
  if (text[i] == '0') {
    ++i;
    if (i < text.size() && text[i] == '.') {
      ++i;
      while (i < text.size() && text[i] == '0') ++i, --e;
      if (i == text.size() || !IsDigit(text[i])) return false;  // zero never overflows
    } else {
      return false;
    }
  } else {
    while (i < text.size() && IsDigit(text[i])) ++i, ++e;
  }
  std::size_t x = text.find_first_of("eE");
  if (x == std::string::npos) return e > 0;
  ++x;
  bool negative = text[x] == '-';
  if (text[x] == '+' || text[x] == '-') ++x;
  std::int64_t exponent = 0;
  for (; x < text.size(); ++x) {
    exponent = std::min<std::int64_t>(exponent * 10 + (text[x] - '0'), std::int64_t{1} << 40);
  }
  return e + (negative ? -exponent : exponent) > 0;
}

}  // namespace

JsonPushParser::JsonPushParser(JsonEvents& events, int max_depth, std::size_t max_token_bytes)
    : events_(events),
      max_depth_(max_depth < 0 ? 0 : static_cast<std::size_t>(max_depth)),
      max_token_bytes_(max_token_bytes) {
  text_.reserve(256);
}

bool JsonPushParser::Fail(std::uint64_t offset, const char* why) {
  error_ = core::InvalidArgument(
      "request body is not valid JSON (at byte " + std::to_string(offset) + "): " + why, "");
  position_ = offset;
  return false;
}

bool JsonPushParser::FailTooLong(const char* at, const char* what) {
  return Fail(Offset(at), (std::string(what) + " longer than " + std::to_string(max_token_bytes_) + " bytes")
                              .c_str());
}

core::Status JsonPushParser::Feed(std::string_view bytes) {
  if (!error_.ok()) return error_;
  if (stopped_) return core::Status::Ok();
  const char* p = bytes.data();
  const char* end = p + bytes.size();
  chunk_begin_ = p;
  chunk_offset_ = position_;
  // The token states return when the token ends (or the chunk does), so
  // Structural sees every byte between tokens.
  bool go = true;
  while (go && p < end) {
    switch (token_) {
      case Token::kNone: go = Structural(p, end); break;
      case Token::kString: go = StringBytes(p, end); break;
      case Token::kNumber: go = NumberBytes(p, end); break;
      case Token::kLiteral:
      case Token::kBom: go = LiteralBytes(p, end); break;
    }
  }
  if (!error_.ok()) return error_;
  position_ = Offset(p);
  return core::Status::Ok();
}

core::Status JsonPushParser::Finish() {
  if (!error_.ok()) return error_;
  if (stopped_) return core::Status::Ok();
  switch (token_) {
    case Token::kNone: break;
    case Token::kString: Fail(position_, "unterminated string"); return error_;
    case Token::kLiteral: Fail(position_, "truncated literal"); return error_;
    case Token::kBom: Fail(position_, "truncated byte order mark"); return error_;
    case Token::kNumber:
      if (in_number_ == InNumber::kZero || in_number_ == InNumber::kInt || in_number_ == InNumber::kFrac ||
          in_number_ == InNumber::kExpDigits) {
        if (!EndNumber()) return error_.ok() ? core::Status::Ok() : error_;
      } else {
        Fail(position_, "truncated number");
        return error_;
      }
      break;
  }
  if (!done_) {
    Fail(position_, stack_.empty() ? "the document is empty" : "the document ends inside a container");
    return error_;
  }
  return core::Status::Ok();
}

bool JsonPushParser::Structural(const char*& p, const char* end) {
  while (p < end && IsWhitespace(*p)) ++p;
  if (p == end) return true;
  const char* at = p;
  const char c = *p++;
  switch (expect_) {
    case Expect::kColon:
      if (c != ':') return FailAt(at, "expected ':' after a key");
      expect_ = Expect::kValue;
      return true;
    case Expect::kCommaOrEnd:
      if (c == ',') {
        expect_ = stack_.back() ? Expect::kKey : Expect::kValue;
        return true;
      }
      if (c == (stack_.back() ? '}' : ']')) return CloseContainer();
      return FailAt(at, stack_.back() ? "expected ',' or '}' in an object" : "expected ',' or ']' in an array");
    case Expect::kKeyOrEnd:
      if (c == '}') return CloseContainer();
      [[fallthrough]];
    case Expect::kKey:
      if (c != '"') return FailAt(at, "expected a string key");
      token_ = Token::kString;
      in_string_ = InString::kPlain;
      string_is_key_ = true;
      text_.clear();
      return true;
    case Expect::kDone:
      return FailAt(at, "unexpected data after the value");
    case Expect::kValueOrEnd:
      if (c == ']') return CloseContainer();
      [[fallthrough]];
    case Expect::kValue:
      break;
  }
  switch (c) {
    case '{': return OpenContainer(at, true);
    case '[': return OpenContainer(at, false);
    case '"':
      token_ = Token::kString;
      in_string_ = InString::kPlain;
      string_is_key_ = false;
      text_.clear();
      return true;
    case '-':
    case '0':
    case '1':
    case '2':
    case '3':
    case '4':
    case '5':
    case '6':
    case '7':
    case '8':
    case '9':
      token_ = Token::kNumber;
      token_offset_ = Offset(at);
      number_is_float_ = false;
      in_number_ = c == '-' ? InNumber::kMinus : c == '0' ? InNumber::kZero : InNumber::kInt;
      text_.clear();
      text_.push_back(c);
      return true;
    case 't': literal_ = "true"; break;
    case 'f': literal_ = "false"; break;
    case 'n': literal_ = "null"; break;
    default:
      // nlohmann skips a UTF-8 byte order mark at the very start (RFC 8259
      // §8.1 allows ignoring it); so do we.
      if (static_cast<unsigned char>(c) == 0xEF && Offset(at) == 0) {
        token_ = Token::kBom;
        literal_ = kBom;
        literal_length_ = 3;
        literal_index_ = 1;
        return true;
      }
      return FailAt(at, "expected a value");
  }
  token_ = Token::kLiteral;
  literal_length_ = c == 'f' ? 5 : 4;
  literal_index_ = 1;
  return true;
}

bool JsonPushParser::OpenContainer(const char* at, bool is_object) {
  if (stack_.size() >= max_depth_) {
    error_ = core::InvalidArgument("JSON nested deeper than " + std::to_string(max_depth_) + " levels", "");
    position_ = Offset(at);
    return false;
  }
  stack_.push_back(is_object);
  expect_ = is_object ? Expect::kKeyOrEnd : Expect::kValueOrEnd;
  return Emit(is_object ? events_.start_object(kUnknownSize) : events_.start_array(kUnknownSize));
}

bool JsonPushParser::CloseContainer() {
  const bool is_object = stack_.back();
  stack_.pop_back();
  AfterValue();
  return Emit(is_object ? events_.end_object() : events_.end_array());
}

void JsonPushParser::AfterValue() {
  if (stack_.empty()) {
    expect_ = Expect::kDone;
    done_ = true;
  } else {
    expect_ = Expect::kCommaOrEnd;
  }
}

bool JsonPushParser::LiteralBytes(const char*& p, const char* end) {
  while (p < end && literal_index_ < literal_length_) {
    if (*p != literal_[literal_index_]) {
      return FailAt(p, token_ == Token::kBom ? "invalid byte order mark" : "invalid literal");
    }
    ++p;
    ++literal_index_;
  }
  if (literal_index_ < literal_length_) return true;
  const bool bom = token_ == Token::kBom;
  token_ = Token::kNone;
  if (bom) return true;
  AfterValue();
  switch (literal_[0]) {
    case 't': return Emit(events_.boolean(true));
    case 'f': return Emit(events_.boolean(false));
    default: return Emit(events_.null());
  }
}

// UTF-8 (RFC 3629 §3): 1 byte below U+0080, 2 below U+0800, 3 below
// U+10000, else 4.
void JsonPushParser::AppendUtf8(std::uint32_t cp) {
  if (cp < 0x80) {
    text_.push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    text_.push_back(static_cast<char>(0xC0 | (cp >> 6)));
    text_.push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else if (cp < 0x10000) {
    text_.push_back(static_cast<char>(0xE0 | (cp >> 12)));
    text_.push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    text_.push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else {
    text_.push_back(static_cast<char>(0xF0 | (cp >> 18)));
    text_.push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
    text_.push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    text_.push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  }
}

bool JsonPushParser::StringBytes(const char*& p, const char* end) {
  while (p < end) {
    switch (in_string_) {
      case InString::kPlain: {
        // The fast path: a run of plain bytes is appended at once.
        const char* run = p;
        while (p < end && IsPlainStringByte(static_cast<unsigned char>(*p))) ++p;
        if (p != run) {
          if (text_.size() + static_cast<std::size_t>(p - run) > max_token_bytes_) {
            return FailTooLong(run + (max_token_bytes_ - text_.size()), "string");
          }
          text_.append(run, p);
        }
        if (p == end) return true;
        const char* at = p;
        const unsigned char c = static_cast<unsigned char>(*p++);
        if (c == '"') return EndString();
        if (c == '\\') {
          in_string_ = InString::kEscape;
          break;
        }
        if (c < 0x20) return FailAt(at, "control character in a string must be escaped");
        // RFC 3629 §4: the lead byte fixes the count and the first
        // continuation byte's range (no overlong forms, no surrogates,
        // nothing past U+10FFFF); later ones are 80..BF.
        utf8_lo_ = 0x80;
        utf8_hi_ = 0xBF;
        if (c >= 0xC2 && c <= 0xDF) {
          utf8_remaining_ = 1;
        } else if (c == 0xE0) {
          utf8_remaining_ = 2, utf8_lo_ = 0xA0;
        } else if ((c >= 0xE1 && c <= 0xEC) || c == 0xEE || c == 0xEF) {
          utf8_remaining_ = 2;
        } else if (c == 0xED) {
          utf8_remaining_ = 2, utf8_hi_ = 0x9F;
        } else if (c == 0xF0) {
          utf8_remaining_ = 3, utf8_lo_ = 0x90;
        } else if (c >= 0xF1 && c <= 0xF3) {
          utf8_remaining_ = 3;
        } else if (c == 0xF4) {
          utf8_remaining_ = 3, utf8_hi_ = 0x8F;
        } else {
          return FailAt(at, "invalid UTF-8 in a string");
        }
        if (text_.size() + 1 + static_cast<std::size_t>(utf8_remaining_) > max_token_bytes_) {
          return FailTooLong(at, "string");
        }
        text_.push_back(static_cast<char>(c));
        in_string_ = InString::kUtf8;
        break;
      }
      case InString::kUtf8: {
        const unsigned char c = static_cast<unsigned char>(*p);
        if (c < utf8_lo_ || c > utf8_hi_) return FailAt(p, "invalid UTF-8 in a string");
        ++p;
        text_.push_back(static_cast<char>(c));
        utf8_lo_ = 0x80;
        utf8_hi_ = 0xBF;
        if (--utf8_remaining_ == 0) in_string_ = InString::kPlain;
        break;
      }
      case InString::kEscape: {
        const char* at = p++;
        if (!EscapeByte(at, *at)) return false;
        break;
      }
      case InString::kHex: {
        const int v = HexValue(*p);
        if (v < 0) return FailAt(p, "\\u must be followed by 4 hex digits");
        hex_value_ = (hex_value_ << 4) | static_cast<std::uint32_t>(v);
        const char* at = p++;
        if (++hex_digits_ == 4 && !HexDone(at)) return false;
        break;
      }
      case InString::kLowBackslash:
        if (*p != '\\') return FailAt(p, "a high surrogate must be followed by a \\u low surrogate");
        ++p;
        in_string_ = InString::kLowU;
        break;
      case InString::kLowU:
        if (*p != 'u') return FailAt(p, "a high surrogate must be followed by a \\u low surrogate");
        ++p;
        in_string_ = InString::kHex;
        hex_digits_ = 0;
        hex_value_ = 0;
        break;
    }
  }
  return true;
}

bool JsonPushParser::EscapeByte(const char* at, char c) {
  char decoded;
  switch (c) {
    case '"': decoded = '"'; break;
    case '\\': decoded = '\\'; break;
    case '/': decoded = '/'; break;
    case 'b': decoded = '\b'; break;
    case 'f': decoded = '\f'; break;
    case 'n': decoded = '\n'; break;
    case 'r': decoded = '\r'; break;
    case 't': decoded = '\t'; break;
    case 'u':
      in_string_ = InString::kHex;
      hex_digits_ = 0;
      hex_value_ = 0;
      return true;
    default: return FailAt(at, "invalid escape in a string");
  }
  if (text_.size() + 1 > max_token_bytes_) return FailTooLong(at, "string");
  text_.push_back(decoded);
  in_string_ = InString::kPlain;
  return true;
}

// A \uXXXX is complete (`at` is its last digit). UTF-16 (RFC 2781 §2.2):
// U = 0x10000 + ((high - 0xD800) << 10) + (low - 0xDC00).
bool JsonPushParser::HexDone(const char* at) {
  std::uint32_t cp = hex_value_;
  if (high_surrogate_ != 0) {
    if (cp < 0xDC00 || cp > 0xDFFF) return FailAt(at, "a high surrogate must be followed by a \\u low surrogate");
    cp = 0x10000 + ((high_surrogate_ - 0xD800) << 10) + (cp - 0xDC00);
    high_surrogate_ = 0;
  } else if (cp >= 0xD800 && cp <= 0xDBFF) {
    high_surrogate_ = cp;
    in_string_ = InString::kLowBackslash;
    return true;
  } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
    return FailAt(at, "a low surrogate without a high surrogate before it");
  }
  const std::size_t bytes = cp < 0x80 ? 1 : cp < 0x800 ? 2 : cp < 0x10000 ? 3 : 4;
  if (text_.size() + bytes > max_token_bytes_) return FailTooLong(at, "string");
  AppendUtf8(cp);
  in_string_ = InString::kPlain;
  return true;
}

bool JsonPushParser::EndString() {
  token_ = Token::kNone;
  if (string_is_key_) {
    expect_ = Expect::kColon;
    return Emit(events_.key(text_));
  }
  AfterValue();
  return Emit(events_.string(text_));
}

bool JsonPushParser::NumberBytes(const char*& p, const char* end) {
  while (p < end) {
    const char c = *p;
    switch (in_number_) {
      case InNumber::kMinus:
        if (c == '0') in_number_ = InNumber::kZero;
        else if (c >= '1' && c <= '9') in_number_ = InNumber::kInt;
        else return FailAt(p, "expected a digit after '-'");
        break;
      case InNumber::kInt:
      case InNumber::kFrac:
      case InNumber::kExpDigits: {
        // The fast path: a run of digits is appended at once.
        const char* run = p;
        while (p < end && IsDigit(*p)) ++p;
        if (p != run) {
          if (text_.size() + static_cast<std::size_t>(p - run) > max_token_bytes_) {
            return FailTooLong(run + (max_token_bytes_ - text_.size()), "number");
          }
          text_.append(run, p);
          continue;
        }
        if (in_number_ == InNumber::kExpDigits) return EndNumber();
        if (c == '.' && in_number_ == InNumber::kInt) {
          in_number_ = InNumber::kDot;
        } else if (c == 'e' || c == 'E') {
          in_number_ = InNumber::kExp;
        } else {
          return EndNumber();
        }
        number_is_float_ = true;
        break;
      }
      case InNumber::kZero:
        if (c == '.') in_number_ = InNumber::kDot;
        else if (c == 'e' || c == 'E') in_number_ = InNumber::kExp;
        else return EndNumber();
        number_is_float_ = true;
        break;
      case InNumber::kDot:
        if (!IsDigit(c)) return FailAt(p, "expected a digit after '.'");
        in_number_ = InNumber::kFrac;
        break;
      case InNumber::kExp:
        if (c == '+' || c == '-') in_number_ = InNumber::kExpSign;
        else if (IsDigit(c)) in_number_ = InNumber::kExpDigits;
        else return FailAt(p, "expected a digit in the exponent");
        break;
      case InNumber::kExpSign:
        if (!IsDigit(c)) return FailAt(p, "expected a digit in the exponent");
        in_number_ = InNumber::kExpDigits;
        break;
    }
    if (text_.size() + 1 > max_token_bytes_) return FailTooLong(p, "number");
    text_.push_back(c);
    ++p;
  }
  return true;
}

// nlohmann's rule: an integer that fits int64 (negative) or uint64 (not
// negative) is an integer; every other number a double, correctly rounded
// (from_chars, as strtod), and an error when that is not finite.
bool JsonPushParser::EndNumber() {
  token_ = Token::kNone;
  AfterValue();
  const char* first = text_.data();
  const char* last = first + text_.size();
  if (!number_is_float_) {
    if (text_[0] == '-') {
      std::int64_t v = 0;
      auto [ptr, ec] = std::from_chars(first, last, v);
      if (ec == std::errc() && ptr == last) return Emit(events_.number_integer(v));
    } else {
      std::uint64_t v = 0;
      auto [ptr, ec] = std::from_chars(first, last, v);
      if (ec == std::errc() && ptr == last) return Emit(events_.number_unsigned(v));
    }
  }
  double v = 0;
  auto [ptr, ec] = std::from_chars(first, last, v);
  if (ec == std::errc::result_out_of_range) {
    if (Overflows(text_)) return Fail(token_offset_, "number out of the range of a double");
    v = text_[0] == '-' ? -0.0 : 0.0;  // underflow rounds to zero, as strtod
  } else if (ec != std::errc() || ptr != last || !std::isfinite(v)) {
    return Fail(token_offset_, "invalid number");
  }
  return Emit(events_.number_float(v, text_));
}

}  // namespace oltsm::api
