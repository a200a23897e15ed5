// Bonds that break for ever at r_cut = r0 (1 + eps_c), their energy booked as fracture energy.
#include <gtest/gtest.h>

#include <cstdio>

#include "lsm/stepper/forces.hpp"
#include "support.hpp"

namespace lsm {
namespace {

TEST(Fracture, PulledPairBreaksJustPastTheCutAndNeverHeals) {
  const double V = 0.01, eps_c = 0.05, dt = 0.2;
  Config c;
  c.particles = {ParticleSpec{0, 0, 0, 0, 0.5, 1, 0}, ParticleSpec{1, 0, 0, 0, 0.5, 1, 0}};
  c.bonds = {BondSpec{0, 1, {}, eps_c}};
  c.dt = dt;
  c.plates = {PlateSpec{"anchor", {-0.1, -0.1, 0.1, 0.1}, {0, 0}, 0},
                  PlateSpec{"puller", {0.9, -0.1, 1.1, 0.1}, {V, 0}, 0}};
  Simulation sim = make_simulation(c);
  const double r_cut = 1.0 + eps_c;
  double separation_at_break = -1;
  for (int n = 0; n < 10000 && separation_at_break < 0; ++n) {
    sim.step(true);
    const auto& p = sim.model().particles;
    const double r = p.x[1] - p.x[0];
    if (sim.broken_bonds() == 1) separation_at_break = r;
    else ASSERT_LE(r, r_cut) << "bond still intact beyond r_cut";
  }
  std::printf("[ figures ] break at separation %.9f, r_cut %.9f, r_cut + V dt %.9f\n",
              separation_at_break, r_cut, r_cut + V * dt);
  EXPECT_GT(separation_at_break, r_cut);
  EXPECT_LE(separation_at_break, r_cut + V * dt + 1e-12);
  const double stretch = separation_at_break - 1.0;
  // Stored energy at the break, less the work the bond would have done in the following half
  // kick (k stretch V dt/2): what the discrete motion actually put into the bond.
  EXPECT_NEAR(sim.accounts().fracture, 0.5 * stretch * stretch - 0.5 * dt * stretch * V, 1e-12);
  EXPECT_EQ(sim.model().bonds.size(), 0u);

  // Never heals: brought back inside r_cut, the pair feels no pull at all.
  Model& m = sim.model();
  m.particles.x[1] = m.particles.x[0] + 1.0 + 0.5 * eps_c;
  compute_forces(m, sim.neighbours(), sim.time(), true);
  EXPECT_EQ(m.particles.fx[0], 0.0);
  EXPECT_EQ(m.particles.fx[1], 0.0);
  EXPECT_EQ(sim.broken_bonds(), 1);
  // Pushed closer than r0 it is repelled like any unbonded pair.
  m.particles.x[1] = m.particles.x[0] + 0.9;
  compute_forces(m, sim.neighbours(), sim.time(), true);
  EXPECT_NEAR(m.particles.fx[0], -0.1, 1e-12);
}

struct BreakPoint { double strain, stress; };

// Periodic lattice in uniaxial stress, stretched slowly along `axis` with the lateral strain
// -nu eps; returns strain and stress on the last step before the first bond breaks.
BreakPoint first_break(int axis, double eps_c) {
  Config c = test::periodic_lattice(16, 16);
  c.bond_eps_c = eps_c;
  const double rate = 1e-5;
  c.cell_strain_rate = {axis == 0 ? rate : -rate / 3.0, axis == 1 ? rate : -rate / 3.0, 0};
  Simulation sim = make_simulation(c);
  BreakPoint last{0, 0};
  while (sim.broken_bonds() == 0) {
    last = {rate * sim.time(), sim.virial_stress()[axis]};
    sim.step();
    if (sim.time() * rate > 3 * eps_c) break;
  }
  return last;
}

// Derivation. Small strain of the lattice (exx along x, eyy along y): a bond at angle theta is
// strained by exx cos^2(theta) + eyy sin^2(theta). Uniaxial stress along x has eyy = -exx/3
// (nu = 1/3). Bonds lie at 0, 60 and 120 degrees (the lattice has angle 0).
// - Load along x, a bond direction: the 0-degree bonds carry the whole strain exx and break first,
//   at exx = eps_c; stress E eps_c with E = 2k/sqrt(3).
// - Load along y, across the bonds: the 60/120-degree bonds carry eyy (3/4) + exx (1/4)
//   = eyy (3/4 - 1/12) = (2/3) eyy and break first, at eyy = 1.5 eps_c; stress 1.5 E eps_c.
TEST(Fracture, UniaxialStressBreaksAtTheDerivedStrainAndStress) {
  const double eps_c = 0.02;
  for (int axis = 0; axis < 2; ++axis) {
    const BreakPoint b = first_break(axis, eps_c);
    const double strain = axis == 0 ? eps_c : 1.5 * eps_c;
    const double stress = test::lattice_E * strain;
    std::printf("[ figures ] load along %s: first break at strain %.5f (derived %.5f), stress "
                "%.5f (derived %.5f)\n",
                axis == 0 ? "a bond (x)" : "across bonds (y)", b.strain, strain, b.stress, stress);
    EXPECT_NEAR(b.strain / strain, 1.0, 0.02);
    EXPECT_NEAR(b.stress / stress, 1.0, 0.02);
  }
}

TEST(Fracture, StretchedLatticeBooksBrokenBondEnergyAndKeepsBalance) {
  Config c = test::periodic_lattice(16, 16);
  c.bond_eps_c = 0.02;
  c.cell_strain_rate = {2e-5, 0, 0};
  c.viscosity = 0.02;
  Simulation sim = make_simulation(c);
  EnergyBalance bal;
  bal.update(sim.energy());
  for (int n = 1; n <= 8000; ++n) {
    sim.step(n % 20 == 0);
    if (n % 20 == 0) bal.update(sim.energy());
  }
  const EnergySample s = sim.energy();
  std::printf("[ figures ] stretched lattice: %ld bonds broke, fracture %.4e, work %.4e, balance "
              "error max %.3e\n",
              static_cast<long>(sim.broken_bonds()), s.accounts.fracture, s.accounts.work,
              bal.max_corrected());
  EXPECT_GT(sim.broken_bonds(), 0);
  EXPECT_GT(s.accounts.fracture, 0);
  EXPECT_LT(bal.max_corrected(), 1e-3);
}

}  // namespace
}  // namespace lsm
