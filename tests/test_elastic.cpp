// Elastic constants and waves of the regular triangular lattice against MODEL.md section 8.
#include <gtest/gtest.h>

#include <cstdio>

#include "lsm/stepper/forces.hpp"
#include "support.hpp"

namespace lsm {
namespace {

// A homogeneous strain of a periodic Bravais lattice leaves every particle in equilibrium, so the
// virial stress of the affinely strained cell is the elastic response: sigma = C eps.
std::array<double, 3> stress_at_strain(double exx, double eyy) {
  Config c = test::periodic_lattice(16, 16);
  c.cell_strain = {exx, eyy, 0};
  Simulation sim = make_simulation(c);
  return sim.virial_stress();
}

TEST(Elastic, YoungsModulusAndPoissonRatioFromAHomogeneousStrain) {
  const double e = 1e-5;
  const auto s = stress_at_strain(e, 0.0);  // uniaxial strain: sigma_xx = C11 e, sigma_yy = C12 e
  const double c11 = s[0] / e, c12 = s[1] / e;
  // 2D isotropic: E = (C11^2 - C12^2)/C11, nu = C12/C11.
  const double E = (c11 * c11 - c12 * c12) / c11, nu = c12 / c11;
  std::printf("[ figures ] E = %.6f (expected %.6f), nu = %.6f (expected 1/3)\n", E,
              test::lattice_E, nu);
  EXPECT_NEAR(E, test::lattice_E, 0.01 * test::lattice_E);
  EXPECT_NEAR(nu, test::lattice_nu, 0.01 * test::lattice_nu);
  // Lame constants lambda = mu = sqrt(3)/4 k.
  EXPECT_NEAR(c12, std::sqrt(3.0) / 4.0, 1e-3);
  EXPECT_NEAR(s[2], 0.0, 1e-12);
}

TEST(Elastic, UniaxialStressAcrossBondsGivesNoLateralStress) {
  // Along y (across a bond direction) with the lateral strain -nu eps: sigma_xx vanishes.
  const double e = 1e-5;
  const auto s = stress_at_strain(-e / 3.0, e);
  EXPECT_NEAR(s[0] / (test::lattice_E * e), 0.0, 0.01);
  EXPECT_NEAR(s[1] / e, test::lattice_E, 0.01 * test::lattice_E);
}

// Centroid along x of the kinetic energy of particles right of x0.
double right_pulse_centroid(const Simulation& sim, double x0) {
  const auto& p = sim.model().particles;
  const double lo = sim.model().box.lo[0], L = sim.model().box.length[0];
  double w = 0, wx = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double x = lo + std::fmod(p.x[k] - lo + 10 * L, L);
    if (x < x0) continue;
    const double e = p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k];
    w += e;
    wx += e * x;
  }
  return wx / w;
}

// A plane pulse of velocity (along x for P, along y for S) released at x0 splits into two pulses
// that travel at the wave speed; the right-going one's centroid is timed between two instants.
double plane_wave_speed(bool longitudinal) {
  Config c = test::periodic_lattice(600, 4);
  c.dt = 0.1;
  Simulation sim = make_simulation(c);
  auto& p = sim.model().particles;
  const double x0 = 300.0, width = 6.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double g = 0.01 * std::exp(-0.5 * std::pow((p.x[k] - x0) / width, 2));
    (longitudinal ? p.vx[k] : p.vy[k]) = g;
  }
  const double t1 = 40, t2 = 200;
  while (sim.time() < t1 - 1e-9) sim.step();
  const double c1 = right_pulse_centroid(sim, x0);
  while (sim.time() < t2 - 1e-9) sim.step();
  const double c2 = right_pulse_centroid(sim, x0);
  return (c2 - c1) / (t2 - t1);
}

TEST(Waves, PWaveSpeedMatchesTheory) {
  const double v = plane_wave_speed(true);
  std::printf("[ figures ] P-wave speed %.5f, theory %.5f, ratio %.5f\n", v, test::wave_p,
              v / test::wave_p);
  EXPECT_NEAR(v / test::wave_p, 1.0, 0.02);
}

TEST(Waves, SWaveSpeedMatchesTheory) {
  const double v = plane_wave_speed(false);
  std::printf("[ figures ] S-wave speed %.5f, theory %.5f, ratio %.5f\n", v, test::wave_s,
              v / test::wave_s);
  EXPECT_NEAR(v / test::wave_s, 1.0, 0.02);
}

}  // namespace
}  // namespace lsm
