// The dem-compare experiment through the real command, on a small block: the DEM on its coarser
// packing reaches the lattice solid model's measured E and nu within 2% with a shear stiffness, and
// both models' fracture runs peak and then lose strength.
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
}

}  // namespace
}  // namespace lsm
