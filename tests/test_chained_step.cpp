// Chained steps (Simulation::step's next_follows): a plain bonded solid's second kick, next first
// kick and drift done block by block inside the force pass end in the same bits as the separate
// passes, on any thread count, and a model the chained pass cannot take steps as before.
#include <gtest/gtest.h>

#include <cstring>

#include "lsm/core/threads.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/stepper/simulation.hpp"
#include "support.hpp"

namespace lsm {
namespace {

void expect_same(const test::Outcome& a, const test::Outcome& b, const char* what) {
  ASSERT_EQ(a.state.size(), b.state.size());
  EXPECT_EQ(0, std::memcmp(a.state.data(), b.state.data(), a.state.size())) << what << ": end state differs";
  ASSERT_EQ(a.energies.size(), b.energies.size());
  EXPECT_EQ(0, std::memcmp(a.energies.data(), b.energies.data(), a.energies.size() * sizeof(double)))
      << what << ": energy samples differ";
}

// 510 x 256 particles, free along x (rows' end particles have fewer bonds, so the blocks of
// particles and of bonds do not line up): 64 sum blocks, the last one partial; on 2 threads 16
// chunks of bonds, each finishing the blocks only it touches, the rest after the loop.
Config moving_lattice(double viscosity) {
  Config c = test::periodic_lattice(510, 256);
  c.boundary_x = Boundary::free;
  c.viscosity = viscosity;
  c.initial_velocity_rms = 0.02;
  return c;
}

constexpr int steps = 40;
constexpr int chained_steps = 36;  // all but the sampled ones (every 10th) and the last

TEST(ChainedSteps, DampedLatticeEndsInTheSameBitsOn1To3Threads) {
  const Config c = moving_lattice(0.05);
  const test::Outcome apart = test::run_on(c, 1, steps);
  EXPECT_EQ(apart.chained, 0);
  for (int threads = 1; threads <= 3; ++threads) {
    const test::Outcome chained = test::run_on(c, threads, steps, true);
    EXPECT_EQ(chained.chained, chained_steps) << threads << " threads";
    expect_same(apart, chained, threads == 1 ? "1 thread" : threads == 2 ? "2 threads" : "3 threads");
  }
}

TEST(ChainedSteps, UndampedLatticeEndsInTheSameBits) {
  const Config c = moving_lattice(0.0);
  const test::Outcome apart = test::run_on(c, 1, steps);
  const test::Outcome chained = test::run_on(c, 2, steps, true);
  EXPECT_EQ(chained.chained, chained_steps);
  expect_same(apart, chained, "undamped");
}

// Masses and viscosities that differ between particles: the kicks read them per particle.
TEST(ChainedSteps, LatticeOfMixedMassesAndViscositiesEndsInTheSameBits) {
  const Config c = moving_lattice(0.05);
  auto run = [&](bool chain, int threads) {
    set_threads(threads);
    Simulation sim = make_simulation(c);
    ParticleStore& p = sim.model().particles;
    for (std::size_t k = 0; k < p.size(); k += 7) {
      p.mass[k] *= 1.5;
      p.damping[k] *= 2.0;
    }
    int chained = 0;
    test::Outcome r;
    r.energies = test::step_sampling_energies(sim, steps, chain, &chained);
    set_threads(1);
    r.state = test::state_bytes(sim);
    r.chained = chained;
    return r;
  };
  const test::Outcome apart = run(false, 1), chained = run(true, 2);
  EXPECT_EQ(chained.chained, chained_steps);
  expect_same(apart, chained, "mixed masses");
}

// Bonds that can break (their pairs join the force pass): every step runs its passes apart.
TEST(ChainedSteps, BreakingLatticeIsNotChainedAndStepsAsBefore) {
  const Config c = test::stretched_breaking_lattice(64, 40);
  const test::Outcome apart = test::run_on(c, 1, steps);
  const test::Outcome asked = test::run_on(c, 2, steps, true);
  EXPECT_EQ(asked.chained, 0);
  EXPECT_GT(asked.broken, 0);
  expect_same(apart, asked, "breaking");
}

}  // namespace
}  // namespace lsm
