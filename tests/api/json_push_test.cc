#include "api/json_push.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

namespace oltsm::api {
namespace {

using nlohmann::json;

std::string FloatEvent(double v, const std::string& text) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "float %.17g %s", v, text.c_str());
  return buf;
}

// Logs every event as one line of text; returns false on event number
// `stop_after` (1-based; 0 = never).
class Recorder : public JsonEvents {
 public:
  explicit Recorder(std::size_t stop_after = 0) : stop_after_(stop_after) {}
  bool null() override { return Log("null"); }
  bool boolean(bool v) override { return Log(v ? "true" : "false"); }
  bool number_integer(std::int64_t v) override { return Log("int " + std::to_string(v)); }
  bool number_unsigned(std::uint64_t v) override { return Log("uint " + std::to_string(v)); }
  bool number_float(double v, const std::string& text) override { return Log(FloatEvent(v, text)); }
  bool string(std::string& v) override { return Log("string " + v); }
  bool start_object(std::size_t n) override { return Log("{ " + std::to_string(n)); }
  bool key(std::string& k) override { return Log("key " + k); }
  bool end_object() override { return Log("}"); }
  bool start_array(std::size_t n) override { return Log("[ " + std::to_string(n)); }
  bool end_array() override { return Log("]"); }

  std::vector<std::string> log;

 private:
  bool Log(std::string line) {
    log.push_back(std::move(line));
    return stop_after_ == 0 || log.size() < stop_after_;
  }
  std::size_t stop_after_;
};

// The same log from nlohmann::json::sax_parse, the reference.
struct NlohmannRecorder {
  explicit NlohmannRecorder(std::size_t stop_after = 0) : stop_after_(stop_after) {}
  bool null() { return Log("null"); }
  bool boolean(bool v) { return Log(v ? "true" : "false"); }
  bool number_integer(json::number_integer_t v) { return Log("int " + std::to_string(v)); }
  bool number_unsigned(json::number_unsigned_t v) { return Log("uint " + std::to_string(v)); }
  bool number_float(json::number_float_t v, const json::string_t& text) { return Log(FloatEvent(v, text)); }
  bool string(json::string_t& v) { return Log("string " + v); }
  bool binary(json::binary_t&) { return Log("binary"); }
  bool start_object(std::size_t n) { return Log("{ " + std::to_string(n)); }
  bool key(json::string_t& k) { return Log("key " + k); }
  bool end_object() { return Log("}"); }
  bool start_array(std::size_t n) { return Log("[ " + std::to_string(n)); }
  bool end_array() { return Log("]"); }
  bool parse_error(std::size_t, const std::string&, const json::exception&) {
    rejected = true;
    return false;
  }

  std::vector<std::string> log;
  bool rejected = false;

 private:
  bool Log(std::string line) {
    log.push_back(std::move(line));
    return stop_after_ == 0 || log.size() < stop_after_;
  }
  std::size_t stop_after_;
};

struct Outcome {
  std::vector<std::string> log;
  core::Status status;
  bool stopped = false;
};

constexpr int kDeep = 1000;

// Feeds `doc` cut before each offset in `cuts` (ascending), then Finish.
Outcome Parse(const std::string& doc, const std::vector<std::size_t>& cuts, std::size_t stop_after = 0,
              int max_depth = kDeep, std::size_t max_token = 1 << 20) {
  Outcome out;
  Recorder rec(stop_after);
  JsonPushParser parser(rec, max_depth, max_token);
  std::size_t from = 0;
  core::Status st;
  for (std::size_t i = 0; i <= cuts.size() && st.ok(); ++i) {
    const std::size_t to = i < cuts.size() ? cuts[i] : doc.size();
    st = parser.Feed(std::string_view(doc).substr(from, to - from));
    from = to;
  }
  if (st.ok()) st = parser.Finish();
  out.log = std::move(rec.log);
  out.status = st;
  out.stopped = parser.stopped();
  return out;
}

Outcome ParseWhole(const std::string& doc, std::size_t stop_after = 0) { return Parse(doc, {}, stop_after); }

Outcome ParseBytewise(const std::string& doc, std::size_t stop_after = 0) {
  std::vector<std::size_t> cuts;
  for (std::size_t i = 1; i < doc.size(); ++i) cuts.push_back(i);
  return Parse(doc, cuts, stop_after);
}

Outcome ParseRandomCuts(const std::string& doc, std::mt19937& rng, std::size_t stop_after = 0) {
  std::vector<std::size_t> cuts;
  if (doc.size() > 1) {
    std::uniform_int_distribution<std::size_t> pick(1, doc.size() - 1);
    const std::size_t n = std::uniform_int_distribution<std::size_t>(1, 6)(rng);
    for (std::size_t i = 0; i < n; ++i) cuts.push_back(pick(rng));
    std::sort(cuts.begin(), cuts.end());
  }
  return Parse(doc, cuts, stop_after);
}

// The N of "... (at byte N): ...", or -1.
long long ErrorOffset(const core::Status& st) {
  const std::string& m = st.message();
  const std::size_t at = m.find("(at byte ");
  if (at == std::string::npos) return -1;
  return std::stoll(m.substr(at + 9));
}

// --- Random documents ------------------------------------------------------

class Generator {
 public:
  explicit Generator(std::uint32_t seed) : rng_(seed) {}

  std::string Document() {
    std::string doc = Space();
    Value(&doc, 0);
    doc += Space();
    return doc;
  }

  std::mt19937& rng() { return rng_; }
  std::size_t Pick(std::size_t n) { return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_); }

 private:
  std::string Space() {
    static const char* kSpaces[] = {"", "", "", " ", "\n", "\t", "\r\n  ", " \t "};
    return kSpaces[Pick(std::size(kSpaces))];
  }

  void Value(std::string* out, int depth) {
    // Mostly containers at the top, only scalars below depth 5.
    const std::size_t kind = depth == 0 && Pick(4) != 0 ? 5 + Pick(3) : Pick(depth > 5 ? 5 : 8);
    switch (kind) {
      case 0: *out += Number(); break;
      case 1: *out += String(); break;
      case 2: *out += (Pick(2) ? "true" : "false"); break;
      case 3: *out += "null"; break;
      case 4: *out += Number(); break;
      case 5:
      case 6: {
        *out += '[';
        const std::size_t n = Pick(depth == 0 ? 9 : 5);
        for (std::size_t i = 0; i < n; ++i) {
          if (i) *out += ',';
          *out += Space();
          Value(out, depth + 1);
          *out += Space();
        }
        if (n == 0) *out += Space();
        *out += ']';
        break;
      }
      default: {
        *out += '{';
        const std::size_t n = Pick(5);
        for (std::size_t i = 0; i < n; ++i) {
          if (i) *out += ',';
          *out += Space() + String() + Space() + ':' + Space();
          Value(out, depth + 1);
          *out += Space();
        }
        if (n == 0) *out += Space();
        *out += '}';
        break;
      }
    }
  }

  std::string Number() {
    static const char* kFixed[] = {
        "0", "-0", "1", "-1", "42", "9223372036854775807", "9223372036854775808", "-9223372036854775808",
        "-9223372036854775809", "18446744073709551615", "18446744073709551616", "184467440737095516150",
        "-0.0", "0.5", "3.14159", "1e5", "1E5", "1e+5", "1e-5", "2.5E+10", "-2.5e-10", "5e-324", "2e-324",
        "1e-400", "-1e-400", "1.7976931348623157e308", "1.7976931348623158e308", "0e0", "0.0e-0",
        "123456789012345678901234567890", "0.1000000000000000055511151231257827", "1e0000000000000000000001",
        "0.00000000000000000000001e330", "100e-2"};
    if (Pick(3) == 0) return kFixed[Pick(std::size(kFixed))];
    std::string s;
    if (Pick(2)) s += '-';
    if (Pick(4) == 0) {
      s += '0';
    } else {
      s += static_cast<char>('1' + Pick(9));
      for (std::size_t n = Pick(20); n > 0; --n) s += static_cast<char>('0' + Pick(10));
    }
    if (Pick(3) == 0) {
      s += '.';
      for (std::size_t n = 1 + Pick(17); n > 0; --n) s += static_cast<char>('0' + Pick(10));
    }
    if (Pick(4) == 0) {
      s += Pick(2) ? 'e' : 'E';
      const std::size_t sign = Pick(3);
      if (sign == 1) s += '+';
      if (sign == 2) s += '-';
      // At most two exponent digits: the generated documents stay valid.
      for (std::size_t n = 1 + Pick(2); n > 0; --n) s += static_cast<char>('0' + Pick(10));
    }
    return s;
  }

  std::string String() {
    static const char* kPieces[] = {
        "a", "hello", " ", "key", "\\\"", "\\\\", "\\/", "\\b", "\\f", "\\n", "\\r", "\\t", "\\u00e9",
        "\\u00E9", "\\u0000", "\\u001f", "\\u20ac", "\\uD83D\\uDE00", "\\ud83d\\ude00", "\\uDBFF\\uDFFF",
        "\\ud800\\udc00", "\\uffff", "\\u0800", "\\u07ff", "\xC3\xA9", "\xE2\x82\xAC", "\xF0\x9F\x98\x80",
        "\x7F", "\xE0\xA0\x80", "\xEF\xBF\xBF", "\xF4\x8F\xBF\xBF", "\xED\x9F\xBF", "\xC2\x80", "\xDF\xBF",
        "\xF0\x90\x80\x80", "\xF3\xBF\xBF\xBF", "\xEE\x80\x80", "/", "'", "0123456789"};
    std::string s = "\"";
    for (std::size_t n = Pick(7); n > 0; --n) s += kPieces[Pick(std::size(kPieces))];
    return s + "\"";
  }

  std::mt19937 rng_;
};

// A broken variant of `doc`. Never adds a NUL byte: nlohmann ends the
// document at a NUL outside a string (a quirk of its lexer) where RFC 8259
// and we refuse it; JsonPushParserTest.NulAfterValueIsRefused covers it.
std::string Mutate(const std::string& doc, Generator& gen) {
  static const char* kInserts[] = {
      ",", "]", "}", "[", "{", ":", "\"", "\\", "0", "00", "-", ".", "e", "+", " ", "x", "\x01", "\x1f",
      "\x80", "\xBF", "\xC0\x80", "\xC1\xBF", "\xE0\x80\x80", "\xED\xA0\x80", "\xF4\x90\x80\x80",
      "\xF5\x80\x80\x80", "\xFF", "\xC3", "\xE2\x82", "\\ud800", "\\udc00", "\\ud800\\u0041", "\\ud800x",
      "\\u12", "\\x", "tru", "nul", "fals", "truex", ",]", ",}", "1e400", "-1e400", "01", "-01", "1.", ".5",
      "1e", "1e+", "--1", "\t", "\n", "\v", "\f", "\xEF\xBB\xBF"};
  static const char* kInString[] = {
      "\x01", "\x1f", "\t", "\n", "\x7f", "\x80", "\xC1\xBF", "\xC2", "\xDF\xC0", "\xE0\x9F\xBF",
      "\xE0\xA0", "\xED\xA0\x80", "\xED\x9F\xBF", "\xEF\xBF\xC0", "\xF0\x8F\xBF\xBF",
      "\xF0\x90\x80\x80", "\xF4\x8F\xBF\xBF", "\xF4\x90\x80\x80", "\xF8\x88\x80\x80\x80",
      "\\u", "\\uzzzz", "\\u00G0", "\\a", "\\U0041", "\\ud800", "\\udbff\\udbff", "\\udfff",
      "\\ud800\\n", "\\ud800\\u", "\\\"", "\\"};
  std::string s = doc;
  const std::size_t quote = s.find('"', gen.Pick(s.size() + 1));
  if (quote != std::string::npos && gen.Pick(3) == 0) {  // inside a string
    s.insert(quote + 1, kInString[gen.Pick(std::size(kInString))]);
    return s;
  }
  switch (gen.Pick(5)) {
    case 0:  // truncate
      s.resize(s.empty() ? 0 : gen.Pick(s.size()));
      break;
    case 1: {  // flip a byte
      if (s.empty()) break;
      char c = static_cast<char>(gen.Pick(256));
      if (c == '\0') c = '\x02';
      s[gen.Pick(s.size())] = c;
      break;
    }
    case 2:  // delete a byte
      if (!s.empty()) s.erase(gen.Pick(s.size()), 1);
      break;
    default:  // insert something troublesome
      s.insert(gen.Pick(s.size() + 1), kInserts[gen.Pick(std::size(kInserts))]);
      break;
  }
  return s;
}

// Checks all three feeding schemes against nlohmann on `doc`; returns
// whether nlohmann accepted it.
bool ExpectSameAsNlohmann(const std::string& doc, std::mt19937& rng, std::size_t stop_after = 0) {
  NlohmannRecorder ref(stop_after);
  json::sax_parse(doc, &ref);
  const Outcome whole = ParseWhole(doc, stop_after);
  const Outcome bytewise = ParseBytewise(doc, stop_after);
  const Outcome cut = ParseRandomCuts(doc, rng, stop_after);
  const bool ref_accepted = !ref.rejected;
  EXPECT_EQ(whole.status.ok(), ref_accepted) << doc << "\n" << whole.status.ToString();
  EXPECT_EQ(whole.log, ref.log) << doc;
  EXPECT_EQ(bytewise.log, whole.log) << doc;
  EXPECT_EQ(cut.log, whole.log) << doc;
  // The same error, at the same offset, however the document was cut.
  EXPECT_EQ(bytewise.status.ToString(), whole.status.ToString()) << doc;
  EXPECT_EQ(cut.status.ToString(), whole.status.ToString()) << doc;
  if (!whole.status.ok()) {
    const long long at = ErrorOffset(whole.status);
    EXPECT_GE(at, 0) << whole.status.ToString();
    EXPECT_LE(at, static_cast<long long>(doc.size())) << doc;
  }
  return ref_accepted;
}

TEST(JsonPushParserTest, MatchesNlohmannOnGeneratedDocumentsHoweverCut) {
  // Random valid documents and broken variants give nlohmann's events and verdict.
  Generator gen(20240611);
  int accepted = 0, rejected = 0;
  std::size_t total_bytes = 0;
  for (int i = 0; i < 4000 && !HasFailure(); ++i) {
    const std::string doc = gen.Document();
    total_bytes += doc.size();
    EXPECT_TRUE(ExpectSameAsNlohmann(doc, gen.rng())) << doc;
    for (int m = 0; m < 4; ++m) {
      std::string bad = Mutate(doc, gen);
      if (gen.Pick(4) == 0) bad = Mutate(bad, gen);
      (ExpectSameAsNlohmann(bad, gen.rng()) ? accepted : rejected) += 1;
    }
  }
  // The mutations mostly break documents, and some survive (e.g. a deleted space).
  EXPECT_GT(total_bytes, 400000u);  // documents of some size, not just scalars
  EXPECT_GT(rejected, 3000);
  EXPECT_GT(accepted, 100);
}

TEST(JsonPushParserTest, StopsWhereNlohmannStops) {
  // A callback returning false ends the events at the same place as in nlohmann.
  Generator gen(7);
  for (int i = 0; i < 300 && !HasFailure(); ++i) {
    const std::string doc = gen.Document();
    ExpectSameAsNlohmann(doc, gen.rng(), 1 + gen.Pick(8));
  }
}

TEST(JsonPushParserTest, HandCasesGiveExactEvents) {
  // A document with every kind of value gives exactly these events, however cut.
  const std::string doc = R"({"a":[1,-2,3.5e2,true,false,null,"x\u00e9\ud83d\ude00"]})";
  const std::vector<std::string> want = {
      "{ 18446744073709551615", "key a", "[ 18446744073709551615", "uint 1", "int -2",
      "float 350 3.5e2", "true", "false", "null", "string x\xC3\xA9\xF0\x9F\x98\x80", "]", "}"};
  Outcome whole = ParseWhole(doc);
  ASSERT_TRUE(whole.status.ok()) << whole.status.ToString();
  EXPECT_EQ(whole.log, want);
  EXPECT_EQ(ParseBytewise(doc).log, want);
}

TEST(JsonPushParserTest, IntegersBecomeFloatsPastTheirRange) {
  // nlohmann's rule at the int64 / uint64 edges.
  EXPECT_EQ(ParseWhole("18446744073709551615").log, std::vector<std::string>{"uint 18446744073709551615"});
  EXPECT_EQ(ParseWhole("18446744073709551616").log,
            std::vector<std::string>{FloatEvent(18446744073709551616.0, "18446744073709551616")});
  EXPECT_EQ(ParseWhole("-9223372036854775808").log, std::vector<std::string>{"int -9223372036854775808"});
  EXPECT_EQ(ParseWhole("-9223372036854775809").log,
            std::vector<std::string>{FloatEvent(-9223372036854775809.0, "-9223372036854775809")});
  EXPECT_EQ(ParseWhole("-0").log, std::vector<std::string>{"int 0"});
  EXPECT_EQ(ParseWhole("1e-400").log, std::vector<std::string>{FloatEvent(0.0, "1e-400")});
}

TEST(JsonPushParserTest, RefusesNumbersPastDoubleRange) {
  // 1e400 has no finite double: an error at the number, no event.
  for (const char* doc : {"1e400", "[-1e400]", "1.7976931348623159e308"}) {
    Outcome out = ParseBytewise(doc);
    EXPECT_EQ(out.status.code(), core::StatusCode::kInvalidArgument) << doc;
    EXPECT_NE(out.status.message().find("not valid JSON"), std::string::npos);
    for (const std::string& line : out.log) EXPECT_EQ(line.rfind("float", 0), std::string::npos) << doc;
  }
  EXPECT_EQ(ErrorOffset(ParseWhole("[-1e400]").status), 1);
}

TEST(JsonPushParserTest, FinishCompletesATopLevelNumber) {
  // A number can only end at Finish when nothing follows it.
  Recorder rec;
  JsonPushParser parser(rec, 10);
  ASSERT_TRUE(parser.Feed("4").ok());
  ASSERT_TRUE(parser.Feed("2").ok());
  EXPECT_TRUE(rec.log.empty());
  ASSERT_TRUE(parser.Finish().ok());
  EXPECT_EQ(rec.log, std::vector<std::string>{"uint 42"});
}

TEST(JsonPushParserTest, RefusesTruncatedDocumentsAtFinish) {
  // An open literal, string, number or container at the end is an error at the document length.
  for (const char* doc : {"tru", "\"abc", "\"\\u00", "-", "1.", "1e+", "[1", "{\"a\":1", "{\"a\"", "\xEF\xBB"}) {
    Recorder rec;
    JsonPushParser parser(rec, 10);
    ASSERT_TRUE(parser.Feed(doc).ok()) << doc;
    const core::Status st = parser.Finish();
    EXPECT_EQ(st.code(), core::StatusCode::kInvalidArgument) << doc;
    EXPECT_EQ(ErrorOffset(st), static_cast<long long>(std::string(doc).size())) << st.ToString();
  }
}

TEST(JsonPushParserTest, RefusesEmptyDocuments) {
  // Nothing but whitespace is not JSON.
  for (const char* doc : {"", " \t\r\n"}) {
    const core::Status st = ParseWhole(doc).status;
    EXPECT_EQ(st.code(), core::StatusCode::kInvalidArgument);
    EXPECT_NE(st.message().find("not valid JSON"), std::string::npos);
  }
}

TEST(JsonPushParserTest, ErrorOffsetPointsAtTheFirstBadByte) {
  // N in "at byte N" is the offending byte, counted from the document start.
  struct Case {
    const char* doc;
    long long at;
  };
  const Case cases[] = {
      {"[1,]", 3},          {"{\"a\":1,}", 7},   {"01", 1},          {"[tx]", 2},
      {"\"a\x01\"", 2},     {"\"\xC0\x80\"", 1}, {"\"\xE0\x80\"", 2}, {"\"\\udc00\"", 6},
      {"\"\\ud800x\"", 7},  {"\"\\q\"", 2},      {"1 2", 2},         {"{1:2}", 1},
      {"{\"a\" 1}", 5},     {"[1.x]", 3},        {" \xEF\xBB\xBF", 1}, {"\xEF\xBB\xBE", 2},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(ErrorOffset(ParseWhole(c.doc).status), c.at) << c.doc;
    EXPECT_EQ(ErrorOffset(ParseBytewise(c.doc).status), c.at) << c.doc;
  }
}

TEST(JsonPushParserTest, NulAfterValueIsRefused) {
  // RFC 8259 has no NUL outside strings (nlohmann alone ends the input there).
  const std::string doc("1\0x", 3);
  const core::Status st = ParseWhole(doc).status;
  EXPECT_EQ(ErrorOffset(st), 1) << st.ToString();
}

TEST(JsonPushParserTest, SkipsAByteOrderMarkAtTheStart) {
  // As nlohmann, a UTF-8 BOM before the value is ignored.
  Outcome out = ParseBytewise("\xEF\xBB\xBF[true]");
  ASSERT_TRUE(out.status.ok()) << out.status.ToString();
  EXPECT_EQ(out.log, (std::vector<std::string>{"[ 18446744073709551615", "true", "]"}));
}

TEST(JsonPushParserTest, DepthLimitIsExact) {
  // D nested containers are accepted, the bracket of level D+1 is refused.
  const int d = 4;
  EXPECT_TRUE(Parse("[{\"a\":[[1]]}]", {}, 0, d).status.ok());
  const Outcome deep = Parse("[{\"a\":[[[1]]]}]", {}, 0, d);
  EXPECT_EQ(deep.status.code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(deep.status.message(), "JSON nested deeper than 4 levels");
  EXPECT_EQ(deep.log.size(), 5u);  // the four containers opened before it and the key
  // Siblings do not add up.
  EXPECT_TRUE(Parse("[[[[]]],[[[]]],{\"x\":{\"y\":{}}}]", {}, 0, d).status.ok());
}

TEST(JsonPushParserTest, StoppedParserIgnoresTheRest) {
  // After a callback returns false no event comes and Feed/Finish are Ok, even on garbage.
  Recorder rec(2);
  JsonPushParser parser(rec, 10);
  EXPECT_TRUE(parser.Feed("[1,2,3").ok());
  EXPECT_TRUE(parser.stopped());
  EXPECT_TRUE(parser.Feed("]]]]garbage").ok());
  EXPECT_TRUE(parser.Finish().ok());
  EXPECT_EQ(rec.log, (std::vector<std::string>{"[ 18446744073709551615", "uint 1"}));
}

TEST(JsonPushParserTest, ErrorIsSticky) {
  // After an error every call returns it again, and no event follows.
  Recorder rec;
  JsonPushParser parser(rec, 10);
  const core::Status first = parser.Feed("[1,x");
  ASSERT_FALSE(first.ok());
  EXPECT_EQ(first.message(), parser.Feed("2]").message());
  EXPECT_EQ(first.message(), parser.Finish().message());
  EXPECT_EQ(rec.log.size(), 2u);
  EXPECT_EQ(first.field(), "");
}

TEST(JsonPushParserTest, RefusesTokensLongerThanTheLimit) {
  // Strings, keys and numbers are limited to max_token_bytes decoded bytes.
  EXPECT_TRUE(Parse("\"abcd\"", {}, 0, 10, 4).status.ok());
  EXPECT_TRUE(Parse("\"\\u00e9\\u00e9\"", {}, 0, 10, 4).status.ok());  // 4 decoded bytes
  EXPECT_TRUE(Parse("1234", {}, 0, 10, 4).status.ok());
  for (const char* doc : {"\"abcde\"", "{\"abcde\":1}", "12345", "\"\\u00e9\\u00e9a\"", "\"\xC3\xA9\xC3\xA9\xC3\xA9\""}) {
    const Outcome out = Parse(doc, {}, 0, 10, 4);
    EXPECT_EQ(out.status.code(), core::StatusCode::kInvalidArgument) << doc;
    EXPECT_NE(out.status.message().find("longer than 4 bytes"), std::string::npos) << out.status.ToString();
    std::vector<std::size_t> cuts;
    for (std::size_t i = 1; i < std::string(doc).size(); ++i) cuts.push_back(i);
    EXPECT_EQ(Parse(doc, cuts, 0, 10, 4).status.ToString(), out.status.ToString());
  }
}

// A body like an import: objects with numbers and short strings.
std::string BigDocument(std::size_t bytes) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coord(-50.0, 50.0);
  std::string doc = "{\"nodes\":[";
  char buf[256];
  for (int id = 1; doc.size() < bytes; ++id) {
    std::snprintf(buf, sizeof buf,
                  "%s{\"id\":%d,\"class\":\"chair\",\"label\":\"chair %d\",\"position\":{\"x\":%.6f,\"y\":%.6f,"
                  "\"z\":%.3f},\"seen\":%d,\"score\":%.4f}",
                  id == 1 ? "" : ",", id, id, coord(rng), coord(rng), coord(rng) / 10, id % 97, coord(rng) / 50);
    doc += buf;
  }
  return doc + "],\"edges\":[]}";
}

struct CountingSax {
  std::size_t events = 0;
  bool null() { return ++events; }
  bool boolean(bool) { return ++events; }
  bool number_integer(json::number_integer_t) { return ++events; }
  bool number_unsigned(json::number_unsigned_t) { return ++events; }
  bool number_float(json::number_float_t, const json::string_t&) { return ++events; }
  bool string(json::string_t&) { return ++events; }
  bool binary(json::binary_t&) { return ++events; }
  bool start_object(std::size_t) { return ++events; }
  bool key(json::string_t&) { return ++events; }
  bool end_object() { return ++events; }
  bool start_array(std::size_t) { return ++events; }
  bool end_array() { return ++events; }
  bool parse_error(std::size_t, const std::string&, const json::exception&) { return false; }
};

class CountingEvents : public JsonEvents {
 public:
  bool null() override { return ++events; }
  bool boolean(bool) override { return ++events; }
  bool number_integer(std::int64_t) override { return ++events; }
  bool number_unsigned(std::uint64_t) override { return ++events; }
  bool number_float(double, const std::string&) override { return ++events; }
  bool string(std::string&) override { return ++events; }
  bool start_object(std::size_t) override { return ++events; }
  bool key(std::string&) override { return ++events; }
  bool end_object() override { return ++events; }
  bool start_array(std::size_t) override { return ++events; }
  bool end_array() override { return ++events; }
  std::size_t events = 0;
};

TEST(JsonPushParserTest, ParsesA16MegabyteBodyInChunks) {
  // A 16 MB import-like body fed in 64 KB chunks gives as many events as nlohmann;
  // prints both throughputs (informative, not asserted).
  const std::string doc = BigDocument(16u << 20);
  using Clock = std::chrono::steady_clock;
  CountingSax ref;
  const auto t0 = Clock::now();
  ASSERT_TRUE(json::sax_parse(doc, &ref));
  const auto t1 = Clock::now();
  CountingEvents ours;
  JsonPushParser parser(ours, 64);
  for (std::size_t at = 0; at < doc.size(); at += 65536) {
    ASSERT_TRUE(parser.Feed(std::string_view(doc).substr(at, 65536)).ok());
  }
  ASSERT_TRUE(parser.Finish().ok());
  const auto t2 = Clock::now();
  EXPECT_EQ(ours.events, ref.events);
  const double mb = static_cast<double>(doc.size()) / (1 << 20);
  std::printf("[ json_push ] %.1f MB, %zu events: JsonPushParser %.0f MB/s, nlohmann sax_parse %.0f MB/s\n", mb,
              ours.events, mb / std::chrono::duration<double>(t2 - t1).count(),
              mb / std::chrono::duration<double>(t1 - t0).count());
}

}  // namespace
}  // namespace oltsm::api
