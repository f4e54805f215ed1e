#include "core/heading_bias.h"

#include <algorithm>
#include <cmath>

namespace oltsm::core {
namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;
}  // namespace

HeadingBias::HeadingBias(HeadingBiasOptions options) : options_(options) { Reset(); }

void HeadingBias::Reset() {
  delta_ = 0.0;
  p_ = options_.sigma_deg * kDeg * options_.sigma_deg * kDeg;
}

void HeadingBias::Predict(double travel_m, double dt_s) {
  // s = |Δp| + v_s Δt;  a = exp(−s / L)
  const double s = std::max(0.0, travel_m) + options_.turn_m_per_s * std::max(0.0, dt_s);
  const double a = std::exp(-s / options_.correlation_m);
  const double sigma_b2 = options_.sigma_deg * kDeg * options_.sigma_deg * kDeg;
  // b⁻ = a b;  P⁻ = a² P + σ_b² (1 − a²)   (eqs. B1–B2)
  delta_ *= a;
  p_ = a * a * p_ + sigma_b2 * (1.0 - a * a);
}

double HeadingBias::Update(double z_rad, double variance_rad2, double white_rad2) {
  const double floor = options_.min_measurement_sigma_deg * kDeg;
  const double r = std::max(variance_rad2, floor * floor);
  const double w = std::max(0.0, white_rad2);
  const double innovation = z_rad - delta_;
  // K_f = (P⁻ + σ_w²) / (P⁻ + σ_w² + R);  δ_f = b⁻ + K_f (z − b⁻)   (eq. B5)
  const double frame = delta_ + (p_ + w) / (p_ + w + r) * innovation;
  // K_b = P⁻ / (P⁻ + σ_w² + R);  b = b⁻ + K_b (z − b⁻);  P = (1 − K_b) P⁻   (eqs. B3–B4)
  const double k = p_ / (p_ + w + r);
  const double max = options_.max_deg * kDeg;
  delta_ = std::clamp(delta_ + k * innovation, -max, max);
  p_ = (1.0 - k) * p_;
  return frame;
}

}  // namespace oltsm::core
