// The energy budget of MODEL.md section 4 on an elastic lattice: conserved without damping,
// the viscous account equal to the energy removed with damping.
#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "support.hpp"

namespace lsm {
namespace {

// Least-squares slope of y(x).
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  double mx = 0, my = 0;
  for (std::size_t k = 0; k < x.size(); ++k) { mx += x[k]; my += y[k]; }
  mx /= x.size(); my /= y.size();
  double sxy = 0, sxx = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    sxy += (x[k] - mx) * (y[k] - my);
    sxx += (x[k] - mx) * (x[k] - mx);
  }
  return sxy / sxx;
}

TEST(EnergyBudget, UndampedLatticeConservesWithoutDriftOverAMillionSteps) {
  Config c = test::periodic_lattice(16, 16);
  c.dt = 0.2;                        // 0.2 sqrt(m/k), a quarter of the stability limit
  c.initial_velocity_rms = 0.01;     // r0 sqrt(k/m): strains below 1%, the regime of rock
  c.seed = 7;
  Simulation sim = make_simulation(c);
  EnergyBalance bal;
  const EnergySample s0 = sim.energy();
  bal.update(s0);
  const double e0 = s0.total();
  std::vector<double> t, err;
  const std::int64_t steps = 1'000'000, every = 100;
  double scale = s0.scale();
  for (std::int64_t n = 1; n <= steps; ++n) {
    sim.step(n % every == 0);
    if (n % every) continue;
    const EnergySample s = sim.energy();
    bal.update(s);
    scale = std::max(scale, s.scale());
    t.push_back(s.time);
    err.push_back((s.total() - e0) / scale);
  }
  const double drift = std::abs(slope(t, err)) * sim.time();
  std::printf("[ figures ] 10^6 steps, 256 particles: corrected balance error max %.3e, plain K+U "
              "error max %.3e, drift over the run %.3e\n",
              bal.max_corrected(), bal.max_raw(), drift);
  EXPECT_LT(bal.max_corrected(), 1e-3);
  EXPECT_LT(drift, 1e-4);
  // The plain K + U oscillates visibly at this step: the correction is doing real work.
  EXPECT_GT(bal.max_raw(), 3.0 * bal.max_corrected());
  EXPECT_EQ(sim.broken_bonds(), 0);
}

TEST(EnergyBudget, ViscousAccountEqualsKineticEnergyRemoved) {
  Config c = test::periodic_lattice(16, 16);
  c.initial_velocity_rms = 0.02;
  c.viscosity = 0.05;
  Simulation sim = make_simulation(c);
  EnergyBalance bal;
  const EnergySample s0 = sim.energy();
  bal.update(s0);
  const double mechanical0 = s0.kinetic + s0.elastic;
  double previous = 0;
  for (int n = 1; n <= 20000; ++n) {
    sim.step(n % 50 == 0);
    const double d = sim.accounts().viscous;
    ASSERT_GE(d - previous, 0.0) << "viscous increment negative at step " << n;
    previous = d;
    if (n % 50 == 0) bal.update(sim.energy());
  }
  const EnergySample s = sim.energy();
  const double removed = mechanical0 - (s.kinetic + s.elastic);
  std::printf("[ figures ] damped: removed %.6e, viscous account %.6e, balance error max %.3e\n",
              removed, s.accounts.viscous, bal.max_corrected());
  EXPECT_GT(s.accounts.viscous, 0.99 * mechanical0);  // damping took nearly everything
  EXPECT_NEAR(s.accounts.viscous, removed, 1e-3 * mechanical0);
  EXPECT_LT(bal.max_corrected(), 1e-3);
}

TEST(EnergyBudget, BodyForceWorkBalancesFreeFall) {
  // A bonded pair falling freely: the work of gravity equals the kinetic energy gained.
  Config c;
  c.particles = {ParticleSpec{0, 0, 0, 0, 0.5, 1.0, 0}, ParticleSpec{1, 0, 0, 0, 0.5, 2.0, 0}};
  c.bonds = {BondSpec{0, 1, {}, {}}};
  c.gravity = {0.0, -0.01};
  Simulation sim = make_simulation(c);
  for (int n = 0; n < 1000; ++n) sim.step(true);
  const EnergySample s = sim.energy();
  const double v = 0.01 * sim.time();
  EXPECT_NEAR(s.kinetic, 0.5 * 3.0 * v * v, 1e-12 * s.kinetic);
  EXPECT_NEAR(s.accounts.work, s.kinetic + s.elastic, 1e-12 * s.kinetic);
}

}  // namespace
}  // namespace lsm
