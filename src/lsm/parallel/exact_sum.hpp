#pragma once
// An exact sum of doubles: every finite double is an integer multiple of 2^-1074, so a fixed-point
// accumulator of 32-bit digits (held in int64 for carry headroom) adds each value with no rounding
// at all. The sum is then rounded once, to nearest even: the correctly rounded sum, the same bits
// whatever the order of the additions, the partition among threads or ranks, or the rank count.
// Ranks combine accumulators by adding digits (an integer MPI_SUM, associative): see mpi_reduce.hpp.
#include <array>
#include <cstdint>
#include <span>

namespace lsm::parallel {

class ExactSum {
 public:
  // Bit 0 of digit k weighs 2^(32 k - 1074); 66 digits span the finite doubles (2^971 * (2^53 - 1)),
  // two more hold the carries of up to 2^64 additions of the largest double.
  static constexpr int digits = 68;
  static constexpr int digit_bits = 32;

  void add(double v);  // v must be finite (NaN or infinity: std::domain_error)
  void add(std::span<const double> values) {
    for (double v : values) add(v);
  }
  void add(const ExactSum& other);
  // Carries propagated: digits 0..digits-2 in [0, 2^32), the top one signed (the sign of the sum).
  void normalise();
  // The exact sum rounded to the nearest double, ties to even (overflow gives +-infinity).
  double value() const;

  // The raw digits, for combining across ranks: normalise() first, then digits may be summed
  // elementwise by up to 2^31 parties without overflow.
  std::array<std::int64_t, digits>& raw() { return digit_; }
  const std::array<std::int64_t, digits>& raw() const { return digit_; }

 private:
  std::array<std::int64_t, digits> digit_{};
  std::int64_t adds_since_normalise_ = 0;
};

}  // namespace lsm::parallel
