#include "core/heading_bias.h"

#include <gtest/gtest.h>

#include <cmath>

namespace oltsm::core {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A constant bias measured frame after frame is learnt, and its variance shrinks.
TEST(HeadingBiasTest, ConstantBiasIsLearntFromRepeatedMeasurements) {
  HeadingBias b;
  const double p0 = b.variance();
  for (int k = 0; k < 20; ++k) {
    b.Predict(0.1, 0.1);
    b.Update(12.0 * kDeg, (1.0 * kDeg) * (1.0 * kDeg), (3.0 * kDeg) * (3.0 * kDeg));
  }
  EXPECT_NEAR(b.value(), 12.0 * kDeg, 0.5 * kDeg);
  EXPECT_LT(b.variance(), 0.2 * p0);
}

// Without measurements the estimate decays to 0 over the correlation length
// and its variance returns to the prior (eqs. B1–B2).
TEST(HeadingBiasTest, UnmeasuredBiasDecaysToThePrior) {
  HeadingBiasOptions o;
  HeadingBias b(o);
  b.Update(10.0 * kDeg, 1e-8, 0.0);  // R is floored at (0.5°)²: K ≈ 0.996
  EXPECT_NEAR(b.value(), 10.0 * kDeg, 0.1 * kDeg);
  const double before = b.value();
  b.Predict(o.correlation_m, 0.0);  // one correlation length: × e⁻¹
  EXPECT_NEAR(b.value(), before * std::exp(-1.0), 1e-9);
  for (int k = 0; k < 100; ++k) b.Predict(1.0, 0.0);
  EXPECT_NEAR(b.value(), 0.0, 0.01 * kDeg);
  EXPECT_NEAR(b.variance(), o.sigma_deg * kDeg * o.sigma_deg * kDeg, 1e-6);
}

// Turning on the spot (no travel) also decorrelates, through v_s·Δt.
TEST(HeadingBiasTest, TimeAloneDecorrelatesSlowly) {
  HeadingBias b;
  b.Update(10.0 * kDeg, 1e-8, 0.0);
  b.Predict(0.0, 1.0);
  EXPECT_LT(b.value(), 10.0 * kDeg);
  EXPECT_GT(b.value(), 9.0 * kDeg);
}

// A noisy measurement moves the bias by K_b only; the frame's own correction
// trusts the measurement more, since white noise is the frame's alone
// (eqs. B3–B5); the bias never leaves ±max_deg.
TEST(HeadingBiasTest, GainsWeighTheMeasurementAndTheEstimateIsClamped) {
  HeadingBiasOptions o;
  HeadingBias b(o);
  const double p = b.variance();
  // R = P, σ_w² = 0: both gains 1/2.
  EXPECT_NEAR(b.Update(6.0 * kDeg, p, 0.0), 3.0 * kDeg, 1e-9);
  EXPECT_NEAR(b.value(), 3.0 * kDeg, 1e-9);
  EXPECT_NEAR(b.variance(), 0.5 * p, 1e-12);
  // R = σ_w² = P: K_b = 1/3, K_f = 2/3.
  HeadingBias c(o);
  EXPECT_NEAR(c.Update(6.0 * kDeg, p, p), 4.0 * kDeg, 1e-9);
  EXPECT_NEAR(c.value(), 2.0 * kDeg, 1e-9);
  HeadingBias d(o);
  d.Update(90.0 * kDeg, 0.0, 0.0);
  EXPECT_NEAR(d.value(), o.max_deg * kDeg, 1e-9);
  d.Reset();
  EXPECT_EQ(d.value(), 0.0);
}

}  // namespace
}  // namespace oltsm::core
