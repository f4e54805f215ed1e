#include "core/status.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

Result<int> Half(int v) {
  if (v % 2) return InvalidArgument("odd", "/v");
  return v / 2;
}

Status UseHalf(int v, int* out) {
  Result<int> r = Half(v);
  if (!r.ok()) return r.status();
  *out = *r;
  return Status::Ok();
}

// A Result holds either a value or the error that explains its absence.
TEST(StatusTest, ResultHoldsValueOrError) {
  EXPECT_EQ(Half(4).value(), 2);
  Result<int> bad = Half(3);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad.error().field(), "/v");
  EXPECT_EQ(bad.value_or(-1), -1);
  int out = 0;
  EXPECT_TRUE(UseHalf(8, &out).ok());
  EXPECT_EQ(out, 4);
  EXPECT_EQ(UseHalf(1, &out).ToString(), "invalid_argument: odd (at /v)");
}

// Field prefixes compose into a JSON pointer from the request root.
TEST(StatusTest, FieldPrefixComposes) {
  Status s = InvalidArgument("bad score", "/detections/0/score").WithFieldPrefix("/frames/3");
  EXPECT_EQ(s.field(), "/frames/3/detections/0/score");
  EXPECT_EQ(Unavailable("read-only", 2000).retry_after_ms(), 2000);
}

}  // namespace
}  // namespace oltsm::core
