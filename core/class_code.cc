#include "core/class_code.h"

#include <string>

namespace oltsm::core {

Status CheckClassCodeBound(std::uint64_t radix, int length) {
  if (radix < 2) return InvalidArgument("class-code radix must be ≥ 2", "radix");
  if (length < 1) return InvalidArgument("walk length must be ≥ 1", "length");
  // B^L < 2^63, checked without overflow: multiply while below 2^63 / B.
  constexpr std::uint64_t kLimit = std::uint64_t{1} << 63;
  std::uint64_t power = 1;
  for (int i = 0; i < length; ++i) {
    if (power > (kLimit - 1) / radix) {
      return InvalidArgument("radix^length must be < 2^63 (radix " + std::to_string(radix) +
                                 ", length " + std::to_string(length) + ")",
                             "length");
    }
    power *= radix;
  }
  return Status::Ok();
}

Result<ClassCode> ComputeClassCode(std::span<const ClassId> classes, std::uint64_t radix) {
  const int length = static_cast<int>(classes.size());
  OLTSM_RETURN_IF_ERROR(CheckClassCodeBound(radix, length));
  // S^C(w) = Σ_{i=0}^{L−1} (c_i + 1) · B^{L−1−i}   (eq. 3, corrected), by Horner.
  std::uint64_t code = 0;
  for (const ClassId c : classes) {
    if (!c.valid()) return InvalidArgument("walk class is invalid", "class");
    if (static_cast<std::uint64_t>(c.value) + 1 >= radix) {
      return InvalidArgument("class id " + std::to_string(c.value) + " does not fit radix " +
                                 std::to_string(radix),
                             "radix");
    }
    code = ExtendClassCode(code, c, radix);
  }
  return ClassCode{length, code};
}

}  // namespace oltsm::core
