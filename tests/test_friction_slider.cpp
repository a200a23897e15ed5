// The spring-driven slider of MODEL.md section 8: one particle on a wall, pulled through a spring
// (a listed bond) by a driver particle whose motion is imposed. Stick-slip with mu_s > mu_d,
// steady damped sliding with mu_s = mu_d, an oscillating drive with slip reversals, and the
// adaptive step during slip events.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "support.hpp"

namespace lsm {
namespace {

struct Slider {
  double M = 1.0;          // slider mass
  double k = 0.01;         // spring (bond) stiffness
  double V = 0.002;        // drive speed
  double mu_s = 0.6, mu_d = 0.4;
  double g = 0.01;         // gravity: N = M g
  double k_wall = 1.0;
  double dt = 0.1;
  double driver_mass = 1.0;
  double viscosity = 0.0;

  double N() const { return M * g; }
  double omega() const { return std::sqrt(k / M); }
  double A0() const { return (mu_s - mu_d) * N() / k; }
  // Slip per event, MODEL.md section 8.
  double slip_formula() const {
    const double w = omega(), a0 = A0();
    return 2 * a0 + (V / w) * (std::numbers::pi + 2 * std::atan(V / (a0 * w)));
  }
};

// Particle 0: the slider, resting on the wall y = 0 where the wall carries its weight exactly
// (N = M g). Particle 1: the driver, 20 to its right at the same height, small enough (radius
// 0.25 against a height of about 0.49) never to touch the wall; its motion is imposed along x at
// V, so it pulls. The bond 1-0 rests at its initial length: a horizontal spring from a point
// moving at V.
Config slider_config(const Slider& s) {
  Config c;
  const double R = 0.5, y = R - s.N() / s.k_wall;
  c.particles = {ParticleSpec{0, y, 0, 0, R, s.M, 0},
                 ParticleSpec{20, y, 0, 0, 0.25, s.driver_mass, 0}};
  c.bonds = {BondSpec{1, 0, s.k, {}}};
  c.walls = {WallSpec{"floor", {0, 0}, {0, 1}, {0, 0}, s.k_wall, s.mu_s, s.mu_d}};
  c.plates = {PlateSpec{"driver", {19, y - 1, 21, y + 1}, {s.V, 0}, 0.0}};
  c.gravity = {0, -s.g};
  c.mu_s = s.mu_s;
  c.mu_d = s.mu_d;
  c.viscosity = s.viscosity;
  c.dt = s.dt;
  return c;
}

// A slip event: the slider leaves rest at x_start and comes back to rest at x_end.
struct Event {
  double x_start, x_end, t_start, t_end;
  double slip() const { return x_end - x_start; }
};

struct SliderRun {
  std::vector<Event> events;
  double dt_stick_min = 1e300, dt_stick_max = 0, dt_slip_min = 1e300, dt_slip_max = 0;
  double dt_slip_sum = 0, dt_stick_sum = 0;
  long slip_steps = 0, stick_steps = 0;
  long steps = 0;
};

// Steps until `events` slip events have completed (or max_steps). The slider is at rest when its
// velocity is zero: a held contact does not creep, so rest is exact.
SliderRun run_events(Simulation& sim, int events, long max_steps) {
  SliderRun r;
  const auto& p = sim.model().particles;
  bool resting = true;
  double x_rest = p.x[0], t_rest = 0;
  for (long n = 0; n < max_steps && static_cast<int>(r.events.size()) < events; ++n) {
    sim.step();
    ++r.steps;
    const double v = p.vx[0], dt = sim.dt();  // dt: the step just taken
    const bool rest = std::abs(v) <= 1e-15;
    if (rest) {
      if (!resting) r.events.push_back(Event{x_rest, p.x[0], t_rest, sim.time()});
      else {  // a whole step held: the step chosen for stick
        r.dt_stick_min = std::min(r.dt_stick_min, dt);
        r.dt_stick_max = std::max(r.dt_stick_max, dt);
        r.dt_stick_sum += dt;
        ++r.stick_steps;
      }
      x_rest = p.x[0];
      t_rest = sim.time();
    } else {
      r.dt_slip_min = std::min(r.dt_slip_min, dt);
      r.dt_slip_max = std::max(r.dt_slip_max, dt);
      r.dt_slip_sum += dt;
      ++r.slip_steps;
    }
    resting = rest;
  }
  return r;
}

double mean_slip(const SliderRun& r, std::size_t skip) {
  double s = 0;
  for (std::size_t e = skip; e < r.events.size(); ++e) s += r.events[e].slip();
  return s / static_cast<double>(r.events.size() - skip);
}

void check_stick_slip(const Slider& s, int events, const char* label) {
  Simulation sim = make_simulation(slider_config(s));
  const SliderRun r = run_events(sim, events, 400000);
  ASSERT_EQ(static_cast<int>(r.events.size()), events) << label << ": too few events in " << r.steps;
  const double expect = s.slip_formula();
  const std::size_t skip = 2;
  double worst = 0;
  for (std::size_t e = skip; e < r.events.size(); ++e) {
    const double rel = r.events[e].slip() / expect - 1;
    worst = std::max(worst, std::abs(rel));
    EXPECT_LT(std::abs(rel), 0.01) << label << " event " << e << " slip " << r.events[e].slip();
  }
  const double mean = mean_slip(r, skip);
  const double period = r.events.back().t_end - r.events[r.events.size() - 2].t_end;
  std::printf("[ figures ] %s: V/(A0 omega) = %.3g, omega dt = %.3g, %zu events in %ld steps; "
              "slip per event mean %.6f, formula %.6f (rel %.2e, worst event %.2e); 2 A0 = %.4f; "
              "cycle period %.3f (s/V = %.3f); first event %.6f\n",
              label, s.V / (s.A0() * s.omega()), s.omega() * s.dt, r.events.size(), r.steps, mean,
              expect, mean / expect - 1, worst, 2 * s.A0(), period, expect / s.V,
              r.events[0].slip());
  EXPECT_NEAR(mean / expect, 1.0, 0.01) << label;
  // The heat is dynamic friction times the slip: the slider moves only while it slips.
  const double travel = sim.model().particles.x[0];
  const double heat_ratio = sim.accounts().heat / (s.mu_d * s.N() * travel);
  std::printf("[ figures ] %s: heat / (mu_d N x travelled) = 1 %+.2e\n", label, heat_ratio - 1);
  EXPECT_NEAR(heat_ratio, 1.0, 1e-3) << label;
  EXPECT_EQ(sim.friction_totals().unconverged, 0);
}

TEST(FrictionSlider, SpringDrivenStickSlipSlipPerEventMatchesSpringSliderFormula) {
  Slider slow;  // V/(A0 omega) = 0.1
  check_stick_slip(slow, 10, "slow drive");
  Slider fast;  // V/(A0 omega) = 1: the atan term is as large as the pi term
  fast.V = 0.02;
  check_stick_slip(fast, 10, "fast drive");
}

TEST(FrictionSlider, EqualFrictionCoefficientsAndDampingSettleToTheDriveSpeed) {
  Slider s;
  s.mu_s = s.mu_d = 0.4;
  s.viscosity = 0.1;  // damping ratio nu / (2 sqrt(k M)) = 0.5
  Simulation sim = make_simulation(slider_config(s));
  const auto& p = sim.model().particles;
  double worst_late = 0;
  const int steps = 10000, settle = 6000;  // t = 1000; the decay time 2M/nu = 20
  for (int n = 0; n < steps; ++n) {
    sim.step();
    if (n >= settle) worst_late = std::max(worst_late, std::abs(p.vx[0] / s.V - 1));
  }
  // Steady sliding: the spring carries dynamic friction plus the viscous force.
  const double stretch = (p.x[1] - p.x[0]) - 20.0;
  const double expect_stretch = (s.mu_d * s.N() + s.viscosity * s.V) / s.k;
  std::printf("[ figures ] damped steady sliding: v/V - 1 = %.3e (worst over the last %d steps "
              "%.3e); spring stretch %.9f vs (mu N + nu V)/k = %.9f; heat rate %.6e vs mu N V = "
              "%.6e\n",
              p.vx[0] / s.V - 1, steps - settle, worst_late, stretch, expect_stretch,
              sim.contacts().heat[0] / (0.5 * s.dt), s.mu_d * s.N() * s.V);
  EXPECT_LT(worst_late, 1e-6);
  EXPECT_NEAR(stretch, expect_stretch, 1e-9);
  EXPECT_EQ(sim.contacts().state[0], ContactState::slip);
  EXPECT_NEAR(sim.contacts().heat[0], 0.5 * s.dt * s.mu_d * s.N() * s.V, 1e-12 * s.N() * s.V);
}

// The slider of an oscillating drive. Driver displacement X(t) = X0 sin(w t) sin^2(pi t / T): an
// amplitude that swells and fades, so the slider passes from sticking through stop-and-go to
// reversing without a stop (bounce). The engine has no oscillating motion: the test sets the
// driver's velocity between steps to the mean velocity of X over the coming step, a piecewise-
// constant drive.
struct OscillatingRun {
  long long counts[contact_state_count] = {0, 0, 0, 0, 0};
  long long unconverged = 0;
  double heat = 0, worst_dq = 0, worst_contact_q = 0;
  double balance = 0, balance_raw = 0;  // as the engine books it
};

OscillatingRun run_oscillating(double driver_mass) {
  Slider s;
  s.mu_s = 0.5;
  s.mu_d = 0.2;
  s.V = 0;
  s.driver_mass = driver_mass;
  Simulation sim = make_simulation(slider_config(s));
  auto& drive = sim.model().plates[0];
  const double X0 = 3.0, w = 0.6 * s.omega(), T = 600.0;
  auto X = [&](double t) {
    const double e = std::sin(std::numbers::pi * t / T);
    return X0 * std::sin(w * t) * e * e;
  };
  OscillatingRun r;
  EnergyBalance bal;
  auto sample = [&] { bal.update(sim.energy()); };
  sample();
  double heat_prev = sim.accounts().heat;
  const int steps = 12000;  // t = 1200, two swells
  for (int n = 0; n < steps; ++n) {
    const double t0 = sim.time(), t1 = t0 + sim.dt();
    drive.drive.velocity = {(X(t1) - X(t0)) / (t1 - t0), 0};
    sim.step(true);
    const double q = sim.accounts().heat;
    r.worst_dq = std::min(r.worst_dq, q - heat_prev);
    heat_prev = q;
    for (double h : sim.contacts().heat) r.worst_contact_q = std::min(r.worst_contact_q, h);
    sample();
  }
  const auto& ft = sim.friction_totals();
  for (int k = 0; k < contact_state_count; ++k) r.counts[k] = ft.counts[k];
  r.unconverged = ft.unconverged;
  r.heat = sim.accounts().heat;
  r.balance = bal.max_corrected();
  r.balance_raw = bal.max_raw();
  return r;
}

TEST(FrictionSlider, OscillatingDriveReversesSlipWithNonNegativeHeatAndBalancedEnergy) {
  // A driver of negligible mass: the spring's end point, whose own kinetic energy does not enter.
  const OscillatingRun r = run_oscillating(1e-6);
  auto count = [&](ContactState c) { return r.counts[static_cast<int>(c)]; };
  std::printf("[ figures ] oscillating drive: contact-kicks stick %lld slip %lld start %lld stop "
              "%lld bounce %lld; heat %.6e, smallest heat step %.3e, smallest contact heat %.3e; "
              "balance error max %.3e (raw %.3e); unconverged %lld\n",
              count(ContactState::stick), count(ContactState::slip), count(ContactState::start),
              count(ContactState::stop), count(ContactState::bounce), r.heat, r.worst_dq,
              r.worst_contact_q, r.balance, r.balance_raw, r.unconverged);
  EXPECT_GE(r.worst_dq, 0.0);
  EXPECT_GE(r.worst_contact_q, 0.0);
  EXPECT_GT(count(ContactState::bounce), 0);
  EXPECT_GT(count(ContactState::stop), 0);
  EXPECT_GT(count(ContactState::start), 0);
  EXPECT_LT(r.balance, 1e-3);
  EXPECT_EQ(r.unconverged, 0);
  // The same drive with a driver as heavy as the slider: changing its velocity between steps
  // jumps its kinetic energy, which the engine books as the driver's work.
  const OscillatingRun heavy = run_oscillating(1.0);
  std::printf("[ figures ] oscillating drive, driver mass 1: balance error max %.3e\n", heavy.balance);
  EXPECT_LT(heavy.balance, 1e-3);
}

TEST(FrictionSlider, AdaptiveStepShrinksDuringSlipAndHalvingDtMaxKeepsSlipPerEvent) {
  Slider s;  // V/(A0 omega) = 0.1; peak slip speed about V + A0 omega = 11 V
  auto run = [&](double dt_max) {
    Slider a = s;
    a.dt = dt_max;
    Config c = slider_config(a);
    c.adaptive = true;
    // r0 (mean contact distance 0.75) alpha / V = 0.375 above dt_max: stick runs at dt_max;
    // at the slip peak alpha r0 / v = 0.034.
    c.dt_alpha = 1e-3;
    c.dt_min = 1e-4;
    Simulation sim = make_simulation(c);
    return run_events(sim, 8, 400000);
  };
  const SliderRun big = run(0.2), small = run(0.1);
  ASSERT_EQ(big.events.size(), 8u);
  ASSERT_EQ(small.events.size(), 8u);
  const double expect = s.slip_formula();
  const double m_big = mean_slip(big, 2), m_small = mean_slip(small, 2);
  for (const SliderRun* r : {&big, &small}) {
    std::printf("[ figures ] adaptive, dt_max %.2f: %ld steps, stick dt %.4f..%.4f (mean %.4f), "
                "slip dt %.4f..%.4f (mean %.4f)\n",
                r == &big ? 0.2 : 0.1, r->steps, r->dt_stick_min, r->dt_stick_max,
                r->dt_stick_sum / r->stick_steps, r->dt_slip_min, r->dt_slip_max,
                r->dt_slip_sum / r->slip_steps);
  }
  std::printf("[ figures ] adaptive slip per event: dt_max 0.2 %.6f, dt_max 0.1 %.6f (rel diff "
              "%.2e); formula %.6f (rel %.2e, %.2e)\n",
              m_big, m_small, m_big / m_small - 1, expect, m_big / expect - 1,
              m_small / expect - 1);
  for (const SliderRun* r : {&big, &small}) {
    const double dt_max = r == &big ? 0.2 : 0.1;
    EXPECT_EQ(r->dt_stick_max, dt_max);
    EXPECT_EQ(r->dt_stick_min, dt_max);  // held steps, after the first, run at dt_max
    EXPECT_LT(r->dt_slip_min, 0.5 * dt_max);
    EXPECT_LT(r->dt_slip_sum / r->slip_steps, 0.75 * dt_max);
  }
  EXPECT_LT(std::abs(m_big / m_small - 1), 0.01);
  EXPECT_NEAR(m_big / expect, 1.0, 0.01);
  EXPECT_NEAR(m_small / expect, 1.0, 0.01);
}

}  // namespace
}  // namespace lsm
