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
