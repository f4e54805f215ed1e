#include "clients/dataset/random.h"

#include <cmath>
#include <numbers>

namespace oltsm::dataset {

std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

double Rng::Uniform() {
  // 53 random mantissa bits → exactly representable multiples of 2^-53.
  return static_cast<double>(engine_() >> 11) * 0x1.0p-53;
}

std::uint64_t Rng::UniformInt(std::uint64_t n) {
  const std::uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  std::uint64_t x = engine_();
  while (x >= limit) x = engine_();
  return x % n;
}

double Rng::Normal(double mean, double sigma) {
  if (has_cached_normal_) {
    has_cached_normal_ = false;
    return mean + sigma * cached_normal_;
  }
  // z0 = √(−2 ln u1) cos(2π u2),  z1 = √(−2 ln u1) sin(2π u2),  u1 ∈ (0, 1].
  const double u1 = 1.0 - Uniform();
  const double u2 = Uniform();
  const double radius = std::sqrt(-2.0 * std::log(u1));
  const double angle = 2.0 * std::numbers::pi * u2;
  cached_normal_ = radius * std::sin(angle);
  has_cached_normal_ = true;
  return mean + sigma * radius * std::cos(angle);
}

bool Rng::Bernoulli(double p) {
  if (p <= 0.0) return false;
  if (p >= 1.0) return true;
  return Uniform() < p;
}

int Rng::Poisson(double lambda) {
  if (lambda <= 0.0) return 0;
  if (lambda > 30.0) {
    const double x = std::round(Normal(lambda, std::sqrt(lambda)));
    return x < 0.0 ? 0 : static_cast<int>(x);
  }
  // Knuth: count uniforms until their product drops below e^−λ.
  const double limit = std::exp(-lambda);
  int k = 0;
  double product = Uniform();
  while (product > limit) {
    ++k;
    product *= Uniform();
  }
  return k;
}

}  // namespace oltsm::dataset
