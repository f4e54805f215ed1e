#pragma once
// A push (incremental) JSON parser: the bytes of a document are fed as they
// arrive, in chunks cut anywhere (inside a string, an escape, a UTF-8
// sequence, a number or a literal), and SAX events come out as soon as each
// token is complete. Nothing of the document is kept but the token being
// read and the bracket stack, so a 16 MB request body is parsed while it
// streams in (DESIGN §6, import) without ever being held whole.
//
// Grammar: RFC 8259, strictly — one value at the top (any type), then only
// whitespace (a UTF-8 byte order mark as the document's very first bytes is
// skipped, as RFC 8259 §8.1 allows a parser to, and as nlohmann does); no comments, no trailing commas, no leading zeros, no NaN;
// strings must be valid UTF-8 (RFC 3629: no overlong forms, no surrogates,
// nothing past U+10FFFF), control characters below 0x20 escaped, \u escapes
// of surrogates paired. Numbers are reported as nlohmann::json reports them
// (the same SAX shape, so a handler written for nlohmann's sax_parse fits):
// an integer without fraction or exponent that fits int64 (negative) or
// uint64 (non-negative) as number_integer / number_unsigned, every other
// number as number_float with its text; a number whose double is not finite
// (1e400) is an error.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::api {

// The events of one document, in document order. A callback returning false
// stops the parse (see JsonPushParser::stopped()).
class JsonEvents {
 public:
  virtual ~JsonEvents() = default;
  virtual bool null() = 0;
  virtual bool boolean(bool value) = 0;
  virtual bool number_integer(std::int64_t value) = 0;
  virtual bool number_unsigned(std::uint64_t value) = 0;
  virtual bool number_float(double value, const std::string& text) = 0;
  // `value` is the decoded string; the callee may move from it.
  virtual bool string(std::string& value) = 0;
  // `elements` is always SIZE_MAX (unknown while streaming).
  virtual bool start_object(std::size_t elements) = 0;
  virtual bool key(std::string& key) = 0;
  virtual bool end_object() = 0;
  virtual bool start_array(std::size_t elements) = 0;
  virtual bool end_array() = 0;
};

class JsonPushParser {
 public:
  // `max_depth`: the deepest nesting of arrays and objects accepted (the top
  // container is depth 1); deeper is an error as soon as its bracket arrives.
  // `max_token_bytes`: the longest string, key or number accepted (its
  // decoded bytes), so one token cannot grow without bound.
  JsonPushParser(JsonEvents& events, int max_depth, std::size_t max_token_bytes = 1 << 20);

  // Consumes `bytes`, the next part of the document. InvalidArgument at the
  // first syntax error ("request body is not valid JSON (at byte N): why",
  // field ""; N counts from the document's first byte), or "JSON nested
  // deeper than D levels"; after an error every later call returns the same
  // Status. After stopped(), bytes are ignored and Ok is returned.
  core::Status Feed(std::string_view bytes);

  // The document ended: InvalidArgument if it is empty, truncated (an open
  // container, string or literal) — a number at the very end is complete
  // here — or the error Feed reported; Ok when one whole value was read (or
  // stopped()).
  core::Status Finish();

  // A callback returned false: no more events come.
  bool stopped() const { return stopped_; }
  // Bytes consumed so far.
  std::uint64_t position() const { return position_; }

 private:
  // What the next structural byte may be (outside any token).
  enum class Expect : std::uint8_t {
    kValue,         // top, after ':' or after ',' in an array
    kValueOrEnd,    // after '['
    kKeyOrEnd,      // after '{'
    kKey,           // after ',' in an object
    kColon,         // after a key
    kCommaOrEnd,    // after a value inside a container
    kDone,          // the top value is complete: only whitespace
  };
  // The token being read when a chunk ends inside it.
  enum class Token : std::uint8_t { kNone, kString, kNumber, kLiteral, kBom };
  // Where inside a string.
  enum class InString : std::uint8_t {
    kPlain, kEscape, kHex, kLowBackslash, kLowU, kUtf8,
  };
  // Where inside a number: -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?
  enum class InNumber : std::uint8_t {
    kMinus, kZero, kInt, kDot, kFrac, kExp, kExpSign, kExpDigits,
  };

  // Each consumes bytes from `p` (advancing it) while in its state; false
  // when the parse must stop (error_ set, or stopped_).
  bool Structural(const char*& p, const char* end);
  bool StringBytes(const char*& p, const char* end);
  bool NumberBytes(const char*& p, const char* end);
  bool LiteralBytes(const char*& p, const char* end);
  bool OpenContainer(const char* at, bool is_object);
  bool CloseContainer();
  bool EscapeByte(const char* at, char c);
  bool HexDone(const char* at);
  bool EndString();
  bool EndNumber();
  void AfterValue();
  void AppendUtf8(std::uint32_t code_point);
  // Sets error_ to the syntax error at document offset `offset`; false.
  bool Fail(std::uint64_t offset, const char* why);
  bool FailAt(const char* at, const char* why) { return Fail(Offset(at), why); }
  bool FailTooLong(const char* at, const char* what);
  std::uint64_t Offset(const char* at) const {
    return chunk_offset_ + static_cast<std::uint64_t>(at - chunk_begin_);
  }
  bool Emit(bool ok) {
    if (!ok) stopped_ = true;
    return ok;
  }

  JsonEvents& events_;
  const std::size_t max_depth_;
  const std::size_t max_token_bytes_;
  std::vector<bool> stack_;  // open containers: true = object, false = array
  Expect expect_ = Expect::kValue;
  Token token_ = Token::kNone;
  InString in_string_ = InString::kPlain;
  InNumber in_number_ = InNumber::kMinus;
  bool string_is_key_ = false;
  bool number_is_float_ = false;  // saw '.' or an exponent
  std::string text_;              // the string (decoded) or number being read
  const char* literal_ = nullptr; // "true", "false", "null" or the BOM
  int literal_length_ = 0;
  int literal_index_ = 0;         // bytes of literal_ matched
  int utf8_remaining_ = 0;        // continuation bytes still due
  unsigned char utf8_lo_ = 0x80, utf8_hi_ = 0xBF;  // the next one's range
  int hex_digits_ = 0;            // of a \u escape read so far
  std::uint32_t hex_value_ = 0;
  std::uint32_t high_surrogate_ = 0;  // waiting for its low half
  std::uint64_t token_offset_ = 0;    // where the number being read began
  bool stopped_ = false;
  bool done_ = false;             // the top value is complete
  core::Status error_;
  // Bytes processed; after an error, the offending byte's offset; bytes
  // ignored after stopped() or an error do not count.
  std::uint64_t position_ = 0;
  // The chunk Feed is reading, to turn pointers into document offsets.
  const char* chunk_begin_ = nullptr;
  std::uint64_t chunk_offset_ = 0;
};

}  // namespace oltsm::api
