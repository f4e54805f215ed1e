#pragma once
// Class code of a walk (paper eq. 3, corrected). The paper writes
// S^C = c_0 k^R + … + c_R with exponents that do not match its term count and
// a radix k = number of classes that changes as the class table grows. Here:
//
//   S^C(w) = Σ_{i=0}^{L−1} (c_i + 1) · B^{L−1−i}          (eq. 3, corrected)
//
// over a fixed radix B larger than any class count (default 2^10), with digit
// c_i + 1 ∈ [1, B−1] so a leading class 0 still counts, and keyed with the
// walk length L: walks of different lengths never collide, and codes survive
// an append-only class table. Checked bound: B^L < 2^63.

#include <cstdint>
#include <span>

#include "core/ids.h"
#include "core/status.h"

namespace oltsm::core {

inline constexpr std::uint64_t kDefaultClassRadix = 1u << 10;

// A class code keyed with its walk length.
struct ClassCode {
  int length = 0;           // L, number of nodes
  std::uint64_t value = 0;  // S^C(w)
  auto operator<=>(const ClassCode&) const = default;
};

// OK if radix ≥ 2 and radix^length < 2^63 (no overflow); InvalidArgument
// naming "radix" or "length" otherwise.
Status CheckClassCodeBound(std::uint64_t radix, int length);

// S^C of the class sequence. InvalidArgument if the bound fails, a class is
// invalid, or c_i + 1 ≥ radix.
Result<ClassCode> ComputeClassCode(std::span<const ClassId> classes,
                                   std::uint64_t radix = kDefaultClassRadix);

// One Horner step, S ← S·B + (c + 1), for incremental enumeration; the caller
// has checked the bound for the final length.
inline std::uint64_t ExtendClassCode(std::uint64_t code, ClassId c, std::uint64_t radix) {
  return code * radix + static_cast<std::uint64_t>(c.value + 1);
}

// 64-bit mix (splitmix64 finalizer); stable across platforms, used for every
// hash that must agree between a query and the map. Inline: walk enumeration
// hashes every complete walk it meets.
inline std::uint64_t MixHash(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace oltsm::core
