#include "api/auth.h"

#include <gtest/gtest.h>

namespace oltsm::api {
namespace {

const char* kTokens = R"({"tokens":[
  {"token":"robot-token-0123456789","role":"robot","robot_id":"r1","maps":["hall"],"rate_per_s":10,"burst":2},
  {"token":"operator-token-0123456789","role":"operator"}]})";

// Known tokens give their principal; unknown or malformed headers are 401.
TEST(AuthTest, BearerTokensResolveToPrincipals) {
  auto auth = Authenticator::FromJson(kTokens);
  ASSERT_TRUE(auth.ok()) << auth.status().ToString();
  auto robot = (*auth)->Authenticate("Bearer robot-token-0123456789");
  ASSERT_TRUE(robot.ok());
  EXPECT_EQ(robot->role, Role::kRobot);
  EXPECT_EQ(robot->robot_id, "r1");
  EXPECT_TRUE(robot->MayUseMap("hall"));
  EXPECT_FALSE(robot->MayUseMap("other"));
  EXPECT_TRUE((*auth)->Authenticate("Bearer operator-token-0123456789")->MayUseMap("any"));
  EXPECT_EQ((*auth)->Authenticate("").status().code(), core::StatusCode::kUnauthenticated);
  EXPECT_EQ((*auth)->Authenticate("Basic abc").status().code(), core::StatusCode::kUnauthenticated);
  EXPECT_EQ((*auth)->Authenticate("Bearer robot-token-012345678").status().code(),
            core::StatusCode::kUnauthenticated);
}

// SipHash-2-4 gives the reference vectors of its paper (appendix A: key
// 00 01 … 0f, messages 00 01 … of lengths 0 to 16).
TEST(AuthTest, SipHashMatchesTheReferenceVectors) {
  const std::uint64_t k0 = 0x0706050403020100ull, k1 = 0x0f0e0d0c0b0a0908ull;
  std::string message;
  for (int i = 0; i < 16; ++i) message.push_back(static_cast<char>(i));
  EXPECT_EQ(SipHash24(k0, k1, ""), 0x726fdb47dd0e0e31ull);
  EXPECT_EQ(SipHash24(k0, k1, message.substr(0, 1)), 0x74f839c593dc67fdull);
  EXPECT_EQ(SipHash24(k0, k1, message.substr(0, 7)), 0xab0200f58b01d137ull);
  EXPECT_EQ(SipHash24(k0, k1, message.substr(0, 8)), 0x93f5f5799a932462ull);
  EXPECT_EQ(SipHash24(k0, k1, message.substr(0, 15)), 0xa129ca6149be45e5ull);
  EXPECT_EQ(SipHash24(k0, k1, message), 0x3f2acc7f57c29bdbull);
}

// Many tokens: each resolves to its own entry, a near miss to none, and a
// token listed twice to its first entry (the file's order, as before).
TEST(AuthTest, EveryOneOfManyTokensResolvesToItsEntry) {
  std::string text = R"({"tokens":[)";
  for (int i = 0; i < 5000; ++i) {
    // Appends, not operator+ chains: GCC 12 warns falsely (-Wrestrict) on those.
    text.append(R"({"token":"fleet-token-)").append(std::to_string(100000 + i));
    text.append(R"(","role":"robot","robot_id":"r)").append(std::to_string(i)).append(R"("},)");
  }
  text += R"({"token":"fleet-token-100007","role":"operator"}]})";
  auto auth = Authenticator::FromJson(text);
  ASSERT_TRUE(auth.ok()) << auth.status().ToString();
  for (int i = 0; i < 5000; i += 7) {
    auto p = (*auth)->Authenticate(std::string("Bearer fleet-token-").append(std::to_string(100000 + i)));
    ASSERT_TRUE(p.ok()) << i;
    EXPECT_EQ(p->robot_id, std::string("r").append(std::to_string(i)));
    EXPECT_EQ(p->index, static_cast<std::size_t>(i));
  }
  EXPECT_EQ((*auth)->Authenticate("Bearer fleet-token-1000070").status().code(), core::StatusCode::kUnauthenticated);
  EXPECT_EQ((*auth)->Authenticate("Bearer fleet-token-10000").status().code(), core::StatusCode::kUnauthenticated);
  auto twice = (*auth)->Authenticate("Bearer fleet-token-100007");
  ASSERT_TRUE(twice.ok());
  EXPECT_EQ(twice->role, Role::kRobot);
  EXPECT_EQ(twice->index, 7u);
}

// The token bucket admits the burst, then refuses with a retry hint, then
// refills at the configured rate.
TEST(AuthTest, RateLimitIsATokenBucket) {
  auto auth = Authenticator::FromJson(kTokens);
  ASSERT_TRUE(auth.ok());
  const Principal p = *(*auth)->Authenticate("Bearer robot-token-0123456789");
  EXPECT_TRUE((*auth)->Admit(p, 100.0).ok());
  EXPECT_TRUE((*auth)->Admit(p, 100.0).ok());
  core::Status over = (*auth)->Admit(p, 100.0);
  EXPECT_EQ(over.code(), core::StatusCode::kResourceExhausted);
  EXPECT_EQ(over.retry_after_ms(), 100);
  EXPECT_TRUE((*auth)->Admit(p, 100.15).ok());
}

// WouldAdmit answers as Admit would and takes nothing: asking it any number
// of times leaves the burst whole, and it refuses (same retry hint) exactly
// when the bucket is empty.
TEST(AuthTest, WouldAdmitTakesNoTokens) {
  auto auth = Authenticator::FromJson(kTokens);
  ASSERT_TRUE(auth.ok());
  const Principal p = *(*auth)->Authenticate("Bearer robot-token-0123456789");
  for (int k = 0; k < 10; ++k) EXPECT_TRUE((*auth)->WouldAdmit(p, 100.0).ok());
  EXPECT_TRUE((*auth)->Admit(p, 100.0).ok());
  EXPECT_TRUE((*auth)->WouldAdmit(p, 100.0).ok());
  EXPECT_EQ((*auth)->WouldAdmit(p, 100.0, 2.0).code(), core::StatusCode::kResourceExhausted);
  EXPECT_TRUE((*auth)->Admit(p, 100.0).ok());
  core::Status would = (*auth)->WouldAdmit(p, 100.0);
  core::Status over = (*auth)->Admit(p, 100.0);
  EXPECT_EQ(would.code(), core::StatusCode::kResourceExhausted);
  EXPECT_EQ(over.code(), core::StatusCode::kResourceExhausted);
  EXPECT_EQ(would.retry_after_ms(), over.retry_after_ms());
  EXPECT_TRUE((*auth)->WouldAdmit(p, 100.15).ok());
}

// A faulty tokens file is refused naming the entry.
TEST(AuthTest, BadTokensFileNamesTheEntry) {
  auto short_token = Authenticator::FromJson(R"({"tokens":[{"token":"abc","role":"admin"}]})");
  EXPECT_EQ(short_token.status().field(), "/tokens/0/token");
  auto bad_role = Authenticator::FromJson(R"({"tokens":[{"token":"0123456789abcdefg","role":"king"}]})");
  EXPECT_EQ(bad_role.status().field(), "/tokens/0/role");
  auto no_robot = Authenticator::FromJson(R"({"tokens":[{"token":"0123456789abcdefg","role":"robot"}]})");
  EXPECT_EQ(no_robot.status().field(), "/tokens/0/robot_id");
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abcd"));
}

}  // namespace
}  // namespace oltsm::api
