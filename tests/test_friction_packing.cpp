// Friction in many-contact systems: Coulomb complementarity in a dense packing, and the energy
// budget of a rough fault sheared with breaking and friction on.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <numbers>
#include <random>

#include "lsm/model/build.hpp"
#include "lsm/physics/interactions.hpp"
#include "support.hpp"

namespace lsm {
namespace {

constexpr double h_kick_packing = 0.1;  // the half step of the solves made by hand

// The dense packing (test::dense_packing) at a tight tolerance.
Config dense_packing() {
  Config c = test::dense_packing();
  c.friction_tolerance = 1e-11;
  return c;
}

TEST(FrictionPacking, DensePackingSatisfiesCoulombComplementarityAfterEverySolve) {
  Config c = dense_packing();
  Simulation sim = make_simulation(c);
  const double tol = c.friction_tolerance;
  double worst_stuck = 0, worst_bound = 0, worst_dynamic = 0;
  std::size_t most_contacts = 0;
  std::int64_t checked = 0;
  for (int n = 0; n < 1000; ++n) {
    const std::int64_t unconverged_before = sim.friction_totals().unconverged;
    sim.step();
    // A solve that did not converge would be counted and reported, not checked (none may: below).
    if (sim.friction_totals().unconverged != unconverged_before) continue;
    ++checked;
    // After the step's last solve, from the particles' own end velocities and positions.
    const FrictionContacts& fc = sim.contacts();
    const auto& p = sim.model().particles;
    most_contacts = std::max(most_contacts, fc.size());
    for (std::size_t k = 0; k < fc.size(); ++k) {
      const Index i = fc.i[k], j = fc.j[k];
      const double u = (p.vx[j] - p.vx[i]) * fc.tx[k] + (p.vy[j] - p.vy[i]) * fc.ty[k];
      const double f = fc.force[k], n_force = fc.normal[k];
      const ContactState s = fc.state[k];
      if (s == ContactState::stick || s == ContactState::stop) {
        // Held: no slip at the end, and a force inside the static cone.
        worst_stuck = std::max(worst_stuck, std::abs(u));
        ASSERT_LE(std::abs(f), fc.mu_s(k) * n_force * (1 + 1e-12));
      } else if (s == ContactState::slip || s == ContactState::start) {
        // Slipping: dynamic friction, opposing the slip, to the solve's tolerance in velocity
        // units (a force off by df moves the contact's own velocity by W_kk df).
        // W_kk from the particles (the kick's velocity change per unit force), not from the solve.
        const double h = 0.5 * sim.dt();
        const double w_kk = ViscousKick(h, p.damping[j], 1.0 / p.mass[j]).b +
                            ViscousKick(h, p.damping[i], 1.0 / p.mass[i]).b;
        const double off = std::abs(std::abs(f) - fc.mu_d(k) * n_force) * w_kk;
        ASSERT_LE(off, tol);
        worst_dynamic = std::max(worst_dynamic, off);
        worst_bound = std::max(worst_bound, std::max(0.0, u * (f > 0 ? 1 : -1)));
      }
    }
  }
  const double contacts_per_particle =
      2.0 * static_cast<double>(most_contacts) / static_cast<double>(sim.model().particles.size());
  std::printf("[ figures ] dense packing: %.2f contacts per particle, largest |u_end| of held "
              "contacts %.2e, largest slip along the friction force %.2e, largest W_kk |f - mu_d N| of "
              "slipping ones %.2e (tolerance %.0e); %ld solves, %ld not converged, mean sweeps %.1f\n",
              contacts_per_particle, worst_stuck, worst_bound, worst_dynamic, tol,
              static_cast<long>(sim.friction_totals().solves),
              static_cast<long>(sim.friction_totals().unconverged),
              static_cast<double>(sim.friction_totals().sweeps) / sim.friction_totals().solves);
  EXPECT_GT(contacts_per_particle, 4.0);  // contacts per particle / 2 > 2 degrees of freedom
  EXPECT_LE(worst_stuck, tol);
  EXPECT_LE(worst_bound, tol);
  // Every solve converges within friction.max_sweeps = 1000 (sweeps, and the active-set Newton
  // solve where the held clusters are nearly singular), so every step is checked.
  EXPECT_EQ(sim.friction_totals().unconverged, 0);
  EXPECT_EQ(checked, 1000);
}

// A nx x ny triangular lattice of touching particles of mobility `mob` (seed 2026): normal forces
// in [0.2, 1], random velocities of 2e-3, and a share `slipping` of its contacts slipping before
// the kick (half each way, with u_start of 1e-4 to 1e-3), the others held.
struct HeldNetwork {
  FrictionContacts c;
  std::vector<double> vx, vy, m;
};
HeldNetwork held_network(int nx, int ny, double mob, double mu_s, double mu_d, double slipping) {
  const auto np = static_cast<std::size_t>(nx * ny);
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  auto uni = [&](double a, double b) { return a + (b - a) * U01(rng); };
  HeldNetwork net;
  auto at = [&](int x, int y) { return static_cast<Index>(y * nx + x); };
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      // Right, up-right and up-left neighbours of a triangular lattice (odd rows shifted right).
      const int shift = y % 2;
      const std::pair<int, int> ends[3] = {{x + 1, y}, {x + shift, y + 1}, {x + shift - 1, y + 1}};
      for (int e = 0; e < 3; ++e) {
        const auto [ex, ey] = ends[e];
        if (ex < 0 || ex >= nx || ey >= ny) continue;
        const double angle = std::numbers::pi / 3 * e;  // bond direction 0, 60, 120 degrees
        const double r = U01(rng);
        const std::int8_t prior = r < 1 - slipping ? 0 : (r < 1 - slipping / 2 ? 1 : -1);
        net.c.add(at(x, y), at(ex, ey), -std::sin(angle), std::cos(angle), uni(0.2, 1.0), mu_s, mu_d, 0.0, prior,
                  prior * uni(1e-4, 1e-3), 0.0);
      }
    }
  net.vx.resize(np);
  net.vy.resize(np);
  net.m.assign(np, mob);
  for (std::size_t q = 0; q < np; ++q) {
    net.vx[q] = uni(-1, 1) * 2e-3;
    net.vy[q] = uni(-1, 1) * 2e-3;
  }
  return net;
}

// A held network larger than the old limit of the exact solve (8,192 contacts off their bounds):
// a 64 x 64 triangular lattice of touching particles, a third of its contacts slipping before the
// kick, kicked by small random velocities, so most contacts hold and a few start or stop. The
// sweeps alone crawl on such a network (its held set is nearly singular, as in a collapsing
// granular column of 9,600 particles, whose solves failed so by the hundred); with the scenario's
// defaults the solve must converge and every contact satisfy Coulomb's law at the end.
TEST(FrictionPacking, LargeHeldNetworkConvergesWithTheDefaults) {
  const double mob = 0.1, mu_s = 0.5, mu_d = 0.4;
  HeldNetwork net = held_network(64, 64, mob, mu_s, mu_d, 1.0 / 3);
  FrictionContacts& c = net.c;
  std::vector<double>&vx = net.vx, &vy = net.vy, &m = net.m;
  FrictionParams fp;  // the scenario's defaults (friction.tolerance, max_sweeps, polish_max)
  fp.tolerance = 1e-10;
  fp.max_sweeps = 1000;
  const FrictionStats st = friction_solve(c, vx.data(), vy.data(), m.data(), h_kick_packing, fp);
  std::size_t inside = 0;  // held strictly inside the static cone
  double worst_held = 0, worst_slip = 0;
  for (std::size_t k = 0; k < c.size(); ++k) {
    const Index i = c.i[k], j = c.j[k];
    const double u = (vx[j] - vx[i]) * c.tx[k] + (vy[j] - vy[i]) * c.ty[k];
    const double f = c.force[k], N = c.normal[k];
    const ContactState s = c.state[k];
    if (s == ContactState::stick || s == ContactState::stop) {
      worst_held = std::max(worst_held, std::abs(u));
      EXPECT_LE(std::abs(f), mu_s * N * (1 + 1e-12)) << k;
      inside += std::abs(f) < 0.999 * mu_s * N;
    } else if (s == ContactState::slip || s == ContactState::start) {
      worst_slip = std::max(worst_slip, std::abs(std::abs(f) - mu_d * N) * 2 * mob);
      EXPECT_LE(u * (f > 0 ? 1 : -1), fp.tolerance) << k;  // the force opposes the slip
    }
  }
  std::printf("[ figures ] held network: %zu contacts, %zu held inside the cone, %d sweeps, %d passes, "
              "residual %.2e, largest |u_end| held %.2e, largest W_kk |f - mu_d N| slipping %.2e\n",
              c.size(), inside, st.sweeps, st.passes, st.residual, worst_held, worst_slip);
  EXPECT_GT(inside, std::size_t{8192});  // above the old limit of the exact solve
  EXPECT_TRUE(st.converged);
  EXPECT_LE(worst_held, fp.tolerance);
  EXPECT_LE(worst_slip, fp.tolerance);
}

// A solve cut off before it converges reports how far it ended from the tolerance: its residual
// is the largest velocity change a sweep would still make at any contact, at the end velocities
// and forces it returns. Every contact held before the kick with mu_s = mu_d, so that local rule
// is u = 0 clamped to the cone: recomputed here from the returned state, it must be the solve's.
TEST(FrictionPacking, AnUnconvergedSolveReportsTheResidualItLeft) {
  const double mob = 0.1, mu = 0.5;
  HeldNetwork net = held_network(32, 32, mob, mu, mu, 0.0);
  FrictionParams fp;
  fp.tolerance = 1e-12;
  fp.max_sweeps = 3;  // far too few for this network, and no exact solve or line solves to finish it
  fp.polish_max = 0;
  fp.line_solves = false;
  const FrictionStats st = friction_solve(net.c, net.vx.data(), net.vy.data(), net.m.data(), h_kick_packing, fp);
  ASSERT_FALSE(st.converged);
  const FrictionContacts& c = net.c;
  double worst = 0;
  std::size_t at = 0;
  for (std::size_t k = 0; k < c.size(); ++k) {
    const Index i = c.i[k], j = c.j[k];
    const double u = (net.vx[j] - net.vx[i]) * c.tx[k] + (net.vy[j] - net.vy[i]) * c.ty[k];
    const double w = 2 * mob, bound = mu * c.normal[k], f = c.force[k];
    const double change = std::abs(std::clamp(f - u / w, -bound, bound) - f) * w;
    if (change > worst) {
      worst = change;
      at = k;
    }
  }
  std::printf("[ figures ] unconverged held network (%zu contacts, %d sweeps): residual %.6e, recomputed "
              "%.6e (contact %zu), tolerance %.0e\n",
              c.size(), st.sweeps, st.residual, worst, at, fp.tolerance);
  EXPECT_GT(worst, 100 * fp.tolerance);
  EXPECT_NEAR(st.residual, worst, 1e-12 * worst);
}

// The kick that starts a step solves on the contacts of the one that ended the last (same
// positions): it may start from that solve's forces with their velocity applied per particle
// (FrictionCarry) instead of contact by contact. Here the two kicks of a step boundary are
// replayed by hand on the dense packing's contacts: the carried start must give the solve of the
// full first pass (end velocities, states, heat), to the solve's tolerance, and not be taken
// when a particle's mobility changed.
TEST(FrictionPacking, CarriedWarmStartSolvesAsTheFullFirstPass) {
  Config c = dense_packing();
  Simulation sim = make_simulation(c);
  for (int n = 0; n < 3; ++n) sim.step();  // (still moving: held within a few tens of steps)
  const auto& p = sim.model().particles;
  const std::size_t np = p.size();
  const double h = 0.5 * sim.dt();
  FrictionParams fp;
  fp.tolerance = 1e-13;
  // Free end-of-kick velocities (forces and viscosity) from start velocities sx, sy.
  auto bodies = [&](FrictionContacts& fc, const std::vector<double>& sx, const std::vector<double>& sy) {
    fc.scratch_body.resize(np);
    for (std::size_t q = 0; q < np; ++q) {
      const ViscousKick vk(h, p.damping[q], 1.0 / p.mass[q]);
      fc.scratch_body[q] = {vk.a * sx[q] + vk.b * p.fx[q], vk.a * sy[q] + vk.b * p.fy[q], vk.b, 0.0};
    }
  };
  FrictionContacts ending = sim.contacts();  // the contacts of the step's last kick
  ASSERT_GT(ending.size(), 2 * np);
  bodies(ending, p.vx, p.vy);
  const FrictionStats b = friction_solve_bodies(ending, h, fp, p.vx.data(), p.vy.data(), np, {true, false});
  ASSERT_TRUE(b.converged);
  EXPECT_FALSE(b.carried);
  std::vector<double> ex(np), ey(np);
  for (std::size_t q = 0; q < np; ++q) {
    ex[q] = ending.scratch_body[q].vx;
    ey[q] = ending.scratch_body[q].vy;
  }
  // The next kick, from the end velocities, carried and in full.
  FrictionContacts carried = ending, full = ending;
  full.drop_lines();  // (no carry: the full first pass)
  bodies(carried, ex, ey);
  bodies(full, ex, ey);
  const FrictionStats a = friction_solve_bodies(carried, h, fp, ex.data(), ey.data(), np, {false, true});
  const FrictionStats f = friction_solve_bodies(full, h, fp, ex.data(), ey.data(), np, {false, true});
  ASSERT_TRUE(a.converged && f.converged);
  EXPECT_TRUE(a.carried);
  EXPECT_FALSE(f.carried);
  double worst = 0, scale = 0, heat_a = 0, heat_f = 0;
  for (std::size_t q = 0; q < np; ++q) {
    worst = std::max({worst, std::abs(carried.scratch_body[q].vx - full.scratch_body[q].vx),
                      std::abs(carried.scratch_body[q].vy - full.scratch_body[q].vy)});
    scale = std::max({scale, std::abs(full.scratch_body[q].vx), std::abs(full.scratch_body[q].vy)});
  }
  for (std::size_t k = 0; k < full.size(); ++k) {
    heat_a += carried.heat[k];
    heat_f += full.heat[k];
  }
  std::printf("[ figures ] carried warm start: largest end-velocity difference %.2e (speeds up to %.2e), "
              "%d and %d sweeps, heat %.6e and %.6e\n", worst, scale, a.sweeps, f.sweeps, heat_a, heat_f);
  EXPECT_GT(scale, 1e-4);
  EXPECT_LE(worst, 20 * fp.tolerance);
  for (int s = 0; s < contact_state_count; ++s) EXPECT_EQ(a.counts[s], f.counts[s]) << contact_state_names[s];
  EXPECT_NEAR(heat_a, heat_f, 1e-9 * heat_f);
  EXPECT_GT(heat_f, 0.0);
  // A particle whose mobility changed (another step, viscosity) leaves the carry unused.
  FrictionContacts changed = ending;
  bodies(changed, ex, ey);
  changed.scratch_body[np / 2].mob *= 1.5;
  EXPECT_FALSE(friction_solve_bodies(changed, h, fp, ex.data(), ey.data(), np, {false, true}).carried);

  // Start velocities that are not the last end velocities (edited between the kicks): u_start is
  // gathered from them, and the solve is still the full pass's.
  std::vector<double> sx = ex, sy = ey;
  for (std::size_t q = 0; q < np; q += 7) sx[q] += 1e-7;
  FrictionContacts edited = ending, edited_full = ending;
  edited_full.drop_lines();
  bodies(edited, sx, sy);
  bodies(edited_full, sx, sy);
  EXPECT_TRUE(friction_solve_bodies(edited, h, fp, sx.data(), sy.data(), np, {false, true}).carried);
  friction_solve_bodies(edited_full, h, fp, sx.data(), sy.data(), np, {false, true});
  double worst_edited = 0;
  for (std::size_t q = 0; q < np; ++q)
    worst_edited = std::max({worst_edited, std::abs(edited.scratch_body[q].vx - edited_full.scratch_body[q].vx),
                             std::abs(edited.scratch_body[q].vy - edited_full.scratch_body[q].vy)});
  EXPECT_LE(worst_edited, 20 * fp.tolerance);
  std::size_t other_state = 0;
  for (std::size_t k = 0; k < full.size(); ++k) other_state += edited.state[k] != edited_full.state[k];
  EXPECT_EQ(other_state, 0u);

  // A contact that gave way in the last solve but ended held keeps no lowered bound: its hold is
  // mu_d N after the release (as the classification leaves it, marked), and goes back to mu_s N.
  // Here every held contact whose force is above mu_d N is made so: held only by static friction,
  // each would slip if its bound stayed lowered.
  FrictionContacts gave = ending;
  int lowered = 0;
  for (std::size_t k = 0; k < gave.size(); ++k)
    if (gave.state[k] == ContactState::stick && std::abs(gave.force[k]) > gave.mu_d(k) * gave.normal[k]) {
      gave.scratch_hot[k].hold = gave.mu_d(k) * gave.normal[k];
      gave.scratch_mark[k] = 1;
      ++lowered;
    }
  EXPECT_GT(lowered, 10);
  bodies(gave, ex, ey);
  EXPECT_TRUE(friction_solve_bodies(gave, h, fp, ex.data(), ey.data(), np, {false, true}).carried);
  for (int s = 0; s < contact_state_count; ++s) {
    std::int64_t n_gave = 0, n_full = 0;
    for (std::size_t k = 0; k < full.size(); ++k) {
      n_gave += static_cast<int>(gave.state[k]) == s;
      n_full += static_cast<int>(full.state[k]) == s;
    }
    EXPECT_EQ(n_gave, n_full) << contact_state_names[s];
  }
}

// Two bonded blocks whose shared interface is a rough line: lattice bonds that cross it are cut.
// Sheared between frictional walls squeezed onto it, the bottom wall moving along x.
TEST(FrictionPacking, RoughFaultShearedWithBreakingAndFrictionKeepsTheBudget) {
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = 12;
  c.lattice->ny = 8;
  c.lattice->origin = {0.0, 0.5};
  c.boundary_x = Boundary::periodic;
  c.box = std::array<double, 4>{-0.25, -1.0, 11.75, 9.0};
  c.bond_eps_c = 0.02;
  c.mu_s = c.mu_d = 0.6;
  c.viscosity = 0.02;
  c.dt = 0.1;
  const double top = 0.5 + 7 * std::sqrt(3.0) / 2.0;
  const double squeeze = 0.05;  // walls closer than the free height: the normal load
  // Walls that grip (mu 10), so the shear goes through the fault, not along the walls.
  c.walls = {WallSpec{"bottom", {0, squeeze}, {0, 1}, {0.002, 0}, 1.0, 10.0, 10.0},
             WallSpec{"top", {0, top + 0.5 - squeeze}, {0, -1}, {0, 0}, 1.0, 10.0, 10.0}};
  c.overlap_tolerance = 0.2;
  Model m = build_model(c);
  // The fault: y = 3.5 + 0.6 sin(2 pi x / 6) + 0.3 sin(2 pi x / 3), periodic in 12.
  auto fault = [](double x) {
    return 3.5 + 0.6 * std::sin(2 * M_PI * x / 6.0) + 0.3 * std::sin(2 * M_PI * x / 3.0);
  };
  const auto& p = m.particles;
  std::size_t cut = 0;
  for (std::size_t b = m.bonds.size(); b-- > 0;) {
    const Index i = m.bonds.i[b], j = m.bonds.j[b];
    const double xm = 0.5 * (p.x[i] + p.x[j] + m.bonds.image_x[b] * m.box.length[0]);
    const bool below_i = p.y[i] < fault(xm), below_j = p.y[j] < fault(xm);
    if (below_i != below_j) { m.bonds.remove(b); ++cut; }
  }
  ASSERT_GT(cut, 10u);
  Simulation sim(std::move(m), step_params(c));
  EnergyBalance bal;
  bal.update(sim.energy());
  const int steps = std::getenv("LSM_ROUGH_STEPS") ? std::atoi(std::getenv("LSM_ROUGH_STEPS")) : 1'000'000, every = 1000;
  for (int n = 1; n <= steps; ++n) {
    sim.step(n % every == 0);
    if (n % every == 0) bal.update(sim.energy());
  }
  const EnergySample s = sim.energy();
  std::printf("[ figures ] rough fault, %d steps: balance error max %.3e (final %.3e), heat "
              "%.4e, work %.4e, fracture %.4e, %ld bonds broke, %ld friction solves not converged\n",
              steps, bal.max_corrected(), bal.last().corrected, s.accounts.heat, s.accounts.work,
              s.accounts.fracture, static_cast<long>(sim.broken_bonds()),
              static_cast<long>(sim.friction_totals().unconverged));
  EXPECT_GT(s.accounts.heat, 0.0);
  EXPECT_GT(sim.broken_bonds(), 0);      // asperities broke
  EXPECT_GT(s.accounts.fracture, 0.0);
  EXPECT_LT(bal.max_corrected(), 1e-3);  // the seed's 1%, and our aim of 0.1%
}

}  // namespace
}  // namespace lsm
