// Friction against a flat rigid wall: analytic motions of MODEL.md section 8.
#include <gtest/gtest.h>

#include <cstdio>

#include "support.hpp"

namespace lsm {
namespace {

// One particle resting on the wall y = 0 under gravity, at the overlap where the wall carries
// its weight exactly (N = m g), given a speed v0 along the wall.
Config particle_on_wall(double v0, double mu_s, double mu_d, double g) {
  Config c;
  const double k_wall = 1.0, r = 0.5;
  c.particles = {ParticleSpec{0, r - g / k_wall, v0, 0, r, 1.0, 0}};
  c.walls = {WallSpec{"floor", {0, 0}, {0, 1}, {0, 0}, k_wall, mu_s, mu_d}};
  c.gravity = {0, -g};
  c.mu_s = mu_s;
  c.mu_d = mu_d;
  c.dt = 0.2;
  return c;
}

TEST(FrictionWall, SlidingParticleStopsWhereDerivedMakesItsKineticEnergyIntoHeatThenHolds) {
  // Dynamic friction mu N = mu m g decelerates it uniformly: a = mu g. With v0 a whole number of
  // steps' worth of deceleration it stops at the end of a step, at t = v0/a, after v0^2/(2a):
  // velocity Verlet integrates a constant force exactly. The heat is all of 1/2 m v0^2.
  const double g = 0.01, mu = 0.5, a = mu * g, dt = 0.2, v0 = 100 * a * dt;
  Simulation sim = make_simulation(particle_on_wall(v0, mu, mu, g));
  const double x0 = sim.model().particles.x[0];
  double t_stop = -1;
  for (int n = 0; n < 400; ++n) {
    sim.step();
    if (t_stop < 0 && sim.model().particles.vx[0] <= 1e-15) t_stop = sim.time();
  }
  const double distance = sim.model().particles.x[0] - x0;
  std::printf("[ figures ] stop at t = %.6f (derived %.6f), distance %.12f (derived %.12f), heat "
              "%.15e vs 1/2 m v0^2 = %.15e\n",
              t_stop, v0 / a, distance, v0 * v0 / (2 * a), sim.accounts().heat, 0.5 * v0 * v0);
  EXPECT_NEAR(t_stop, v0 / a, 1e-9);
  EXPECT_NEAR(distance, v0 * v0 / (2 * a), 1e-12);
  EXPECT_NEAR(sim.accounts().heat, 0.5 * v0 * v0, 1e-12 * 0.5 * v0 * v0);
  // Held from then on: not a single bit of creep along the wall.
  const double x_held = sim.model().particles.x[0];
  for (int n = 0; n < 10000; ++n) sim.step();
  EXPECT_EQ(sim.model().particles.x[0], x_held);
  EXPECT_EQ(sim.model().particles.vx[0], 0.0);
}

TEST(FrictionWall, StopInsideAKickSplitsItAndBooksExactHeat) {
  // v0 not a multiple of the per-kick velocity change: the stop falls inside a kick.
  const double g = 0.01, mu = 0.3;
  const double v0 = 0.0123456;
  Simulation sim = make_simulation(particle_on_wall(v0, 0.4, mu, g));
  for (int n = 0; n < 200; ++n) sim.step();
  EXPECT_GT(sim.friction_totals().counts[static_cast<int>(ContactState::stop)], 0);
  EXPECT_NEAR(sim.accounts().heat, 0.5 * v0 * v0, 1e-12 * 0.5 * v0 * v0);
  EXPECT_EQ(sim.model().particles.vx[0], 0.0);
}

}  // namespace
}  // namespace lsm
