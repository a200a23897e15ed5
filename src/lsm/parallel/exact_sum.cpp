#include "lsm/parallel/exact_sum.hpp"

#include <bit>
#include <cmath>
#include <stdexcept>

namespace lsm::parallel {

namespace {
__extension__ typedef unsigned __int128 u128;  // GCC and Clang: exact 85-bit shifts
constexpr std::int64_t digit_mask = (std::int64_t{1} << ExactSum::digit_bits) - 1;
// Each add changes a digit by less than 2^32, so 2^30 adds keep |digit| below 2^62.
constexpr std::int64_t adds_before_carry = std::int64_t{1} << 30;
}  // namespace

void ExactSum::add(double v) {
  if (!std::isfinite(v)) throw std::domain_error("ExactSum: a value to sum is not finite");
  if (v == 0) return;
  const auto bits = std::bit_cast<std::uint64_t>(v);
  const int biased = static_cast<int>((bits >> 52) & 0x7ff);
  std::uint64_t mantissa = bits & ((std::uint64_t{1} << 52) - 1);
  int position;  // bit offset of the mantissa's unit above 2^-1074
  if (biased == 0) {
    position = 0;  // subnormal: mantissa * 2^-1074
  } else {
    mantissa |= std::uint64_t{1} << 52;
    position = biased - 1;  // mantissa * 2^(biased - 1075)
  }
  const int k = position / digit_bits;
  const u128 shifted = u128{mantissa} << (position % digit_bits);  // at most 84 bits: three digits
  const std::int64_t d0 = static_cast<std::int64_t>(shifted & digit_mask);
  const std::int64_t d1 = static_cast<std::int64_t>((shifted >> 32) & digit_mask);
  const std::int64_t d2 = static_cast<std::int64_t>(shifted >> 64);
  if (bits >> 63) {
    digit_[k] -= d0, digit_[k + 1] -= d1, digit_[k + 2] -= d2;
  } else {
    digit_[k] += d0, digit_[k + 1] += d1, digit_[k + 2] += d2;
  }
  if (++adds_since_normalise_ == adds_before_carry) normalise();
}

void ExactSum::add(const ExactSum& other) {
  ExactSum b = other;
  b.normalise();
  normalise();
  for (int k = 0; k < digits; ++k) digit_[k] += b.digit_[k];
  normalise();
}

void ExactSum::normalise() {
  for (int k = 0; k + 1 < digits; ++k) {
    const std::int64_t carry = digit_[k] >> digit_bits;  // arithmetic shift: floor division
    digit_[k] -= carry * (std::int64_t{1} << digit_bits);
    digit_[k + 1] += carry;
  }
  adds_since_normalise_ = 0;
}

double ExactSum::value() const {
  ExactSum m = *this;
  m.normalise();
  const bool negative = m.digit_[digits - 1] < 0;
  if (negative) {  // the magnitude: negate every digit and carry again
    for (auto& d : m.digit_) d = -d;
    m.normalise();
  }
  int top = digits - 1;
  while (top >= 0 && m.digit_[top] == 0) --top;
  if (top < 0) return 0.0;
  // The top four digits (at least 97 significant bits when there are lower digits) and a sticky bit.
  u128 head = 0;
  for (int k = top; k > top - 4; --k)
    head = (head << digit_bits) | static_cast<std::uint64_t>(k >= 0 ? m.digit_[k] : 0);
  bool sticky = false;
  for (int k = top - 4; k >= 0; --k) sticky |= m.digit_[k] != 0;
  int unit_exponent = (top - 3) * digit_bits - 1074;  // weight of bit 0 of head
  const auto high = static_cast<std::uint64_t>(head >> 64);
  const int length = high ? 128 - std::countl_zero(high)
                          : 64 - std::countl_zero(static_cast<std::uint64_t>(head));
  std::uint64_t mantissa;
  if (length > 53) {
    const int drop = length - 53;
    const u128 rest = head & ((u128{1} << drop) - 1);
    const u128 half = u128{1} << (drop - 1);
    mantissa = static_cast<std::uint64_t>(head >> drop);
    if (rest > half || (rest == half && (sticky || (mantissa & 1)))) ++mantissa;
    unit_exponent += drop;
  } else {
    // Fewer than 54 bits and nothing below: exact (subnormal results land here, and are exact).
    mantissa = static_cast<std::uint64_t>(head);
  }
  const double magnitude = std::ldexp(static_cast<double>(mantissa), unit_exponent);
  return negative ? -magnitude : magnitude;
}

}  // namespace lsm::parallel
