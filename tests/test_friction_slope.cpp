// A bonded block on a frictional slope (MODEL.md section 8): settled on a flat wall under gravity
// normal to it, tilted slowly with damping on, then left undamped. Below the static limit the
// contacts hold exactly; above it the block slides with a = g (sin theta - mu_d cos theta) and the
// heat is mu_d N times the slip.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "support.hpp"

namespace lsm {
namespace {

constexpr double g0 = 1e-3;      // gravity; the block's weight compresses the wall by ~4e-3 r0
constexpr double nu_settle = 0.5;
constexpr double dt = 0.2;

// An 8 x 4 triangular block of unbreakable unit bonds (32 particles, 3.6 r0 high, 8 r0 wide, so it
// cannot tip for tan(theta) < 2), its bottom row just touching the wall y = 0.
Config slope_block(double mu_s, double mu_d) {
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = 8;
  c.lattice->ny = 4;
  c.lattice->origin = {0.0, 0.5};
  c.walls = {WallSpec{"slope", {0, 0}, {0, 1}, {0, 0}, 1.0, mu_s, mu_d}};
  c.gravity = {0, -g0};
  c.mu_s = mu_s;
  c.mu_d = mu_d;
  c.viscosity = nu_settle;
  c.dt = dt;
  return c;
}

// Settles under gravity normal to the wall, turns gravity smoothly to theta from the wall normal
// (along +x) and lets it settle again, damping on throughout; then removes the damping.
void settle_tilt_release(Simulation& sim, double theta) {
  constexpr int settle = 3000, tilt = 4000, hold = 3000;
  for (int n = 0; n < settle; ++n) sim.step();
  for (int n = 1; n <= tilt; ++n) {
    const double s = static_cast<double>(n) / tilt;
    const double phi = theta * 0.5 * (1.0 - std::cos(std::numbers::pi * s));
    sim.model().gravity = {g0 * std::sin(phi), -g0 * std::cos(phi)};
    sim.step();
  }
  for (int n = 0; n < hold; ++n) sim.step();
  sim.set_viscosity(0.0);
}

std::vector<Index> wall_contacts(const Simulation& sim) {
  std::vector<Index> out;
  const FrictionContacts& c = sim.contacts();
  for (std::size_t k = 0; k < c.size(); ++k)
    if (c.i[k] == no_particle) out.push_back(c.j[k]);
  return out;
}

double total_mass(const Simulation& sim) {
  double m = 0;
  for (double q : sim.model().particles.mass) m += q;
  return m;
}

double centre_vx(const Simulation& sim) {
  const ParticleStore& p = sim.model().particles;
  double s = 0, m = 0;
  for (std::size_t k = 0; k < p.size(); ++k) { s += p.mass[k] * p.vx[k]; m += p.mass[k]; }
  return s / m;
}

double centre_x(const Simulation& sim) {
  const ParticleStore& p = sim.model().particles;
  double s = 0, m = 0;
  for (std::size_t k = 0; k < p.size(); ++k) { s += p.mass[k] * p.x[k]; m += p.mass[k]; }
  return s / m;
}

TEST(FrictionSlope, BelowTheStaticLimitTheContactsDoNotMoveAtAll) {
  const double mu_s = 0.6, mu_d = 0.5, theta = std::atan(0.5 * mu_s);
  Simulation sim = make_simulation(slope_block(mu_s, mu_d));
  settle_tilt_release(sim, theta);
  const std::vector<Index> touching = wall_contacts(sim);
  ASSERT_EQ(touching.size(), 8u);  // the whole bottom row
  const ParticleStore& p = sim.model().particles;
  std::vector<double> x0;
  for (Index i : touching) x0.push_back(p.x[i]);
  // How close the most loaded contact is to its static limit, and how still the block is.
  const FrictionContacts& c = sim.contacts();
  double load = 0, speed = 0;
  for (std::size_t k = 0; k < c.size(); ++k)
    load = std::max(load, std::abs(c.force[k]) / (mu_s * c.normal[k]));
  for (std::size_t k = 0; k < p.size(); ++k) speed = std::max(speed, std::hypot(p.vx[k], p.vy[k]));
  const FrictionTotals before = sim.friction_totals();
  constexpr int steps = 100000;
  double worst = 0;
  for (int n = 0; n < steps; ++n) {
    sim.step();
    for (std::size_t q = 0; q < touching.size(); ++q)
      worst = std::max(worst, std::abs(p.x[touching[q]] - x0[q]));
  }
  const FrictionTotals& after = sim.friction_totals();
  std::int64_t moving = 0;
  for (auto s : {ContactState::slip, ContactState::start, ContactState::stop, ContactState::bounce})
    moving += after.counts[static_cast<int>(s)] - before.counts[static_cast<int>(s)];
  std::printf("[ figures ] tan(theta) = %.3f = 0.5 mu_s: at release largest speed %.3e, most loaded "
              "contact at %.3f of mu_s N\n",
              std::tan(theta), speed, load);
  std::printf("[ figures ] %zu contacts, largest move along the wall over %d undamped steps %.3e r0; "
              "contact-kicks not stuck %lld; unconverged solves %lld\n",
              touching.size(), steps, worst, static_cast<long long>(moving),
              static_cast<long long>(after.unconverged));
  EXPECT_LT(worst, 1e-9);
  EXPECT_EQ(moving, 0);
  EXPECT_EQ(after.unconverged, 0);
  EXPECT_EQ(wall_contacts(sim).size(), 8u);
}

TEST(FrictionSlope, AboveTheStaticLimitItSlidesAtTheDerivedAccelerationAndHeatIsMuNTimesSlip) {
  const double mu_s = 0.3, mu_d = 0.2, theta = std::atan(1.5 * mu_s);
  Simulation sim = make_simulation(slope_block(mu_s, mu_d));
  const double a_derived = g0 * (std::sin(theta) - mu_d * std::cos(theta));
  settle_tilt_release(sim, theta);
  // It gave way during the tilt and slid at the damped terminal speed M a / (nu M).
  const double v_release = centre_vx(sim);
  // Let the elastic transient of the release pass, then measure over a window.
  constexpr int skip = 500, window = 5000;
  for (int n = 0; n < skip; ++n) sim.step();
  const std::vector<Index> touching = wall_contacts(sim);
  ASSERT_EQ(touching.size(), 8u);
  const ParticleStore& p = sim.model().particles;
  const double M = total_mass(sim);
  const double t_start = sim.time(), x_start = centre_x(sim), heat_start = sim.accounts().heat;
  std::vector<double> contact_x0;
  for (Index i : touching) contact_x0.push_back(p.x[i]);
  // Least-squares fit x_cm = c0 + c1 s + c2 s^2 (s = t - t_mid) over the window: a = 2 c2.
  const double t_mid = t_start + 0.5 * window * dt;
  double S[5] = {0, 0, 0, 0, 0}, R[3] = {0, 0, 0};
  auto sample = [&]() {
    const double s = sim.time() - t_mid, x = centre_x(sim) - x_start;
    double pw = 1;
    for (int e = 0; e < 5; ++e) { S[e] += pw; if (e < 3) R[e] += pw * x; pw *= s; }
  };
  sample();
  const FrictionTotals before = sim.friction_totals();
  for (int n = 0; n < window; ++n) {
    sim.step();
    sample();
  }
  // Solve the 3x3 normal equations (Cramer).
  auto det3 = [](double a, double b, double c, double d, double e, double f, double g, double h,
                 double i) { return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g); };
  const double D = det3(S[0], S[1], S[2], S[1], S[2], S[3], S[2], S[3], S[4]);
  const double c2 = det3(S[0], S[1], R[0], S[1], S[2], R[1], S[2], S[3], R[2]) / D;
  const double a_fit = 2 * c2;
  const double slip_cm = centre_x(sim) - x_start;
  double slip_contacts = 0;
  for (std::size_t q = 0; q < touching.size(); ++q) slip_contacts += p.x[touching[q]] - contact_x0[q];
  slip_contacts /= static_cast<double>(touching.size());
  const double heat = sim.accounts().heat - heat_start;
  const double heat_derived = mu_d * M * g0 * std::cos(theta) * slip_cm;
  const FrictionTotals& after = sim.friction_totals();
  std::int64_t not_slipping = 0;
  for (auto s : {ContactState::stick, ContactState::start, ContactState::stop, ContactState::bounce})
    not_slipping += after.counts[static_cast<int>(s)] - before.counts[static_cast<int>(s)];
  std::printf("[ figures ] tan(theta) = %.3f = 1.5 mu_s: speed at release %.6e (damped terminal "
              "speed %.6e); over t = %.0f .. %.0f acceleration %.10e vs g (sin - mu_d cos) = %.10e "
              "(relative error %.2e)\n",
              std::tan(theta), v_release, a_derived / nu_settle, t_start, sim.time(), a_fit, a_derived,
              a_fit / a_derived - 1);
  std::printf("[ figures ] slip of the centre %.9f r0, of the contacts %.9f r0; heat %.10e vs mu_d N slip "
              "= %.10e (relative error %.2e); contact-kicks not slipping %lld\n",
              slip_cm, slip_contacts, heat, heat_derived, heat / heat_derived - 1,
              static_cast<long long>(not_slipping));
  EXPECT_NEAR(a_fit / a_derived, 1.0, 0.01);
  EXPECT_NEAR(heat / heat_derived, 1.0, 0.01);
  EXPECT_NEAR(slip_contacts / slip_cm, 1.0, 1e-3);
  EXPECT_EQ(wall_contacts(sim).size(), 8u);
}

}  // namespace
}  // namespace lsm
