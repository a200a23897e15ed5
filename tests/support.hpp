#pragma once
// Small builders shared by the physics tests: scenarios made in code, not from TOML.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include "lsm/core/threads.hpp"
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

// A periodic lattice stretched at once by 0.6% along x with Weibull bond strengths (eps_c 0.01,
// shape 4), light viscosity and a random start: the weakest bonds break at once, cracks grow.
inline Config stretched_breaking_lattice(int nx, int ny) {
  Config c = periodic_lattice(nx, ny);
  c.viscosity = 0.01;
  c.initial_velocity_rms = 0.01;
  c.bond_eps_c = 0.01;
  c.bond_weibull_shape = 4.0;
  c.cell_strain = {0.006, 0.0, 0.0};
  return c;
}

// A compressed, unbonded, periodic lattice with random motion and friction: three contacts per
// particle against two degrees of freedom, so the Delassus operator is singular.
inline Config dense_packing(int nx = 16, int ny = 16) {
  Config c = periodic_lattice(nx, ny);
  c.lattice_bonds = false;
  c.cell_strain = {-0.01, -0.01, 0};
  c.initial_velocity_rms = 0.005;
  c.mu_s = 0.5;
  c.mu_d = 0.4;
  c.dt = 0.1;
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
// chain: the steps between samples are told the next one follows (Simulation::step); `chained`,
// if given, counts the steps that then ended mid-step.
inline std::vector<double> step_sampling_energies(Simulation& sim, int steps, bool chain = false,
                                                  int* chained = nullptr) {
  std::vector<double> energies;
  for (int n = 1; n <= steps; ++n) {
    sim.step(n % 10 == 0, chain && n % 10 != 0 && n < steps);
    if (chained) *chained += sim.mid_step();
    if (n % 10 == 0) {
      const EnergySample e = sim.energy();
      energies.insert(energies.end(), {e.kinetic, e.elastic, e.correction});
    }
  }
  return energies;
}

// A run's end state and figures, for the bit-identity tests (threads, bond kernels).
struct Outcome {
  std::string state;
  std::vector<double> energies;  // K, U, correction every 10 steps
  std::int64_t broken = 0, rebuilds = 0, contact_kicks = 0, pair_orders = 0;
  std::size_t last_contacts = 0;  // in the last kick
  int chained = 0;                // steps that ended mid-step (Simulation::mid_step)
};

// Runs the scenario `steps` steps on `threads` threads (then back to one); chain: see
// step_sampling_energies.
inline Outcome run_on(const Config& c, int threads, int steps, bool chain = false) {
  set_threads(threads);
  Simulation sim = make_simulation(c);
  Outcome r;
  r.energies = step_sampling_energies(sim, steps, chain, &r.chained);
  set_threads(1);
  r.state = state_bytes(sim);
  r.broken = sim.broken_bonds();
  r.rebuilds = sim.neighbours().builds();
  r.pair_orders = sim.neighbours().pair_orders();
  for (const auto c : sim.friction_totals().counts) r.contact_kicks += c;
  r.last_contacts = sim.contacts().size();
  return r;
}

}  // namespace lsm::test
