// The bond loop's SIMD kernels (stepper/bond_kernels.cpp: SSE2, AVX2, AVX-512, chosen at run time)
// give the plain scalar code's results to the last bit: the same run with each kernel forced
// ends in the same bytes (positions, velocities, forces, broken bonds, contacts, energies), on 1
// and 2 threads. Kernels this CPU lacks are reported, not silently passed over.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <cstring>
#include <string>
#include <vector>

#include "lsm/core/threads.hpp"
#include "lsm/stepper/bond_kernels.hpp"
#include "lsm/stepper/simulation.hpp"
#include "support.hpp"

namespace lsm {
namespace {

// The run with the given bond kernel (then the state as test::run_on leaves it).
test::Outcome run_with(BondKernel kernel, const Config& c, int steps, int threads) {
  set_bond_kernel(kernel);
  return test::run_on(c, threads, steps);
}

// Every kernel this CPU runs, on 1 and 2 threads, against the scalar kernel on one thread.
void expect_all_kernels_equal(const Config& c, int steps, const char* what, std::int64_t min_broken) {
  const BondKernel before = bond_kernel();
  const test::Outcome ref = run_with(BondKernel::scalar, c, steps, 1);
  EXPECT_GT(ref.broken, min_broken);  // bonds break: the kernels' lengths decide which
  std::string ran = "scalar";
  for (const BondKernel k : {BondKernel::sse2, BondKernel::avx2, BondKernel::avx512}) {
    if (!bond_kernel_supported(k)) {
      std::printf("[ note    ] %s: this CPU has no %s kernel\n", what, bond_kernel_name(k));
      continue;
    }
    for (const int threads : {1, 2}) {
      const test::Outcome r = run_with(k, c, steps, threads);
      ASSERT_EQ(ref.state.size(), r.state.size()) << bond_kernel_name(k) << ", " << threads << " threads";
      EXPECT_EQ(0, std::memcmp(ref.state.data(), r.state.data(), ref.state.size()))
          << what << ": the state after " << steps << " steps differs with the " << bond_kernel_name(k)
          << " kernel on " << threads << " threads";
      ASSERT_EQ(ref.energies.size(), r.energies.size());
      EXPECT_EQ(0, std::memcmp(ref.energies.data(), r.energies.data(), ref.energies.size() * sizeof(double)))
          << what << ": energy samples differ with the " << bond_kernel_name(k) << " kernel";
      EXPECT_EQ(ref.broken, r.broken);
    }
    ran += std::string(", ") + bond_kernel_name(k);
  }
  set_bond_kernel(before);
  std::printf("[ figures ] %s, %d steps: %lld bonds broken, state %zu bytes equal with kernels %s "
              "(1 and 2 threads)\n",
              what, steps, static_cast<long long>(ref.broken), ref.state.size(), ran.c_str());
}

// A periodic lattice stretched at once with Weibull bond strengths: bonds break every step. 33 x
// 30 gives 2,970 bonds, so each kernel's leftover bonds (2970 = 11 x 256 + 154, not a multiple
// of 8) run through the scalar tail.
TEST(BondKernels, EveryKernelGivesTheScalarBitsOnAStretchedBreakingLattice) {
  Config c = test::stretched_breaking_lattice(33, 30);
  c.dt = 0.2;
  expect_all_kernels_equal(c, 120, "stretched periodic lattice 33x30", 50);
}

// A random packing (a rest length per bond) cut into grains with their own bond stiffness
// inside and between (two stiffness classes), shaken until bonds break: the kernels' paths that
// read r0 and k per bond.
TEST(BondKernels, EveryKernelGivesTheScalarBitsWithPerBondRestLengthsAndStiffnesses) {
  Config c{};  // (value-initialised: else GCC 12 warns, falsely, of the packing's strings)
  c.packing.emplace();
  c.packing->region = {0, 0, 24, 24};
  c.grains = GrainConfig{};
  c.grains->median = 8.0;
  c.grains->intra_k = 1.5;
  c.grains->inter_k = 0.8;
  c.grains->inter_eps_c = 0.01;
  c.viscosity = 0.01;
  c.initial_velocity_rms = 0.06;
  c.bond_eps_c = 0.01;
  Simulation probe = make_simulation(c);
  ASSERT_GE(probe.model().bonds.stiffness.size(), 2u);  // more than one stiffness class
  const auto& r0 = probe.model().bonds.r0;
  ASSERT_NE(*std::min_element(r0.begin(), r0.end()), *std::max_element(r0.begin(), r0.end()));
  expect_all_kernels_equal(c, 150, "random packing with grains", 20);
}

// Unbreakable bonds (every r_cut infinite) skip the adding pass's dead and break tests; bonds
// strong enough never to break (r_cut finite, 1e300) take them: the same forces, the same bits,
// on 1 and 2 threads.
TEST(BondKernels, UnbreakableBondsSkipTheBreakTestsWithTheSameBits) {
  Config c = test::periodic_lattice(40, 30);
  c.viscosity = 0.01;
  c.dt = 0.2;
  c.initial_velocity_rms = 0.05;
  const BondKernel k = bond_kernel();
  for (const int threads : {1, 2}) {
    c.bond_eps_c = unbreakable;
    const test::Outcome skipped = run_with(k, c, 200, threads);
    c.bond_eps_c = 1e300;
    const test::Outcome tested = run_with(k, c, 200, threads);
    ASSERT_EQ(skipped.state.size(), tested.state.size());
    EXPECT_EQ(0, std::memcmp(skipped.state.data(), tested.state.data(), skipped.state.size())) << threads << " threads";
    EXPECT_EQ(0, std::memcmp(skipped.energies.data(), tested.energies.data(), skipped.energies.size() * sizeof(double)));
    EXPECT_EQ(0, tested.broken);
  }
}

TEST(BondKernels, TheEnvironmentsChoiceIsNamedAndUnknownKernelsAreRefused) {
  EXPECT_STREQ("avx2", bond_kernel_name(BondKernel::avx2));
  EXPECT_TRUE(bond_kernel_supported(BondKernel::scalar));
  const BondKernel before = bond_kernel();
  set_bond_kernel(BondKernel::scalar);
  EXPECT_EQ(BondKernel::scalar, bond_kernel());
  set_bond_kernel(before);
  if (!bond_kernel_supported(BondKernel::avx512)) {
    EXPECT_THROW(set_bond_kernel(BondKernel::avx512), std::invalid_argument);
  }
}

}  // namespace
}  // namespace lsm
