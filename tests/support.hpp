#pragma once
// Small builders shared by the physics tests: scenarios made in code, not from TOML.
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"
#include "lsm/stepper/simulation.hpp"

namespace lsm::test {

inline Config periodic_lattice(int nx, int ny) {
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = nx;
  c.lattice->ny = ny;
  c.boundary_x = Boundary::periodic;
  c.boundary_y = Boundary::periodic;
  return c;
}

inline constexpr double lattice_E = 2.0 / std::numbers::sqrt3;     // 2k/sqrt(3)
inline constexpr double lattice_nu = 1.0 / 3.0;
inline const double wave_p = std::sqrt(9.0 / 8.0);                  // r0 sqrt(9k/8m)
inline const double wave_s = std::sqrt(3.0 / 8.0);                  // r0 sqrt(3k/8m)

// The raw bytes of a simulation's state (particles, bonds, pairs with their friction memory, the
// energy accounts), for tests that two runs end in the same bits.
inline std::string state_bytes(const Simulation& sim) {
  std::string s;
  auto add = [&](const auto& v) { s.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(v[0])); };
  const ParticleStore& p = sim.model().particles;
  add(p.x); add(p.y); add(p.vx); add(p.vy); add(p.fx); add(p.fy); add(p.heat); add(p.broken_bonds);
  add(sim.model().bonds.i); add(sim.model().bonds.j);
  const PairList& pl = sim.neighbours().pairs();
  add(pl.i); add(pl.j); add(pl.r0); add(pl.prior); add(pl.friction);
  const EnergyAccounts& a = sim.accounts();
  const double acc[] = {a.viscous, a.work, a.fracture, a.heat, a.bookkeeping};
  s.append(reinterpret_cast<const char*>(acc), sizeof acc);
  return s;
}

// Steps a simulation, sampling the kinetic and elastic energy and the correction every 10 steps.
inline std::vector<double> step_sampling_energies(Simulation& sim, int steps) {
  std::vector<double> energies;
  for (int n = 1; n <= steps; ++n) {
    sim.step(n % 10 == 0);
    if (n % 10 == 0) {
      const EnergySample e = sim.energy();
      energies.insert(energies.end(), {e.kinetic, e.elastic, e.correction});
    }
  }
  return energies;
}

}  // namespace lsm::test
