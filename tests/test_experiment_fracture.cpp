// The fracture experiment through the real `lsm` command: examples/fracture.toml at a small size.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <regex>
#include <sstream>
#include <vector>

#include "process_support.hpp"
#include "support.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;
using test::quote;
using test::read_text;
using test::run_lsm;
using test::json_number;
using test::read_columns;

class FractureExperiment : public test::TempDirTest {};

TEST_F(FractureExperiment, CompressedBlockPeaksThenLosesItsStrengthAsMostBondsBreak) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "fracture.toml";
  const fs::path out = dir() / "out";
  const auto t0 = std::chrono::steady_clock::now();
  const test::Result r = run_lsm(dir(), "run " + quote(example.string()) + " --out " + quote(out.string()) +
                                            " --set lattice.nx=20 --set lattice.ny=24"
                                            " --set output.snapshot_interval=0 --set output.progress=0");
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.code, 0) << r.err;

  const std::string json = read_text(out / "summary.json");
  EXPECT_NE(json.find("\"experiment\" : \"fracture\""), std::string::npos);
  const double peak = json_number(json, "peak_stress"), strain_peak = json_number(json, "strain_at_peak");
  const double before = json_number(json, "broken_bonds_before_peak");
  const double after = json_number(json, "broken_bonds_after_peak");
  const double total = json_number(json, "broken_bonds");

  const auto cols = read_columns(out / "series.csv", {"time", "strain_axial", "stress_axial", "broken_bonds"});
  const std::vector<double>&time = cols[0], &strain = cols[1], &stress = cols[2], &broken = cols[3];
  ASSERT_GT(stress.size(), 50u);
  const double series_peak = *std::max_element(stress.begin(), stress.end());
  const double final_stress = stress.back();
  // After the peak: the lowest stress, and the mean over the last quarter of the run (the broken
  // block is compacted between the plates and carries some load again by repulsion and friction).
  const auto at_peak = static_cast<std::size_t>(std::max_element(stress.begin(), stress.end()) - stress.begin());
  const double lowest_after = *std::min_element(stress.begin() + static_cast<std::ptrdiff_t>(at_peak), stress.end());
  double late_mean = 0;
  const std::size_t late = stress.size() * 3 / 4;
  for (std::size_t k = late; k < stress.size(); ++k) late_mean += stress[k] / static_cast<double>(stress.size() - late);

  // Initial modulus: secant at a third of the peak strain (past the ramp). The lattice's Young's
  // modulus is E = 2k/sqrt(3) in uniaxial stress; a block 20 wide is not a continuum: plates glued
  // to the ends hold the Poisson expansion (stiffer), free edges have missing bonds (softer), the
  // first weak bonds break: within 10% of E.
  std::size_t third = 0;
  while (third + 1 < strain.size() && strain[third] < strain_peak / 3) ++third;
  const double modulus = stress[third] / strain[third];
  // Strain is the plate's travel over the block's initial length: rate (t - ramp/2) after the ramp.
  const double rate = 4e-5, ramp = 50.0;
  double worst_strain = 0;
  for (std::size_t k = 0; k < time.size(); ++k)
    if (time[k] > ramp) worst_strain = std::max(worst_strain, std::abs(strain[k] - rate * (time[k] - 0.5 * ramp)));

  std::printf("[ figures ] fracture 20 x 24, Weibull m = 3, eps_c 0.02: peak stress %.5f at strain "
              "%.5f, lowest after it %.0f%% of peak, mean over the last quarter %.0f%%, final %.0f%% "
              "at strain %.5f; bonds broken %.0f before the peak, %.0f after (of %.0f); initial "
              "modulus %.4f (E = %.4f); run %.1f s\n",
              peak, strain_peak, 100 * lowest_after / peak, 100 * late_mean / peak,
              100 * final_stress / peak, strain.back(), before, after, total, modulus,
              test::lattice_E, seconds);
  EXPECT_LT(worst_strain, 1e-9);
  EXPECT_DOUBLE_EQ(peak, series_peak);
  EXPECT_GT(peak, 0);
  EXPECT_LT(lowest_after, 0.3 * peak);  // the block fails: a sudden loss of strength
  EXPECT_LT(late_mean, 0.7 * peak);      // and does not recover it
  EXPECT_LT(final_stress, peak);
  EXPECT_GT(strain.back(), 1.2 * strain_peak);
  EXPECT_GT(after, before);             // most bonds break after the peak
  EXPECT_EQ(before + after, total);
  EXPECT_EQ(broken.back(), total);
  EXPECT_NEAR(modulus / test::lattice_E, 1.0, 0.1);
  EXPECT_LT(seconds, 20.0);

  // plates.csv: one row per plate and sample; the held plate has zero velocity.
  const std::string plates = read_text(out / "plates.csv");
  EXPECT_EQ(plates.rfind("step,time,plate,x,y,vx,vy,fx,fy\n", 0), 0u);
  EXPECT_NE(plates.find(",top,"), std::string::npos);
  EXPECT_NE(plates.find(",bottom,"), std::string::npos);
}

// A run stopped at its checkpoint and resumed gives the figures of the uninterrupted run: the
// peak is recovered from series.csv, whose rows past the checkpoint are dropped.
TEST_F(FractureExperiment, ResumedRunGivesTheSameFigures) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "fracture.toml";
  const std::string small = " --set lattice.nx=16 --set lattice.ny=20 --set output.snapshot_interval=3000"
                            " --set output.progress=0 --set time.steps=8000";
  ASSERT_EQ(run_lsm(dir(), "run " + quote(example.string()) + " --out full" + small).code, 0);
  ASSERT_EQ(run_lsm(dir(), "run " + quote(example.string()) + " --out part" + small +
                               " --set output.checkpoint_interval=3000").code, 0);
  // Back to the checkpoint at step 6000, as if the run had been killed after it.
  const test::Result r = run_lsm(dir(), "resume part --steps 2000");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string full = read_text(dir() / "full" / "summary.json"), part = read_text(dir() / "part" / "summary.json");
  for (const char* key : {"peak_stress", "strain_at_peak", "broken_bonds_before_peak", "broken_bonds_after_peak",
                          "block_length", "strain_final"})
    EXPECT_EQ(json_number(part, key), json_number(full, key)) << key;
  // Byte for byte: the strain too, over the initial length the checkpoint keeps (made again from
  // the moved positions it differed in the last bits).
  EXPECT_EQ(read_text(dir() / "part" / "series.csv"), read_text(dir() / "full" / "series.csv"));
  // The snapshot at the checkpoint's step (6000) was written before it: kept, with its entry.
  EXPECT_EQ(read_text(dir() / "part" / "particles.pvd"), read_text(dir() / "full" / "particles.pvd"));
  for (const char* f : {"particles_000006000.vtu", "particles_000000000.vtu"})
    EXPECT_EQ(read_text(dir() / "part" / "snapshots" / f), read_text(dir() / "full" / "snapshots" / f)) << f;
}

// A file the disk refuses to hold (series.csv on /dev/full: "no space left") stops the run in one
// line naming it, and the run does not look complete (it said "cannot write to file", unnamed).
TEST_F(FractureExperiment, FullDiskNamesTheFileAndLeavesNoSummary) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "fracture.toml";
  fs::create_directories(dir() / "out");
  fs::create_symlink("/dev/full", dir() / "out" / "series.csv");
  const test::Result r = run_lsm(dir(), "run " + quote(example.string()) +
                                            " --out out --overwrite --set lattice.nx=12 --set lattice.ny=14"
                                            " --set output.snapshot_interval=0 --set output.progress=0");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(r.err, "lsm: error: cannot write 'out/series.csv': No space left on device\n");
  EXPECT_FALSE(fs::exists(dir() / "out" / "summary.json"));
}

// series.csv gives the step in use (EXPERIMENTS.md): with the adaptive step it is the step the
// energy account at the same step gives, it shrinks as the broken block's fragments speed up,
// and it never exceeds dt_max; the rows' times advance by at most dt_max a step.
TEST_F(FractureExperiment, SeriesGivesTheAdaptiveStepInUse) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "fracture.toml";
  const test::Result r = run_lsm(dir(), "run " + quote(example.string()) +
                                            " --out out --set lattice.nx=12 --set lattice.ny=14"
                                            " --set output.snapshot_interval=0 --set output.progress=0"
                                            " --set time.adaptive=true --set time.alpha=0.002"
                                            " --set output.energy_interval=50");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto s = read_columns(dir() / "out" / "series.csv", {"step", "time", "dt"});
  const auto e = read_columns(dir() / "out" / "energy.csv", {"step", "dt"});
  ASSERT_GT(s[0].size(), 100u);
  std::size_t matched = 0;
  double smallest = 1e300;
  for (std::size_t k = 0; k < s[0].size(); ++k) {
    EXPECT_LE(s[2][k], 0.2) << "step " << s[0][k];
    smallest = std::min(smallest, s[2][k]);
    for (std::size_t q = 0; q < e[0].size(); ++q) {
      if (e[0][q] != s[0][k]) continue;
      EXPECT_EQ(s[2][k], e[1][q]) << "step " << s[0][k];
      ++matched;
    }
    if (k > 0) {
      EXPECT_LE(s[1][k] - s[1][k - 1], 0.2 * (s[0][k] - s[0][k - 1]) * (1 + 1e-12));
    }
  }
  EXPECT_EQ(matched, s[0].size()) << "every series row has its energy row";
  EXPECT_LT(smallest, 0.1) << "the step shrank while the fragments flew";
}

// Confinement strengthens rock: the same block with its free sides held by a pressure peaks
// higher, and the side walls carry that pressure.
TEST_F(FractureExperiment, ConfiningPressureRaisesThePeakStress) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "fracture.toml";
  const std::string small = " --set lattice.nx=20 --set lattice.ny=24 --set time.steps=12000";
  double peak[2] = {0, 0};
  const double P = 0.004;
  for (int confined = 0; confined < 2; ++confined) {
    const std::string out = confined ? "confined" : "free";
    const test::Result r = run_lsm(dir(), "run " + quote(example.string()) + " -o " + out + small +
                                              (confined ? " --set fracture.confining_pressure=0.004" : ""));
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string json = read_text(dir() / out / "summary.json");
    peak[confined] = json_number(json, "peak_stress");
    EXPECT_LT(json_number(json, "energy_balance_error_max"), 1e-2);
    if (confined) {
      EXPECT_NE(read_text(dir() / out / "plates.csv").find(",left,"), std::string::npos);
    }
  }
  std::printf("[ figures ] fracture peak stress: free sides %.5f, confined at %.3g %.5f (ratio %.3f)\n",
              peak[0], P, peak[1], peak[1] / peak[0]);
  EXPECT_GT(peak[1], peak[0] + P);
}

}  // namespace
}  // namespace lsm
