#include "api/json_util.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

namespace oltsm::api {
namespace {

std::string Quoted(std::string_view s) {
  std::string out;
  AppendJsonString(out, s);
  return out;
}

// Valid UTF-8 and printable ASCII pass as they are; quotes, backslashes and
// control characters are escaped as nlohmann escapes them.
TEST(JsonUtilTest, AppendJsonStringWritesWhatNlohmannWrites) {
  for (const std::string& s : {std::string("plain"), std::string("caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80"),
                              std::string("q\"b\\s/\b\f\n\r\t"), std::string("\x01\x1f\x7f", 3),
                              std::string("nul\0in", 6), std::string()}) {
    EXPECT_EQ(Quoted(s), nlohmann::json(s).dump()) << s;
  }
}

// Any other byte becomes U+FFFD, escaped: the result is valid JSON whatever
// a client sent, and what was well formed around it is kept.
TEST(JsonUtilTest, AppendJsonStringReplacesIllFormedUtf8) {
  const struct {
    std::string in, out;
  } cases[] = {
      {"\xFF", R"("\ufffd")"},
      {"a\xC3", R"("a\ufffd")"},                          // truncated
      {"\xC0\xAF", R"("\ufffd\ufffd")"},                   // overlong
      {"\xED\xA0\x80", R"("\ufffd\ufffd\ufffd")"},         // a surrogate
      {"\xF4\x90\x80\x80", R"("\ufffd\ufffd\ufffd\ufffd")"},  // past U+10FFFF
      {"\xE2\x82\xAC\x80x", "\"\xE2\x82\xAC\\ufffdx\""},   // a stray continuation byte
  };
  for (const auto& c : cases) {
    const std::string q = Quoted(c.in);
    EXPECT_EQ(q, c.out);
    EXPECT_FALSE(nlohmann::json::parse(q, nullptr, false).is_discarded()) << q;
  }
}

}  // namespace
}  // namespace oltsm::api
