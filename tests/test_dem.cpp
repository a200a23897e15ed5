// The Cundall-Strack comparison model (MODEL.md section 7): rotating discs, incremental shear
// springs capped by Coulomb friction, parallel bonds. Checks against closed-form mechanics.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "lsm/core/threads.hpp"
#include "lsm/energy/energy.hpp"
#include "lsm/output/checkpoint.hpp"
#include "lsm/scenario/scenario.hpp"
#include "support.hpp"

namespace lsm {
namespace {

constexpr double pi = std::numbers::pi;

// One disc (R = 1/2, m = 1) resting on the wall y = 0 under gravity g tilted by theta from the
// wall's normal: the slope runs along +x.
Config disc_on_slope(double theta, double mu, double g, double k) {
  Config c;
  c.model = "dem";
  c.dem.on = true;
  c.dem.kn = k;
  c.dem.ks = 0.5 * k;
  c.dem.mu = mu;
  const double gn = g * std::cos(theta);
  c.particles = {ParticleSpec{.x = 0.0, .y = 0.5 - gn / k, .radius = 0.5, .mass = 1.0}};
  c.walls = {WallSpec{.name = "slope", .point = {0, 0}, .normal = {0, 1}, .k = k}};
  c.gravity = {g * std::sin(theta), -gn};
  c.dt = 0.1;
  return c;
}

// Least-squares fit x(t) = x0 + v0 t + a t^2 / 2; returns a.
double fitted_acceleration(const std::vector<double>& t, const std::vector<double>& x) {
  double s[5] = {0, 0, 0, 0, 0}, b[3] = {0, 0, 0};
  for (std::size_t k = 0; k < t.size(); ++k) {
    double p = 1;
    for (int q = 0; q < 5; ++q) { s[q] += p; if (q < 3) b[q] += p * x[k]; p *= t[k]; }
  }
  // Normal equations for (x0, v0, c2), solved by Cramer's rule.
  const double m[3][3] = {{s[0], s[1], s[2]}, {s[1], s[2], s[3]}, {s[2], s[3], s[4]}};
  auto det = [](const double a[3][3]) {
    return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
           a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  };
  double m2[3][3];
  for (int r = 0; r < 3; ++r) for (int q = 0; q < 3; ++q) m2[r][q] = q == 2 ? b[r] : m[r][q];
  return 2.0 * det(m2) / det(m);
}

struct SlopeRun {
  double a = 0, heat = 0, slip = 0, spin_ratio = 0, balance = 0, normal = 0;
};

SlopeRun run_slope(double theta, double mu, int steps) {
  const double g = 1e-3, k = 10.0;
  Simulation sim = make_simulation(disc_on_slope(theta, mu, g, k));
  EnergyBalance bal;
  bal.update(sim.energy());
  std::vector<double> t, x;
  for (int n = 0; n < steps; ++n) {
    sim.step(n % 50 == 0);
    if (n % 50 == 0) bal.update(sim.energy());
    t.push_back(sim.time());
    x.push_back(sim.model().particles.x[0]);
  }
  const EnergySample e = sim.energy();
  bal.update(e);
  const ParticleStore& p = sim.model().particles;
  SlopeRun out;
  out.a = fitted_acceleration(t, x);
  out.heat = e.accounts.heat;
  const double d = p.y[0];  // arm of the contact: the centre's distance from the wall
  out.slip = (p.x[0] - 0.0) + d * p.theta[0];  // travel of the contact point (clockwise theta < 0 rolls)
  out.spin_ratio = e.kinetic_rotational / (e.kinetic - e.kinetic_rotational);
  out.balance = bal.max_corrected();
  out.normal = g * std::cos(theta);
  return out;
}

TEST(Dem, DiscRollsDownASlopeWithoutSlippingAtTwoThirdsGSinTheta) {
  const double theta = 30.0 * pi / 180.0, mu = 0.5;  // tan 30 = 0.58 < 3 mu: it rolls
  ASSERT_LT(std::tan(theta), 3 * mu);
  const SlopeRun r = run_slope(theta, mu, 4000);
  const double expected = 2.0 / 3.0 * 1e-3 * std::sin(theta);
  std::printf("[ figures ] rolling disc: acceleration %.6e, (2/3) g sin(theta) %.6e, ratio %.5f; "
              "K_rot / K_trans %.4f (1/2); heat %.2e, contact slip %.2e r0; balance error %.2e\n",
              r.a, expected, r.a / expected, r.spin_ratio, r.heat, r.slip, r.balance);
  EXPECT_NEAR(r.a / expected, 1.0, 0.01);
  EXPECT_NEAR(r.spin_ratio, 0.5, 0.01);
  EXPECT_LT(std::abs(r.slip), 1e-3);       // rolling: the contact point does not travel
  EXPECT_LT(r.heat, 1e-9);                 // and a held spring makes no heat
  EXPECT_LT(r.balance, 1e-3);
}

TEST(Dem, DiscSlidesWhenTheSlopeIsSteeperThanThreeMuAndTheHeatIsMuNTimesTheSlip) {
  const double theta = 30.0 * pi / 180.0, mu = 0.1;  // tan 30 > 3 mu: it slides while spinning up
  const SlopeRun r = run_slope(theta, mu, 4000);
  const double expected = 1e-3 * (std::sin(theta) - mu * std::cos(theta));
  const double heat = mu * 1.0 * r.normal * r.slip;  // mu N times the contact point's travel
  std::printf("[ figures ] sliding disc: acceleration %.6e, g (sin - mu cos) %.6e, ratio %.5f; "
              "heat %.6e, mu N slip %.6e, ratio %.5f; balance error %.2e\n",
              r.a, expected, r.a / expected, r.heat, heat, r.heat / heat, r.balance);
  EXPECT_NEAR(r.a / expected, 1.0, 0.01);
  EXPECT_NEAR(r.heat / heat, 1.0, 0.01);
  EXPECT_LT(r.balance, 1e-3);
}

}  // namespace
}  // namespace lsm

namespace lsm {
namespace {

// A periodic regular lattice of parallel bonds under a uniaxial cell strain: the affine state is
// in equilibrium (every site is a centre of inversion, so no disc turns), and its stresses give
// the 2D Poisson's ratio C12 / C11 = (kn - ks) / (3 kn + ks) of MODEL.md section 7.
TEST(Dem, TriangularLatticeWithShearSpringsHasPoissonRatioOfKnAndKs) {
  for (const double ks : {0.0, 0.25, 0.6, 1.0}) {
    Config c = test::periodic_lattice(12, 12);
    c.model = "dem";
    c.dem.on = true;
    c.dem.kn = 1.0;
    c.dem.ks = ks;
    const double eps = 1e-4;
    c.cell_strain = {eps, 0.0, 0.0};
    c.initial_velocity_rms = 1e-7;  // the affine state must hold while the discs move about it
    c.viscosity = 0.05;
    c.dt = 0.1;
    Simulation sim = make_simulation(c);
    for (int n = 0; n < 2000; ++n) sim.step();
    const auto s = sim.virial_stress(false);
    const double nu = s[1] / s[0], expected = (1.0 - ks) / (3.0 + ks);
    const double lambda = std::numbers::sqrt3 / 4 * (1.0 - ks), mu = std::numbers::sqrt3 / 4 * (1.0 + ks);
    const double c11 = lambda + 2 * mu;
    double spin = 0;
    for (double w : sim.model().particles.theta) spin = std::max(spin, std::abs(w));
    std::printf("[ figures ] DEM lattice ks/kn %.2f: nu %.6f, (kn - ks)/(3 kn + ks) %.6f, error %.2e; "
                "C11 %.6f (lambda + 2 mu %.6f); largest disc turn %.1e rad\n",
                ks, nu, expected, std::abs(nu - expected), s[0] / eps, c11, spin);
    EXPECT_NEAR(nu, expected, 0.01 * std::max(expected, 0.05));
    EXPECT_NEAR(s[0] / eps / c11, 1.0, 0.01);
  }
}

// A sheared unbonded packing between two plates (bottom driven, top under pressure), no viscosity:
// work of the drive and the load = kinetic (with spin) + springs + slip heat, to 1% over 10^5 steps.
TEST(Dem, ShearedGougeKeepsTheEnergyBudgetOver100kSteps) {
  Config c;
  c.model = "dem";
  c.dem.on = true;
  c.dem.kn = 1.0;
  c.dem.ks = 0.5;
  c.dem.mu = 0.5;
  const double w = 12.0, h = 8.0;
  c.packing = PackingConfig{.region = {0, 0, w, h}};
  c.lattice_bonds = false;
  c.boundary_x = Boundary::periodic;
  c.box = std::array<double, 4>{0, 0, w, h};
  c.plates = {PlateSpec{.name = "bottom", .region = {-1, -1, w + 1, 0.9}, .velocity = {0.01, 0}, .ramp_time = 200}};
  PlateSpec top{.name = "top", .region = {-1, h - 0.9, w + 1, h + 1}};
  top.pressure = 2e-3;
  top.normal = {{0, -1}};
  top.damping = 0.5;
  c.plates.push_back(top);
  c.dt = 0.2;
  Simulation sim = make_simulation(c);
  EnergyBalance bal;
  bal.update(sim.energy());
  const int steps = 100000;
  for (int n = 0; n < steps; ++n) {
    const bool sample = n % 1000 == 0;
    sim.step(sample);
    if (sample) bal.update(sim.energy());
  }
  const EnergySample e = sim.energy();
  bal.update(e);
  std::printf("[ figures ] DEM gouge: %zu particles, %d steps, work %.4e, heat %.4e, viscous %.3e, "
              "kinetic %.3e (spin %.3e), elastic %.3e; balance error max %.2e (raw %.2e)\n",
              sim.model().particles.size(), steps, e.accounts.work, e.accounts.heat, e.accounts.viscous,
              e.kinetic, e.kinetic_rotational, e.elastic, bal.max_corrected(), bal.max_raw());
  EXPECT_GT(e.accounts.heat, 0.3 * e.accounts.work);  // sliding grains turn most of the work into heat
  EXPECT_LT(bal.max_corrected(), 0.01);
}

}  // namespace
}  // namespace lsm

namespace lsm {
namespace {

// A checkpoint keeps the spin, the orientations, the shear springs and the parallel bonds' state:
// a DEM run resumed from one steps on bit for bit as the one that never stopped.
TEST(Dem, CheckpointResumesSpinShearSpringsAndBondsExactly) {
  Config c;
  c.model = "dem";
  c.dem.on = true;
  c.dem.ks = 0.4;
  c.dem.mu = 0.3;
  c.dem.tensile = 2e-3;
  c.packing = PackingConfig{.region = {0, 0, 10, 10}};
  c.initial_velocity_rms = 0.02;
  Simulation a = make_simulation(c);
  for (int n = 0; n < 300; ++n) a.step();
  const RunProgress none;  // (RunProgress{} would copy-initialise its EnergyBalance)
  Checkpoint cp = decode_checkpoint(encode_checkpoint("", a, none), "test");
  Simulation& b = *cp.sim;
  for (int n = 0; n < 300; ++n) { a.step(); b.step(); }
  const auto& pa = a.model().particles;
  const auto& pb = b.model().particles;
  double spin = 0;
  for (std::size_t k = 0; k < pa.size(); ++k) {
    ASSERT_EQ(pa.x[k], pb.x[k]);
    ASSERT_EQ(pa.omega[k], pb.omega[k]);
    ASSERT_EQ(pa.theta[k], pb.theta[k]);
    spin = std::max(spin, std::abs(pa.omega[k]));
  }
  EXPECT_GT(spin, 0.0);
  EXPECT_EQ(a.broken_bonds(), b.broken_bonds());
  EXPECT_EQ(a.model().dem.bonds.size(), a.model().bonds.size());
  EXPECT_EQ(a.energy().total(), b.energy().total());
  std::printf("[ figures ] DEM checkpoint: %zu particles, %lld bonds broken, largest spin %.3e; resumed run identical\n",
              pa.size(), static_cast<long long>(a.broken_bonds()), spin);
}

// The DEM's bond and contact passes (parallel bonds' shear and bending, the contacts' shear
// springs) run on the threads: each bond's and pair's part made apart, then added in bond and pair
// order. A bonded block sheared by a pressed plate over a moving frictional floor, its bonds
// breaking into contacts whose springs slip: 1, 2 and 3 threads end in the same bits (positions,
// velocities, forces, spins, angles, the springs' forces, energy accounts).
TEST(Dem, ThreadCountDoesNotChangeTheBits) {
  if (!threads_available()) GTEST_SKIP() << "built without OpenMP: one thread only";
  const Config c = parse_scenario_string(R"(
model = "dem"
seed = 3
[lattice]
nx = 96
ny = 48
origin = [0.0, 0.5]
[boundary]
x = "periodic"
[dem]
kn = 1.0
ks = 0.5
mu = 0.5
tensile = 0.02
[bond]
weibull_shape = 3.0
eps_c = 0.02
[viscosity]
nu = 0.01
[gravity]
g = [0.0, -0.001]
[time]
dt = 0.2
adaptive = true
[[plate]]
name = "top"
region = [-1.0, 40.0, 97.0, 43.0]
velocity = [0.05, 0.0]
ramp_time = 5.0
pressure = 0.01
normal = [0.0, -1.0]
[[wall]]
name = "floor"
point = [0.0, 0.0]
normal = [0.0, 1.0]
k = 1.0
mu_s = 0.5
mu_d = 0.5
velocity = [-0.02, 0.0]
)");
  auto run = [&](int threads) {
    set_threads(threads);
    Simulation sim = make_simulation(c);
    std::string bytes;
    for (int n = 1; n <= 400; ++n) {
      sim.step(n % 50 == 0);
      if (n % 50 == 0) {  // (the energy's passes run on the threads too)
        const EnergySample e = sim.energy();
        const double u[] = {e.kinetic, e.elastic, e.kinetic_rotational};
        bytes.append(reinterpret_cast<const char*>(u), sizeof u);
      }
    }
    set_threads(1);
    bytes += test::state_bytes(sim);
    const ParticleStore& p = sim.model().particles;
    for (const auto* v : {&p.omega, &p.theta, &p.torque})
      bytes.append(reinterpret_cast<const char*>(v->data()), v->size() * sizeof(double));
    return std::make_pair(bytes, sim.broken_bonds());
  };
  const auto one = run(1);
  EXPECT_GT(one.second, 0);  // bonds broke, and their contacts' springs took over
  for (const int threads : {2, 3}) {
    const auto more = run(threads);
    EXPECT_EQ(more.second, one.second) << threads << " threads";
    EXPECT_TRUE(more.first == one.first) << threads << " threads: the state differs";
  }
  std::printf("[ figures ] DEM on 1, 2, 3 threads: %lld bonds broken in 400 steps, states identical\n",
              static_cast<long long>(one.second));
}

}  // namespace
}  // namespace lsm

#include "lsm/dem/calibrate.hpp"

namespace lsm {
namespace {

// Calibration on a coarse random packing (radii 0.8-1.2, ~240 discs): a Poisson's ratio below what
// central springs give needs ks > 0, and the elastic experiment run with the parameters found must
// give both targets within 2%.
TEST(Dem, CalibrationOnACoarseRandomPackingReachesItsTargetsWithShearStiffness) {
  Config c;
  c.packing = PackingConfig{.region = {0, 0, 30, 30}, .radius = {0.8, 1.2}};
  c.experiment = "elastic";
  c.viscosity = 0.05;
  c.dt = 0.2;
  c.steps = 2500;
  c.series_interval = 20;
  const CalibrationTargets targets{.youngs_modulus = 0.8, .poisson_ratio = 0.2, .tensile_strength = {}};
  const auto work = std::filesystem::temp_directory_path() / "lsm_test_calibrate";
  const CalibrationResult r = calibrate_dem(c, targets, work, false);
  std::filesystem::remove_all(work);
  std::printf("[ figures ] DEM calibration (coarse random packing): kn %.5f, ks %.5f (ks/kn %.4f), %d runs; "
              "E %.5f (target 0.8, %+.2f%%), nu %.5f (target 0.2, %+.2f%%)\n",
              r.kn, r.ks, r.ks / r.kn, r.runs, r.youngs_modulus, 100 * (r.youngs_modulus / 0.8 - 1),
              r.poisson_ratio, 100 * (r.poisson_ratio / 0.2 - 1));
  EXPECT_GT(r.ks, 0.05 * r.kn);
  EXPECT_NEAR(r.youngs_modulus / 0.8, 1.0, 0.02);
  EXPECT_NEAR(r.poisson_ratio / 0.2, 1.0, 0.02);
}

}  // namespace
}  // namespace lsm

#include "process_support.hpp"

namespace lsm {
namespace {

// `lsm calibrate` on the example's coarse packing: the printed reached values are within 2% of the
// targets, the [dem] table has ks > 0, and a target nu the packing cannot reach is one clear error.
TEST(Dem, CalibrateCommandPrintsParametersAndReachedValues) {
  const auto dir = std::filesystem::temp_directory_path() / "lsm_test_calibrate_cli";
  std::filesystem::create_directories(dir);
  const std::string example = (std::filesystem::path(LSM_SOURCE_DIR) / "examples" / "dem_calibrate.toml").string();
  const test::Result r = test::run_lsm(dir, "calibrate " + test::quote(example) +
                                                " --target-E 0.8 --target-nu 0.2 --target-tensile 1e-3");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string reached = r.out.substr(std::min(r.out.size(), r.out.find("reached E")));
  auto after = [&](const std::string& key) {  // in the closing line and the [dem] table
    const auto at = reached.find(key);
    EXPECT_NE(at, std::string::npos) << key << " in " << r.out;
    return at == std::string::npos ? NAN : std::stod(reached.substr(at + key.size()));
  };
  const double E = after("reached E "), nu = after(", nu "), tensile = after("tensile strength "), ks = after("ks = ");
  std::printf("[ figures ] lsm calibrate: E %.5f, nu %.5f, tensile strength %.6f, ks %.4f\n", E, nu, tensile, ks);
  EXPECT_NEAR(E / 0.8, 1.0, 0.02);
  EXPECT_NEAR(nu / 0.2, 1.0, 0.02);
  EXPECT_NEAR(tensile / 1e-3, 1.0, 0.02);
  EXPECT_GT(ks, 0.0);
  const test::Result bad = test::run_lsm(dir, "calibrate " + test::quote(example) + " --target-E 0.8 --target-nu 0.6");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("above"), std::string::npos) << bad.err;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace lsm
