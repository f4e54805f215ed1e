#pragma once
// Portable random numbers for the generator. std::mt19937_64's output is fixed
// by the standard; the standard distributions are not (libstdc++ and libc++
// differ), so every distribution the datasets use is written here, over the
// engine's raw 64-bit output. Same seed, same numbers, on any compiler.

#include <cstdint>
#include <random>

namespace oltsm::dataset {

// SplitMix64 step: derives independent sub-seeds (per world, per session,
// per purpose) from one user seed.
std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t stream);

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  // Uniform in [0, 1): the top 53 bits of one engine output.
  double Uniform();
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n); n > 0. Multiply-shift on the top 32 bits is
  // not used: a 64-bit modulo with rejection keeps it exact.
  std::uint64_t UniformInt(std::uint64_t n);
  // N(mean, sigma²) by the Box–Muller transform (two uniforms per pair;
  // the second value is cached).
  double Normal(double mean = 0.0, double sigma = 1.0);
  // True with probability p (p clamped to [0, 1]).
  bool Bernoulli(double p);
  // Poisson(lambda) by Knuth's product of uniforms (lambda ≤ 30), else the
  // rounded normal approximation.
  int Poisson(double lambda);

 private:
  std::mt19937_64 engine_;
  bool has_cached_normal_ = false;
  double cached_normal_ = 0.0;
};

}  // namespace oltsm::dataset
