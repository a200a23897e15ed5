// The experiments' measurements (src/lsm/experiment/analysis.cpp) on synthetic data whose answer
// is known by construction.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <random>

#include "lsm/experiment/analysis.hpp"

namespace lsm {
namespace {

// Uniform in [0, 1) from the raw 64-bit engine, so the samples do not depend on the library's
// distribution code.
double uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Normal deviate by Box-Muller from the same engine.
double normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - uniform(rng), u2 = uniform(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

// ---- power law ---------------------------------------------------------------------------------

void check_power_law(double alpha, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double s_min = 0.5;
  std::vector<double> sizes;
  // Inverse CDF of p(s) = (alpha-1)/s_min (s/s_min)^-alpha: s = s_min (1-u)^(-1/(alpha-1)).
  for (int i = 0; i < 4000; ++i)
    sizes.push_back(s_min * std::pow(1.0 - uniform(rng), -1.0 / (alpha - 1.0)));
  // Sizes below s_min (here a few small ones) must be left out.
  for (int i = 0; i < 50; ++i) sizes.push_back(0.1 * s_min);
  const PowerLawFit fit = power_law_exponent(sizes, s_min);
  std::printf("[ figures ] power law alpha %.4f +- %.4f (true %.2f, n = %zu)\n", fit.alpha,
              fit.error, alpha, fit.n);
  EXPECT_EQ(fit.n, 4000u);
  EXPECT_NEAR(fit.alpha, alpha, 0.05 * alpha);
  EXPECT_NEAR(fit.error, (alpha - 1.0) / std::sqrt(4000.0), 0.1 * (alpha - 1.0) / std::sqrt(4000.0));
  // The error bar is honest: the estimate is within 4 standard errors of the truth.
  EXPECT_LT(std::abs(fit.alpha - alpha), 4 * fit.error);
}

TEST(Analysis, PowerLawExponentRecovered) {
  check_power_law(1.7, 11);
  check_power_law(2.5, 12);
}

TEST(Analysis, PowerLawWithoutSamplesIsNaN) {
  const PowerLawFit fit = power_law_exponent({0.1, 0.2}, 1.0);
  EXPECT_EQ(fit.n, 0u);
  EXPECT_TRUE(std::isnan(fit.alpha));
}

// ---- lines -------------------------------------------------------------------------------------

TEST(Analysis, LineFitIsExactOnALine) {
  const LineFit f = fit_line({0, 1, 2, 3}, {1, 3, 5, 7});
  EXPECT_NEAR(f.slope, 2.0, 1e-14);
  EXPECT_NEAR(f.intercept, 1.0, 1e-14);
  EXPECT_NEAR(f.rms_residual, 0.0, 1e-14);
  EXPECT_NEAR(f.slope_error, 0.0, 1e-14);
}

// ---- stick-slip events -------------------------------------------------------------------------

// A spring-slider sawtooth: the plate moves at V, the stress is K (plate - slip), the elastic
// energy 1/2 K (plate - slip + 100)^2. Events slip at rate R >> V over known intervals; one
// event has a short pause inside it, which must be merged.
struct Sawtooth {
  FaultSeries series;
  struct Known { double start, duration, slip; };
  std::vector<Known> events;
};

Sawtooth make_sawtooth() {
  const double V = 0.01, K = 2.0, R = 0.5, dt = 1.0;
  Sawtooth s;
  // Event windows (start, end) at sample times; the second has a pause of 2 samples in the middle.
  const std::vector<std::pair<double, double>> windows = {{100, 110}, {250, 256}, {259, 265},
                                                          {400, 420}, {550, 555}};
  s.events = {{100, 10, 10 * R}, {250, 15, 12 * R}, {400, 20, 20 * R}, {550, 5, 5 * R}};
  double slip = 0;
  for (int k = 0; k <= 700; ++k) {
    const double t = k * dt;
    if (k > 0) {
      const double mid = t - 0.5 * dt;
      for (const auto& [a, b] : windows)
        if (mid > a && mid < b) slip += R * dt;
    }
    const double plate = V * t;
    s.series.time.push_back(t);
    s.series.slip.push_back(slip);
    s.series.plate.push_back(plate);
    s.series.stress.push_back(K * (plate - slip) + 3.0);
    s.series.elastic.push_back(0.5 * K * (plate - slip + 100.0) * (plate - slip + 100.0));
  }
  return s;
}

TEST(Analysis, StickSlipEventsOfASawtooth) {
  const Sawtooth saw = make_sawtooth();
  const double V = 0.01, K = 2.0, L = 64.0;
  const FaultSeries& s = saw.series;
  const auto events = detect_events(s, {.slip_rate_threshold = 10 * V, .merge_gap = 5.0,
                                        .fault_length = L});
  ASSERT_EQ(events.size(), saw.events.size());
  for (std::size_t e = 0; e < events.size(); ++e) {
    const auto& got = events[e];
    const auto& want = saw.events[e];
    EXPECT_NEAR(got.start_time, want.start, 1e-12) << "event " << e;
    EXPECT_NEAR(got.duration, want.duration, 1e-12) << "event " << e;
    EXPECT_NEAR(got.slip, want.slip, 1e-12) << "event " << e;
    EXPECT_NEAR(got.size, want.slip * L, 1e-9) << "event " << e;
    // The stress falls by K (slip - V duration): the plate keeps loading during the event.
    EXPECT_NEAR(got.stress_drop, K * (want.slip - V * want.duration), 1e-9) << "event " << e;
    // Energy: 1/2 K (d^2 - (d - drop/K)^2) with d the spring stretch at the start.
    const std::size_t a = got.first;
    const double stretch = s.plate[a] - s.slip[a] + 100.0, after = stretch - got.stress_drop / K;
    EXPECT_NEAR(got.energy_released, 0.5 * K * (stretch * stretch - after * after), 1e-9);
  }
  std::printf("[ figures ] sawtooth: %zu events, first slip %.3f, stress drop %.4f\n",
              events.size(), events[0].slip, events[0].stress_drop);
  // Between events the stress rises as K times the plate displacement.
  EXPECT_NEAR(loading_stiffness(s, events), K, 1e-9);

  // Without merging, the paused event is two events.
  const auto split = detect_events(s, {.slip_rate_threshold = 10 * V, .merge_gap = 1.0,
                                       .fault_length = L});
  EXPECT_EQ(split.size(), saw.events.size() + 1);
}

TEST(Analysis, NoEventsInSteadyLoading) {
  FaultSeries s;
  for (int k = 0; k < 50; ++k) {
    s.time.push_back(k);
    s.slip.push_back(0.001 * k);  // creep below the threshold
    s.plate.push_back(0.01 * k);
    s.stress.push_back(0.5 * 0.01 * k);
    s.elastic.push_back(0);
  }
  const auto events = detect_events(s, {.slip_rate_threshold = 0.1, .merge_gap = 1, .fault_length = 1});
  EXPECT_TRUE(events.empty());
  EXPECT_NEAR(loading_stiffness(s, events), 0.5, 1e-12);
}

// ---- strain gauge ------------------------------------------------------------------------------

TEST(Analysis, AffineStrainRecoveredFromNoisyDisplacements) {
  std::mt19937_64 rng(5);
  const double exx = -1.0e-3, eyy = 3.3e-4, exy = 2.0e-4, rot = 5.0e-4;
  // G = strain + rotation: G_xy = exy - rot, G_yx = exy + rot.
  const double gxy = exy - rot, gyx = exy + rot;
  std::vector<double> x, y, ux, uy;
  const double noise = 1e-5;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 15; ++j) {
      const double px = 10.0 + i + 0.5 * (j % 2), py = 5.0 + 0.866 * j;
      x.push_back(px);
      y.push_back(py);
      ux.push_back(0.02 + exx * px + gxy * py + noise * normal(rng));
      uy.push_back(-0.01 + gyx * px + eyy * py + noise * normal(rng));
    }
  const StrainFit f = fit_affine_strain(x, y, ux, uy);
  std::printf("[ figures ] gauge exx %.4e eyy %.4e exy %.4e rot %.4e residual %.2e\n", f.exx,
              f.eyy, f.exy, f.rotation, f.rms_residual);
  // Noise 1e-5 over 300 particles spread 20 x 13: gradient error of order 1e-5 / 100.
  EXPECT_NEAR(f.exx, exx, 1e-6);
  EXPECT_NEAR(f.eyy, eyy, 1e-6);
  EXPECT_NEAR(f.exy, exy, 1e-6);
  EXPECT_NEAR(f.rotation, rot, 1e-6);
  EXPECT_NEAR(f.rms_residual, noise * std::sqrt(2.0), 0.2 * noise * std::sqrt(2.0));
  EXPECT_EQ(f.n, 300u);
}

TEST(Analysis, AffineStrainOfCollinearParticlesIsUndetermined) {
  const StrainFit f = fit_affine_strain({0, 1, 2}, {0, 0, 0}, {0, 1e-3, 2e-3}, {0, 0, 0});
  EXPECT_TRUE(std::isnan(f.exx));
}

// ---- wave arrivals -----------------------------------------------------------------------------

// Gaussian pulses travelling at speed c past receivers: v(t) = A exp(-((t - d/c - t0)/w)^2 / 2),
// sampled every dt; a weaker later pulse (a reflection) must not be taken as the arrival.
TEST(Analysis, WaveArrivalsAndSpeedFromSyntheticTraces) {
  const double c = 1.0607, t0 = 3.0, w = 2.5, dt = 0.4;
  const std::vector<double> distances = {20, 35, 50, 65, 80};
  std::vector<double> peak_times, threshold_times;
  for (double d : distances) {
    std::vector<double> time, v;
    for (int k = 0; k < 400; ++k) {
      const double t = k * dt;
      const double z = (t - d / c - t0) / w, z2 = (t - 140.0) / w;
      time.push_back(t);
      v.push_back(-0.01 * std::exp(-0.5 * z * z) + 0.003 * std::exp(-0.5 * z2 * z2));
    }
    const double tp = first_peak_time(time, v);
    // The parabola through samples of a Gaussian puts the peak within a small part of dt.
    EXPECT_NEAR(tp, d / c + t0, 0.05 * dt) << "receiver at " << d;
    peak_times.push_back(tp);
    // |v| reaches half its peak w sqrt(2 ln 2) before the peak.
    const double tc = threshold_crossing_time(time, v, 0.005);
    EXPECT_NEAR(tc, d / c + t0 - w * std::sqrt(2 * std::log(2.0)), 0.05 * dt);
    threshold_times.push_back(tc);
  }
  const LineFit from_peaks = wave_speed(distances, peak_times);
  const LineFit from_threshold = wave_speed(distances, threshold_times);
  std::printf("[ figures ] synthetic speed %.5f (peaks), %.5f (threshold), true %.5f\n",
              from_peaks.slope, from_threshold.slope, c);
  EXPECT_NEAR(from_peaks.slope / c, 1.0, 1e-3);
  EXPECT_NEAR(from_threshold.slope / c, 1.0, 1e-3);
  // Intercept: the distance the pulse would have at t = 0, -c t0.
  EXPECT_NEAR(from_peaks.intercept, -c * t0, 0.1);
}

TEST(Analysis, SilentTraceHasNoArrival) {
  EXPECT_TRUE(std::isnan(first_peak_time({0, 1, 2}, {0, 0, 0})));
  EXPECT_TRUE(std::isnan(threshold_crossing_time({0, 1, 2}, {0, 1e-4, 0}, 1e-3)));
}

// ---- velocity profile and shear localisation ---------------------------------------------------

TEST(Analysis, LocalisationWidthOfATanhProfile) {
  std::mt19937_64 rng(9);
  const double V = 0.02, y0 = 12.0, w = 1.5, H = 30.0;
  // Particles scattered over the layer, velocities from v(y) = V/2 (1 + tanh((y - y0)/w)) with
  // noise, accumulated over many samples as a time average would be.
  VelocityProfile profile(0.0, H, 120);
  for (int i = 0; i < 200000; ++i) {
    const double y = H * uniform(rng);
    profile.add(y, 0.5 * V * (1.0 + std::tanh((y - y0) / w)) + 0.002 * normal(rng));
  }
  profile.add(-1.0, 100.0);  // outside: ignored
  profile.add(H, 100.0);
  std::vector<double> ys, vs;
  profile.occupied(ys, vs);
  ASSERT_EQ(ys.size(), 120u);
  EXPECT_NEAR(ys.front(), 0.125, 1e-12);
  // 10% to 90% of the jump: tanh(z) = -0.8 .. 0.8, so width = 2 w atanh(0.8).
  const double expected = 2.0 * w * std::atanh(0.8);
  const double with_ends = localisation_width(ys, vs, 0.0, V);
  const double from_profile = localisation_width(ys, vs);
  std::printf("[ figures ] tanh profile width %.4f (given ends), %.4f (profile ends), true %.4f\n",
              with_ends, from_profile, expected);
  EXPECT_NEAR(with_ends, expected, 0.03 * expected);
  EXPECT_NEAR(from_profile, expected, 0.03 * expected);
  // A falling profile (the top plate moving the other way) gives the same width.
  std::vector<double> falling(vs.size());
  for (std::size_t k = 0; k < vs.size(); ++k) falling[k] = -vs[k];
  EXPECT_NEAR(localisation_width(ys, falling), from_profile, 1e-12);
}

TEST(Analysis, LocalisationWidthOfAFlatProfileIsNaN) {
  EXPECT_TRUE(std::isnan(localisation_width({0, 1, 2}, {1, 1, 1})));
}

// A crack of 80 broken bonds along a line 30 degrees from the load axis (bonds across the load,
// as tensile cracks break them), plus 20 scattered over the block: the band finds the line at 30
// degrees and holds its 80 (and any scattered ones it crosses); bond directions at 90 degrees.
// Bonds of uniformly random direction have a mean angle of 45 degrees from the axis.
TEST(Analysis, CrackPatternFindsTheBandAngleAndItsShare) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> x, y, dx, dy;
  const double t = 30.0 * std::numbers::pi / 180.0;
  for (int k = 0; k < 80; ++k) {
    const double s = -10.0 + 20.0 * k / 79.0;
    x.push_back(10.0 + s * std::sin(t)), y.push_back(12.0 + s * std::cos(t)), dx.push_back(1.0), dy.push_back(0.0);
  }
  for (int k = 0; k < 20; ++k)
    x.push_back(20.0 * u(rng)), y.push_back(24.0 * u(rng)), dx.push_back(1.0), dy.push_back(0.0);
  const CrackPattern c = crack_pattern(x, y, dx, dy, 1.0);
  std::printf("[ figures ] crack pattern: band %.0f deg holding %.3f, bond angle %.1f deg\n", c.band_angle,
              c.band_fraction, c.bond_angle_mean);
  EXPECT_NEAR(c.band_angle, 30.0, 1.0);
  EXPECT_GE(c.band_fraction, 0.80);
  EXPECT_LE(c.band_fraction, 0.90);
  EXPECT_NEAR(c.bond_angle_mean, 90.0, 1e-9);
  EXPECT_EQ(c.n, 100u);
  // Mirrored (-30 degrees) folds to the same angle.
  for (double& v : x) v = 20.0 - v;
  EXPECT_NEAR(crack_pattern(x, y, dx, dy, 1.0).band_angle, 30.0, 1.0);
  std::vector<double> rx, ry, rdx, rdy;
  for (int k = 0; k < 4000; ++k) {
    const double a = 2.0 * std::numbers::pi * u(rng);
    rx.push_back(u(rng)), ry.push_back(u(rng)), rdx.push_back(std::cos(a)), rdy.push_back(std::sin(a));
  }
  EXPECT_NEAR(crack_pattern(rx, ry, rdx, rdy, 0.2).bond_angle_mean, 45.0, 1.5);  // 3.5 standard errors
  EXPECT_TRUE(std::isnan(crack_pattern({}, {}, {}, {}, 1.0).band_angle));
}

}  // namespace
}  // namespace lsm
