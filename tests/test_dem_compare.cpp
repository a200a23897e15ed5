// The dem-compare experiment through the real command, on a small block: the DEM on its coarser
// packing reaches the lattice solid model's measured E and nu within 2% with a shear stiffness,
// its bond strength calibrated brings its fracture peak within the stated tolerance of the
// lattice's, both fracture runs peak and then lose strength, the crack-pattern figures are in
// their ranges, and both gouges shear with a friction below the grains' and most work as heat.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "process_support.hpp"

// A smaller block (about 400 lattice particles) than the example.
#define SMALL_SETS " --set packing.region=[0.0,0.0,16.0,20.0]"

namespace lsm {
namespace {

class DemCompare : public test::TempDirTest {};

TEST_F(DemCompare, CalibratedDemMatchesTheLatticeModuliOnFewerParticlesAndBothFracture) {
  const std::string example = (std::filesystem::path(LSM_SOURCE_DIR) / "examples" / "dem-compare.toml").string();
  const test::Result r = test::run_lsm(dir(), "run " + test::quote(example) + " -o out" + SMALL_SETS);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto out = dir() / "out";
  auto figure = [&](const char* run, const char* key) {
    return test::json_number(test::read_text(out / run / "summary.json"), key);
  };
  const double E_lsm = figure("lsm/elastic", "youngs_modulus"), nu_lsm = figure("lsm/elastic", "poisson_ratio");
  const double E_dem = figure("dem/elastic", "youngs_modulus"), nu_dem = figure("dem/elastic", "poisson_ratio");
  const double ks = test::json_number(test::read_text(out / "summary.json"), "ks");
  // Its own summary names what made it, as a run's does (the scenario as resolved among it).
  const std::string top_text = test::read_text(out / "summary.json");
  EXPECT_NE(top_text.find("\"provenance\""), std::string::npos);
  EXPECT_NE(top_text.find("\"git_commit\""), std::string::npos);
  EXPECT_NE(top_text.find("\"scenario\""), std::string::npos);
  // Its runs, made in code, name what made them and the scenario they were made from.
  for (const char* run : {"lsm/elastic", "lsm/fracture", "dem/elastic", "dem/fracture", "lsm/gouge", "dem/gouge"}) {
    const std::string text = test::read_text(out / run / "summary.json");
    EXPECT_NE(text.find("\"made_by\" : \"dem-compare: "), std::string::npos) << run;
    EXPECT_NE(text.find("\"made_from\""), std::string::npos) << run;
  }
  EXPECT_NE(test::read_text(out / "dem" / "fracture" / "summary.json").find("(kn "), std::string::npos);
  const double n_lsm = figure("lsm/fracture", "particles"), n_dem = figure("dem/fracture", "particles");
  const double peak_lsm = figure("lsm/fracture", "peak_stress"), end_lsm = figure("lsm/fracture", "stress_final");
  const double peak_dem = figure("dem/fracture", "peak_stress"), end_dem = figure("dem/fracture", "stress_final");
  std::printf("[ figures ] dem-compare: E lsm %.5f dem %.5f, nu lsm %.5f dem %.5f, ks %.5f, particles %.0f / %.0f, "
              "peak %.5g -> %.5g (lsm), %.5g -> %.5g (dem)\n",
              E_lsm, E_dem, nu_lsm, nu_dem, ks, n_lsm, n_dem, peak_lsm, end_lsm, peak_dem, end_dem);
  EXPECT_NEAR(E_dem / E_lsm, 1.0, 0.02);
  EXPECT_NEAR(nu_dem / nu_lsm, 1.0, 0.02);
  EXPECT_GT(ks, 0.0);
  EXPECT_LT(n_dem, n_lsm);
  // A peak followed by a stress drop: the last stress well below the peak.
  EXPECT_GT(peak_lsm, 0.0);
  EXPECT_GT(peak_dem, 0.0);
  EXPECT_LT(end_lsm, 0.8 * peak_lsm);
  EXPECT_LT(end_dem, 0.8 * peak_dem);

  // The bond strength: calibrated, not set; the sub-runs' own peaks agree within the tolerance.
  const std::string top = test::read_text(out / "summary.json");
  const double tolerance = test::json_number(top, "peak_tolerance");
  std::printf("[ figures ] dem-compare strength: bond %.5g (first guess kn eps_c %.5g), peak dem / lsm %.4f "
              "(tolerance %.2f)\n",
              test::json_number(top, "bond_tensile"), test::json_number(top, "bond_strength_first_guess"),
              peak_dem / peak_lsm, tolerance);
  EXPECT_NEAR(peak_dem / peak_lsm, 1.0, tolerance);
  EXPECT_EQ(test::json_number(top, "bond_shear"), test::json_number(top, "bond_tensile"));

  // Every run keeps its energy budget (the DEM fracture breaks bonds under compression, whose
  // pairs go on as contacts holding part of the bond's energy: not released; 4.1e-2 when it was).
  for (const char* run : {"lsm/elastic", "dem/elastic", "lsm/fracture", "dem/fracture", "lsm/gouge", "dem/gouge"}) {
    const double err = figure(run, "energy_balance_error_max");
    std::printf("[ figures ] dem-compare %s: energy balance error %.2e\n", run, err);
    EXPECT_LT(err, 1e-3) << run;
  }

  // Crack pattern: angles in [0, 90] degrees, a band holding a share of the broken bonds.
  for (const char* run : {"lsm/fracture", "dem/fracture"}) {
    const double angle = figure(run, "crack_bond_angle_mean"), band = figure(run, "crack_band_angle");
    const double share = figure(run, "crack_band_fraction");
    std::printf("[ figures ] dem-compare crack pattern %s: broken bonds %.1f deg from the load axis, band %.0f "
                "deg holding %.3f\n", run, angle, band, share);
    EXPECT_GE(angle, 0.0);
    EXPECT_LE(angle, 90.0);
    EXPECT_GE(band, 0.0);
    EXPECT_LE(band, 90.0);
    EXPECT_GT(share, 0.0);
    EXPECT_LE(share, 1.0);
  }

  // Gouge: a granular layer of frictional grains (mu 0.6) shears; the work done goes mostly to
  // heat (the rest stays as elastic and kinetic energy of a layer in steady motion).
  for (const char* run : {"lsm/gouge", "dem/gouge"}) {
    const double mu = figure(run, "friction_steady"), hw = figure(run, "heat_over_work");
    const double slip = figure(run, "slip_total");
    std::printf("[ figures ] dem-compare %s: friction %.4f, heat / work %.3f, slip %.3f, %.0f particles\n", run, mu,
                hw, slip, figure(run, "particles"));
    EXPECT_GT(mu, 0.05);
    EXPECT_LT(mu, 1.5);
    EXPECT_GT(hw, 0.5);
    EXPECT_LT(hw, 1.0);
    EXPECT_NEAR(slip, 8.0, 0.5);  // the blocks do not break: the layer takes the plate's travel
  }
  EXPECT_LT(figure("dem/gouge", "particles"), figure("lsm/gouge", "particles"));
}

}  // namespace
}  // namespace lsm
