// The exact sum: correctly rounded (IEEE addition of two doubles is correctly rounded, so a pair
// must give a + b to the bit; a product n * v likewise), and the same bits in any order or split.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "lsm/parallel/exact_sum.hpp"

namespace lsm::parallel {
namespace {

double exact(std::initializer_list<double> values) {
  ExactSum s;
  for (double v : values) s.add(v);
  return s.value();
}

std::uint64_t bits(double v) { return std::bit_cast<std::uint64_t>(v); }

TEST(ExactSum, CancellationLosesNothing) {
  EXPECT_EQ(exact({1e300, 1.0, -1e300}), 1.0);          // a plain sum gives 0
  EXPECT_EQ(exact({1e308, 1e308, -1e308}), 1e308);      // a plain sum overflows to infinity
  EXPECT_EQ(exact({0.1, 0.2, -0.3}), std::ldexp(1.0, -55));  // the doubles sum to 2^-55 exactly
  EXPECT_EQ(exact({}), 0.0);
  EXPECT_EQ(exact({-2.5}), -2.5);
  const double tiny = std::numeric_limits<double>::denorm_min();
  EXPECT_EQ(exact({tiny, tiny}), 2 * tiny);
  EXPECT_EQ(exact({3 * tiny, -tiny, 1.0, -1.0}), 2 * tiny);
  EXPECT_EQ(exact({std::numeric_limits<double>::max(), std::numeric_limits<double>::max()}),
            std::numeric_limits<double>::infinity());
  EXPECT_THROW(exact({1.0, std::nan("")}), std::domain_error);
}

TEST(ExactSum, TiesRoundToEven) {
  const double u = std::ldexp(1.0, -53);  // half an ulp of 1
  EXPECT_EQ(exact({1.0, u}), 1.0);                                   // tie, 1 is even
  EXPECT_EQ(exact({1.0 + 2 * u, u}), 1.0 + 4 * u);                   // tie, rounds up to even
  EXPECT_EQ(exact({1.0, u, std::ldexp(1.0, -200)}), 1.0 + 2 * u);    // just above the tie
  EXPECT_EQ(exact({1.0, u, -std::ldexp(1.0, -200)}), 1.0);           // just below
}

TEST(ExactSum, PairsMatchIeeeAddition) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> e(-1074, 970), near(-60, 60);
  auto draw = [&](int ex) {
    const auto m = static_cast<double>(rng() >> 11);  // 53 random bits
    return (rng() & 1 ? 1 : -1) * std::ldexp(m, std::clamp(ex, -1074, 970) - 52);
  };
  int checked = 0;
  for (int k = 0; k < 200000; ++k) {
    const int ea = e(rng);
    const double a = draw(ea), b = draw(k % 4 ? ea + near(rng) : e(rng));
    ASSERT_EQ(bits(exact({a, b})), bits(a + b == 0 ? 0.0 : a + b)) << a << " + " << b;
    ++checked;
  }
  // n copies of v: the exact sum is n v, so the answer is the rounded product.
  ExactSum s;
  const int n = 1000003;
  for (int k = 0; k < n; ++k) s.add(0.1);
  EXPECT_EQ(s.value(), n * 0.1);
  std::printf("[ figures ] %d random pairs (subnormal to 1e292) equal IEEE a + b to the bit\n", checked);
}

TEST(ExactSum, SameBitsInAnyOrderOrSplit) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> ex(-40, 40), m(-1, 1);
  std::vector<double> v(20000);
  for (auto& x : v) x = m(rng) * std::pow(10.0, ex(rng));
  ExactSum ref;
  ref.add(v);
  const auto want = bits(ref.value());
  double plain_min = 1e300, plain_max = -1e300;
  for (int trial = 0; trial < 10; ++trial) {
    std::shuffle(v.begin(), v.end(), rng);
    ExactSum s;
    s.add(v);
    EXPECT_EQ(bits(s.value()), want);
    // Split into uneven pieces, summed apart and combined (as threads or ranks would).
    ExactSum total;
    for (std::size_t lo = 0; lo < v.size();) {
      const std::size_t len = std::min<std::size_t>(v.size() - lo, 1 + rng() % 3000);
      ExactSum piece;
      piece.add(std::span<const double>(v.data() + lo, len));
      total.add(piece);
      lo += len;
    }
    EXPECT_EQ(bits(total.value()), want);
    double plain = 0;
    for (double x : v) plain += x;
    plain_min = std::min(plain_min, plain), plain_max = std::max(plain_max, plain);
  }
  std::printf("[ figures ] exact sum %.17g in every order; plain sums spread over [%.17g, %.17g]\n",
              ref.value(), plain_min, plain_max);
}

}  // namespace
}  // namespace lsm::parallel
