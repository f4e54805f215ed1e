#include "core/class_code.h"

#include <gtest/gtest.h>

#include <vector>

namespace oltsm::core {
namespace {

__extension__ typedef unsigned __int128 U128;  // exact reference arithmetic

// A leading class 0 is a digit (c + 1 = 1), so (0,3,4,5) and (3,4,5) differ.
TEST(ClassCodeTest, LeadingClassZeroChangesTheCode) {
  const std::vector<ClassId> a{ClassId{0}, ClassId{3}, ClassId{4}, ClassId{5}};
  const std::vector<ClassId> b{ClassId{3}, ClassId{4}, ClassId{5}};
  const Result<ClassCode> ca = ComputeClassCode(a);
  const Result<ClassCode> cb = ComputeClassCode(b);
  ASSERT_TRUE(ca.ok() && cb.ok());
  EXPECT_NE(ca->value, cb->value);
  EXPECT_NE(*ca, *cb);
  EXPECT_EQ(ca->length, 4);
}

// S^C = Σ (c_i + 1) B^(L−1−i), by hand in radix 10.
TEST(ClassCodeTest, MatchesHandComputedValue) {
  const std::vector<ClassId> w{ClassId{1}, ClassId{0}, ClassId{7}};
  const Result<ClassCode> c = ComputeClassCode(w, 10);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->value, 2u * 100 + 1u * 10 + 8u);
}

// The largest configured radix and length fit below 2^63 exactly as
// computed with 128-bit arithmetic; one more length is refused.
TEST(ClassCodeTest, NoOverflowAtTheLargestRadixAndLength) {
  const std::uint64_t radix = kDefaultClassRadix;
  int max_len = 0;
  while (CheckClassCodeBound(radix, max_len + 1).ok()) ++max_len;
  EXPECT_EQ(max_len, 6);  // 2^60 < 2^63 ≤ 2^70
  std::vector<ClassId> w(static_cast<std::size_t>(max_len), ClassId{static_cast<int>(radix) - 2});
  const Result<ClassCode> c = ComputeClassCode(w, radix);
  ASSERT_TRUE(c.ok());
  U128 expected = 0;
  for (int i = 0; i < max_len; ++i) expected = expected * radix + (radix - 1);
  EXPECT_EQ(static_cast<U128>(c->value), expected);
  EXPECT_LT(expected, static_cast<U128>(1) << 63);
  w.push_back(ClassId{0});
  EXPECT_FALSE(ComputeClassCode(w, radix).ok());
  // A class that does not fit the radix is refused, never wrapped.
  EXPECT_FALSE(ComputeClassCode(std::vector<ClassId>{ClassId{static_cast<int>(radix) - 1}}, radix).ok());
}

}  // namespace
}  // namespace oltsm::core
