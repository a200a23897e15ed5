// Geometry made by the model builder: the rough fault of [fault] (two blocks, an optional gouge
// band, tags) and the Weibull disorder of bond strength (bond.weibull_shape).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <queue>
#include <vector>

#include "lsm/core/error.hpp"
#include "lsm/model/build.hpp"
#include "lsm/model/fault.hpp"
#include "lsm/scenario/scenario.hpp"

namespace lsm {
namespace {

constexpr double two_pi = 2.0 * std::numbers::pi;

// A lattice of nx by ny, periodic in x, free in y, with a fault of the given profile.
Config fault_lattice(int nx, int ny, FaultConfig f) {
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = nx;
  c.lattice->ny = ny;
  c.boundary_x = Boundary::periodic;
  c.fault = std::move(f);
  return c;
}

FaultConfig sinusoids(std::vector<FaultMode> modes, double gouge = 0.0) {
  FaultConfig f;
  f.profile = FaultProfileKind::sinusoids;
  f.modes = std::move(modes);
  f.gouge_thickness = gouge;
  return f;
}

FaultConfig self_affine(double hurst, double rms, double min_wavelength) {
  FaultConfig f;
  f.profile = FaultProfileKind::self_affine;
  f.hurst = hurst;
  f.rms = rms;
  f.min_wavelength = min_wavelength;
  return f;
}

// Does any of 200 points of the segment from (x, y) to (x + dx, y + dy) lie across the interface
// from `side` (-1 below, +1 above)?
bool segment_crosses(const FaultProfile& f, double x, double y, double dx, double dy, double side) {
  for (int s = 0; s <= 200; ++s) {
    const double t = s / 200.0;
    if (side * (y + t * dy - f.interface_y(x + t * dx)) <= 0) return true;
  }
  return false;
}

// Particles with tag `block` reached from the first of them along bonds, and how many there are.
std::pair<std::size_t, std::size_t> reached_and_total(const Model& m, std::uint32_t block) {
  const ParticleStore& p = m.particles;
  std::vector<std::vector<Index>> adjacent(p.size());
  for (std::size_t q = 0; q < m.bonds.size(); ++q) {
    adjacent[m.bonds.i[q]].push_back(m.bonds.j[q]);
    adjacent[m.bonds.j[q]].push_back(m.bonds.i[q]);
  }
  std::size_t total = 0;
  Index first = -1;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.tags[k] & block) {
      ++total;
      if (first < 0) first = static_cast<Index>(k);
    }
  if (first < 0) return {0, 0};
  std::vector<char> seen(p.size(), 0);
  std::queue<Index> todo;
  todo.push(first);
  seen[first] = 1;
  std::size_t reached = 0;
  while (!todo.empty()) {
    const Index a = todo.front();
    todo.pop();
    ++reached;
    for (Index b : adjacent[a])
      if (!seen[b] && (p.tags[b] & block)) seen[b] = 1, todo.push(b);
  }
  return {reached, total};
}

// Checks that hold for every fault: each particle has exactly one tag, no bond touches the gouge
// or joins two blocks or crosses the interface, and each block is one connected body.
void expect_clean_split(const Model& m, const FaultProfile& f) {
  const ParticleStore& p = m.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const std::uint32_t t = p.tags[k] & fault_tags;
    ASSERT_TRUE(t == tag_lower_block || t == tag_upper_block || t == tag_gouge) << "particle " << k;
  }
  for (std::size_t q = 0; q < m.bonds.size(); ++q) {
    const Index i = m.bonds.i[q], j = m.bonds.j[q];
    const std::uint32_t ti = p.tags[i] & fault_tags, tj = p.tags[j] & fault_tags;
    ASSERT_NE(ti, tag_gouge) << "bond " << q << " touches the gouge";
    ASSERT_EQ(ti, tj) << "bond " << q << " joins the two blocks";
    const double dx = p.x[j] - p.x[i] + m.bonds.image_x[q] * m.box.length[0];
    const double dy = p.y[j] - p.y[i] + m.bonds.image_y[q] * m.box.length[1];
    ASSERT_FALSE(segment_crosses(f, p.x[i], p.y[i], dx, dy, ti == tag_lower_block ? -1 : 1))
        << "bond " << q << " crosses the interface";
  }
  for (const std::uint32_t block : {tag_lower_block, tag_upper_block}) {
    const auto [reached, total] = reached_and_total(m, block);
    EXPECT_GT(total, 0u);
    EXPECT_EQ(reached, total) << "block " << (block == tag_lower_block ? "lower" : "upper")
                              << " is not connected";
  }
}

TEST(Fault, SinusoidalInterfaceRemovesExactlyTheCrossingBondsAndKeepsBlocksConnected) {
  const Config c = fault_lattice(64, 40, sinusoids({{3.0, 32.0, 0.0}, {1.0, 8.0, 40.0}}));
  const Model m = build_model(c);
  const FaultProfile f = fault_profile(c);
  expect_clean_split(m, f);

  // Independently: the intact lattice's bonds with both ends on one side and no crossing point.
  Config plain = c;
  plain.fault.reset();
  const Model whole = build_model(plain);
  const ParticleStore& p = whole.particles;
  std::size_t expected = 0;
  for (std::size_t q = 0; q < whole.bonds.size(); ++q) {
    const Index i = whole.bonds.i[q], j = whole.bonds.j[q];
    const double side = p.y[i] < f.interface_y(p.x[i]) ? -1 : 1;
    const double dx = p.x[j] - p.x[i] + whole.bonds.image_x[q] * whole.box.length[0];
    const double dy = p.y[j] - p.y[i];
    expected += !segment_crosses(f, p.x[i], p.y[i], dx, dy, side);
  }
  std::size_t lower = 0, upper = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const bool below = p.y[k] < f.interface_y(p.x[k]);
    EXPECT_EQ(m.particles.tags[k] & fault_tags, below ? tag_lower_block : tag_upper_block) << k;
    (below ? lower : upper) += 1;
  }
  std::printf("[ figures ] fault 64x40, 2 sinusoids: %zu lower, %zu upper, bonds %zu of %zu kept "
              "(%zu crossing removed)\n",
              lower, upper, m.bonds.size(), whole.bonds.size(), whole.bonds.size() - m.bonds.size());
  EXPECT_EQ(m.bonds.size(), expected);
  EXPECT_LT(m.bonds.size(), whole.bonds.size());
  EXPECT_EQ(m.initial_bonds, static_cast<std::int64_t>(m.bonds.size()));
}

TEST(Fault, GougeBandIsUnbondedAndTagged) {
  const double thickness = 3.0;
  const Config c = fault_lattice(64, 40, sinusoids({{2.0, 32.0, 0.0}}, thickness));
  const Model m = build_model(c);
  const FaultProfile f = fault_profile(c);
  expect_clean_split(m, f);
  const ParticleStore& p = m.particles;
  std::size_t in_band = 0, gouge = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const bool band = std::abs(p.y[k] - f.interface_y(p.x[k])) <= 0.5 * thickness;
    in_band += band;
    gouge += (p.tags[k] & tag_gouge) != 0;
    if (band) {
      EXPECT_TRUE(p.tags[k] & tag_gouge) << "particle " << k << " in the band";
    }
  }
  std::printf("[ figures ] gouge band 3 r0 over 64 r0: %zu particles in the band, %zu tagged gouge\n",
              in_band, gouge);
  // A band 3 r0 thick holds about 3 / (sqrt(3)/2) rows of 64.
  EXPECT_NEAR(static_cast<double>(in_band), 3.0 / (std::sqrt(3.0) / 2.0) * 64, 0.15 * 64 * 3.46);
  EXPECT_EQ(gouge, in_band);  // a gentle profile cuts no piece off a block
}

TEST(Fault, PiecesCutOffABlockBecomeLooseGouge) {
  // h = 3 sin(pi x): +3 at the odd rows' x (i + 1/2), 0 at the even rows' x (i), so an odd-row
  // particle up to 3 above y0 is below the interface but all its neighbours are above it.
  Config c = fault_lattice(32, 24, sinusoids({{3.0, 2.0, 0.0}}));
  const FaultProfile f = fault_profile(c);
  c.fault.reset();
  Model m = build_model(c);
  const FaultSplit split = split_at_fault(m, f, 0.0);
  std::printf("[ figures ] steep profile: lower %lld, upper %lld, gouge %lld (cut off %lld), "
              "bonds removed %lld\n",
              static_cast<long long>(split.lower), static_cast<long long>(split.upper),
              static_cast<long long>(split.gouge), static_cast<long long>(split.cut_off),
              static_cast<long long>(split.bonds_removed));
  EXPECT_GT(split.cut_off, 0);
  EXPECT_EQ(split.gouge, split.cut_off);
  EXPECT_EQ(split.lower + split.upper + split.gouge, 32 * 24);
  expect_clean_split(m, f);
}

// h sampled at n points over one period.
std::vector<double> sampled(const FaultProfile& f, int n) {
  std::vector<double> h(static_cast<std::size_t>(n));
  for (int s = 0; s < n; ++s) h[static_cast<std::size_t>(s)] = f.height(f.length * s / n);
  return h;
}

double rms_of(const std::vector<double>& h) {
  double s = 0;
  for (double v : h) s += v * v;
  return std::sqrt(s / static_cast<double>(h.size()));
}

TEST(Fault, ProfilesHaveTheRequestedRmsAndArePeriodic) {
  const Config sin_c = fault_lattice(64, 40, sinusoids({{3.0, 32.0, 0.0}, {1.0, 8.0, 40.0}}));
  const Config sa_c = fault_lattice(128, 40, self_affine(0.8, 1.7, 4.0));
  for (const Config* c : {&sin_c, &sa_c}) {
    const FaultProfile f = fault_profile(*c);
    const double L = c->lattice->nx;
    EXPECT_DOUBLE_EQ(f.length, L);
    const double want = c == &sin_c ? std::sqrt((9.0 + 1.0) / 2.0) : 1.7;
    const double got = rms_of(sampled(f, 4096));
    double worst_period = 0;
    for (int s = 0; s < 100; ++s) {
      const double x = -40.0 + 1.37 * s;
      worst_period = std::max(worst_period, std::abs(f.height(x + L) - f.height(x)));
    }
    std::printf("[ figures ] %s profile: rms %.12f (requested %.12f), max |h(x+L)-h(x)| %.2e\n",
                c == &sin_c ? "sinusoid" : "self-affine", got, want, worst_period);
    EXPECT_NEAR(got, want, 1e-10 * want);
    EXPECT_NEAR(f.rms(), want, 1e-12 * want);
    EXPECT_LT(worst_period, 1e-9);
    EXPECT_NEAR(f.y0, 0.5 * (c->lattice->ny - 1) * std::sqrt(3.0) / 2.0, 1e-12);  // middle of the box
  }
}

// Power |c_n|^2 of the discrete Fourier transform of the sampled profile at wavenumber index n.
double power_at(const std::vector<double>& h, int n) {
  double re = 0, im = 0;
  const auto N = static_cast<double>(h.size());
  for (std::size_t s = 0; s < h.size(); ++s) {
    const double a = two_pi * n * static_cast<double>(s) / N;
    re += h[s] * std::cos(a);
    im -= h[s] * std::sin(a);
  }
  return (re * re + im * im) / (N * N);
}

TEST(Fault, SelfAffineSpectrumFollowsTheHurstExponent) {
  // Box 256 r0, wavelengths 4 to 256: modes n = 1..64. Power of a self-affine profile
  // P(k) ~ k^-(1 + 2H); fitted from the sampled profile's transform, not from the coefficients.
  for (const double H : {0.3, 0.8}) {
    const Config c = fault_lattice(256, 20, self_affine(H, 2.0, 4.0));
    const FaultProfile f = fault_profile(c);
    const std::vector<double> h = sampled(f, 1024);
    double sx = 0, sy = 0, sxx = 0, sxy = 0, outside = 0, inside = 0;
    int count = 0;
    for (int n = 1; n < 512; ++n) {
      const double P = power_at(h, n);
      if (n > 64) { outside += P; continue; }
      inside += P;
      const double lx = std::log(two_pi * n / 256.0), ly = std::log(P);
      sx += lx; sy += ly; sxx += lx * lx; sxy += lx * ly; ++count;
    }
    const double slope = (count * sxy - sx * sy) / (count * sxx - sx * sx);
    const double H_fit = -(slope + 1.0) / 2.0;
    std::printf("[ figures ] self-affine H = %.2f: spectral slope %.6f (expected %.6f), fitted H "
                "%.6f over %d wavenumbers; power beyond the band %.2e of the total\n",
                H, slope, -(1 + 2 * H), H_fit, count, outside / (inside + outside));
    EXPECT_NEAR(H_fit, H, 0.01);
    EXPECT_LT(outside, 1e-20 * inside);
  }
}

TEST(Fault, SameSeedSameProfileOtherSeedDiffers) {
  Config a = fault_lattice(128, 30, self_affine(0.7, 1.5, 4.0));
  Config b = a, other = a;
  other.seed = 2;
  const Model ma = build_model(a), mb = build_model(b), mo = build_model(other);
  const std::vector<double> ha = sampled(fault_profile(a), 512), hb = sampled(fault_profile(b), 512),
                            ho = sampled(fault_profile(other), 512);
  EXPECT_EQ(ha, hb);
  EXPECT_EQ(ma.particles.tags, mb.particles.tags);
  EXPECT_EQ(ma.bonds.i, mb.bonds.i);
  EXPECT_EQ(ma.bonds.j, mb.bonds.j);
  double diff = 0;
  for (std::size_t s = 0; s < ha.size(); ++s) diff += (ha[s] - ho[s]) * (ha[s] - ho[s]);
  diff = std::sqrt(diff / static_cast<double>(ha.size()));
  std::printf("[ figures ] rms difference of the profiles of seeds 1 and 2: %.3f (rms 1.5 each)\n", diff);
  // Independent random phases: the difference has rms sqrt(2) * 1.5 on average.
  EXPECT_GT(diff, 0.5 * 1.5);
  EXPECT_NE(ma.particles.tags, mo.particles.tags);
}

TEST(Fault, ScenarioKeysBuildTheFaultAndRefuseBadInput) {
  const std::string base = R"(
[lattice]
nx = 32
ny = 20
[boundary]
x = "periodic"
[fault]
profile = "sinusoids"
gouge_thickness = 2.0
[[fault.mode]]
amplitude = 1.5
wavelength = 16.0
)";
  const Config c = parse_scenario_string(base);
  ASSERT_TRUE(c.fault);
  ASSERT_EQ(c.fault->modes.size(), 1u);
  EXPECT_EQ(c.fault->modes[0].wavelength, 16.0);
  const Model m = build_model(c);
  expect_clean_split(m, fault_profile(c));
  EXPECT_FALSE(parse_scenario_string("[lattice]\n").fault);

  const auto scenario_error = [&](const std::string& text, const std::string& expected) {
    try {
      build_model(parse_scenario_string(text));
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::exception& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(expected), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
  };
  std::string bad = base;
  bad.replace(bad.find("16.0"), 4, "15.0");
  scenario_error(bad, "fault.mode[0].wavelength: the box length 32 must be a whole number");
  bad = base;
  bad.replace(bad.find("x = \"periodic\""), 14, "x = \"free\"");
  scenario_error(bad, "boundary.x = \"periodic\"");
  scenario_error(base + "[[fault.mode]]\nwavelength = 8.0\n", "fault.mode[1].amplitude: required key missing");
  scenario_error("[lattice]\n[boundary]\nx = \"periodic\"\n[fault]\nprofile = \"sinusoids\"\n",
                 "needs at least one [[fault.mode]]");
  scenario_error("[lattice]\n[boundary]\nx = \"periodic\"\n[fault]\nprofile = \"self-affine\"\n"
                 "min_wavelength = 20.0\n",
                 "fault.min_wavelength: no wavelength");
  scenario_error("[lattice]\n[boundary]\nx = \"periodic\"\n[fault]\nhurst = 1.5\n", "fault.hurst: must be");
}

// ---- bond-strength disorder ----------------------------------------------------------------------

std::vector<double> drawn_eps_c(const Model& m) {
  std::vector<double> eps;
  for (std::size_t q = 0; q < m.bonds.size(); ++q) eps.push_back(m.bonds.r_cut[q] / m.bonds.r0[q] - 1.0);
  std::sort(eps.begin(), eps.end());
  return eps;
}

// Kolmogorov-Smirnov statistic of sorted samples against the Weibull CDF 1 - exp(-(x/scale)^shape).
double ks_weibull(const std::vector<double>& sorted, double shape, double scale) {
  const auto n = static_cast<double>(sorted.size());
  double d = 0;
  for (std::size_t s = 0; s < sorted.size(); ++s) {
    const double F = 1.0 - std::exp(-std::pow(sorted[s] / scale, shape));
    d = std::max({d, F - static_cast<double>(s) / n, static_cast<double>(s + 1) / n - F});
  }
  return d;
}

TEST(BondDisorder, WeibullStrengthsPassKolmogorovSmirnovWithTheMeanKept) {
  const double eps_c = 0.02, shape = 3.0;
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = 60;
  c.lattice->ny = 60;
  c.boundary_x = c.boundary_y = Boundary::periodic;
  c.bond_eps_c = eps_c;
  c.bond_weibull_shape = shape;
  c.seed = 12345;
  const std::vector<double> eps = drawn_eps_c(build_model(c));
  const auto n = static_cast<double>(eps.size());
  ASSERT_EQ(eps.size(), 3u * 60 * 60);
  // Scale chosen so that the mean is eps_c: mean of Weibull(m, lambda) = lambda Gamma(1 + 1/m).
  const double g1 = std::tgamma(1 + 1 / shape), g2 = std::tgamma(1 + 2 / shape);
  const double scale = eps_c / g1;
  const double D = ks_weibull(eps, shape, scale);
  const double critical = 1.628 / std::sqrt(n);  // Kolmogorov, significance 1%
  // The other convention (scale = eps_c) and a 10% wrong shape must be rejected.
  const double D_scale = ks_weibull(eps, shape, eps_c), D_shape = ks_weibull(eps, 1.1 * shape, eps_c / std::tgamma(1 + 1 / (1.1 * shape)));
  double mean = 0;
  for (double e : eps) mean += e / n;
  const double sd = scale * std::sqrt(g2 - g1 * g1);
  std::printf("[ figures ] %zu bonds, Weibull m = 3, mean eps_c %.6f (target %.6f, standard error "
              "%.1e); KS D = %.5f, critical (1%%) %.5f; D against scale = eps_c %.4f, against m = 3.3 "
              "%.4f\n",
              eps.size(), mean, eps_c, sd / std::sqrt(n), D, critical, D_scale, D_shape);
  EXPECT_LT(D, critical);
  EXPECT_GT(D_scale, critical);
  EXPECT_GT(D_shape, critical);
  EXPECT_NEAR(mean, eps_c, 4 * sd / std::sqrt(n));
  EXPECT_GT(eps.front(), 0.0);

  // The draw is keyed by the seed and the pair: the same seed gives the same strengths.
  EXPECT_EQ(drawn_eps_c(build_model(c)), eps);
  c.seed = 54321;
  EXPECT_NE(drawn_eps_c(build_model(c)), eps);
}

TEST(BondDisorder, WeibullShapeNeedsEpsC) {
  EXPECT_THROW(parse_scenario_string("[lattice]\n[bond]\nweibull_shape = 3.0\n"), ScenarioError);
  const Config c = parse_scenario_string("[lattice]\n[bond]\neps_c = 0.05\nweibull_shape = 6.0\n");
  ASSERT_TRUE(c.bond_weibull_shape);
  EXPECT_EQ(*c.bond_weibull_shape, 6.0);
  const std::vector<double> eps = drawn_eps_c(build_model(c));
  EXPECT_GT(eps.back() - eps.front(), 0.01);  // disordered, not all 0.05
}

}  // namespace
}  // namespace lsm
