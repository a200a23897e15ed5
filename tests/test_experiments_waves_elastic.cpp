// The waves and elastic experiments run through the real `lsm run` on their example scenarios;
// their figures in summary.json are held to MODEL.md section 8.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <regex>
#include <sstream>

#include "process_support.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;
using test::json_number;
using test::quote;
using test::read_text;
using test::run_lsm;

bool has_key(const std::string& json, const std::string& key) {
  return json.find("\"" + key + "\"") != std::string::npos;
}

std::string example(const std::string& name) {
  return (fs::path(LSM_SOURCE_DIR) / "examples" / (name + ".toml")).string();
}

const double lattice_E = 2.0 / std::sqrt(3.0), lattice_nu = 1.0 / 3.0;
const double wave_p = std::sqrt(9.0 / 8.0), wave_s = std::sqrt(3.0 / 8.0);

class Experiments : public test::TempDirTest {};

TEST_F(Experiments, WavesMeasureThePAndSSpeedsOfTheLattice) {
  const auto r = run_lsm(dir(), "run " + quote(example("waves")) + " --out out");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double p = json_number(json, "p_wave_speed"), s = json_number(json, "s_wave_speed");
  std::printf("[ figures ] waves: P %.5f (ratio %.5f), S %.5f (ratio %.5f), %.2f s\n", p,
              json_number(json, "p_wave_ratio"), s, json_number(json, "s_wave_ratio"),
              json_number(json, "wall_seconds"));
  EXPECT_NEAR(p / wave_p, 1.0, 0.02);
  EXPECT_NEAR(s / wave_s, 1.0, 0.02);
  EXPECT_NEAR(json_number(json, "p_wave_speed_theory"), wave_p, 1e-12);
  EXPECT_NEAR(json_number(json, "s_wave_speed_theory"), wave_s, 1e-12);
  EXPECT_NEAR(json_number(json, "p_wave_ratio"), p / wave_p, 1e-12);
  EXPECT_NEAR(json_number(json, "s_wave_ratio"), s / wave_s, 1e-12);
  EXPECT_TRUE(std::regex_search(json, std::regex("\"experiment\"\\s*:\\s*\"waves\"")));
  EXPECT_TRUE(has_key(json, "receivers"));
  EXPECT_TRUE(has_key(json, "receiver_distances"));
  // The seismograms: a time column and vx, vy per receiver, one row per step and the start.
  const std::string csv = read_text(dir() / "out" / "seismograms.csv");
  EXPECT_EQ(csv.rfind("time,r0_vx,r0_vy,r1_vx,r1_vy,", 0), 0u) << csv.substr(0, 80);
  const auto rows = std::count(csv.begin(), csv.end(), '\n');
  EXPECT_EQ(rows, 1 + 1 + static_cast<long>(json_number(json, "steps")));
}

TEST_F(Experiments, WavesRefuseARunTooShortForTheFarthestReceiver) {
  const auto r = run_lsm(dir(), "run " + quote(example("waves")) + " --out out --set time.steps=200");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("time.steps"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir() / "out" / "summary.json"));
}

TEST_F(Experiments, ElasticMeasuresYoungsModulusAndPoissonRatioOfTheLattice) {
  const auto r = run_lsm(dir(), "run " + quote(example("elastic")) + " --out out");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double E = json_number(json, "youngs_modulus"), nu = json_number(json, "poisson_ratio");
  std::printf("[ figures ] elastic: E %.5f (ratio %.5f), nu %.5f (ratio %.5f), %.2f s\n", E,
              E / lattice_E, nu, nu / lattice_nu, json_number(json, "wall_seconds"));
  EXPECT_NEAR(E / lattice_E, 1.0, 0.01);
  EXPECT_NEAR(nu / lattice_nu, 1.0, 0.01);
  EXPECT_NEAR(json_number(json, "youngs_modulus_theory"), lattice_E, 1e-12);
  EXPECT_NEAR(json_number(json, "poisson_ratio_theory"), lattice_nu, 1e-12);
  // The loading reached the strain asked for, at small strain, and the stress follows it.
  const double strain = json_number(json, "strain_axial_final");
  EXPECT_GT(strain, 0.8e-3);
  EXPECT_LT(strain, 1.0e-3);
  EXPECT_NEAR(json_number(json, "block_width"), 120.0, 1e-9);
  const std::string csv = read_text(dir() / "out" / "series.csv");
  EXPECT_EQ(csv.rfind("step,time,strain_axial,strain_lateral,stress_axial,dt\n", 0), 0u)
      << csv.substr(0, 80);
}

// A block that is not a regular lattice: listed particles, jittered off the lattice sites, with
// their radii shrunk so that none overlaps, and bonds at their initial lengths. The experiment
// measures E and nu and gives no theory figures.
TEST_F(Experiments, ElasticOnAnIrregularBlockPrintsItsMeasuredModuli) {
  std::mt19937_64 rng(3);
  auto jitter = [&] { return 0.06 * (static_cast<double>(rng() >> 11) * 0x1.0p-53 - 0.5); };
  const int nx = 40, ny = 40;
  std::vector<std::array<double, 2>> xy;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      xy.push_back({i + 0.5 * (j % 2) + jitter(), j * std::sqrt(3.0) / 2.0 + jitter()});
  std::ostringstream toml;
  toml << "name = \"irregular\"\n[experiment]\ntype = \"elastic\"\n[viscosity]\nnu = 0.05\n"
          "[time]\ndt = 0.2\nsteps = 1500\n[output]\nseries_interval = 20\n"
          "[bond]\nlattice = false\n";
  for (const auto& p : xy)
    toml << "[[particle]]\nx = " << p[0] << "\ny = " << p[1] << "\nradius = 0.46\n";
  for (std::size_t a = 0; a < xy.size(); ++a)
    for (std::size_t b = a + 1; b < xy.size() && b < a + 2 * nx + 2; ++b)
      if (std::hypot(xy[b][0] - xy[a][0], xy[b][1] - xy[a][1]) < 1.2)
        toml << "[[bond.pair]]\ni = " << a << "\nj = " << b << "\n";
  test::write_text(dir() / "irregular.toml", toml.str());
  const auto r = run_lsm(dir(), "run irregular.toml --out out");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double E = json_number(json, "youngs_modulus"), nu = json_number(json, "poisson_ratio");
  std::printf("[ figures ] elastic, irregular block: E %.5f, nu %.5f\n", E, nu);
  EXPECT_NE(r.out.find("Young's modulus"), std::string::npos) << r.out;
  // A slightly disordered network of the same bonds: close to the lattice, not equal to it.
  EXPECT_GT(E, 0.8 * lattice_E);
  EXPECT_LT(E, 1.05 * lattice_E);
  EXPECT_GT(nu, 0.25);
  EXPECT_LT(nu, 0.40);
  EXPECT_FALSE(has_key(json, "youngs_modulus_theory"));
  EXPECT_FALSE(has_key(json, "poisson_ratio_theory"));
}

// A resumed run reads its traces back: the figures equal those of the uninterrupted run.
TEST_F(Experiments, ResumedRunsGiveTheSameFigures) {
  for (const std::string name : {"waves", "elastic"}) {
    const std::string every = name == "waves" ? "1000" : "3000";
    const auto r = run_lsm(dir(), "run " + quote(example(name)) + " --out " + name +
                                      " --set output.checkpoint_interval=" + every);
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string full = read_text(dir() / name / "summary.json");
    const auto again = run_lsm(dir(), "resume " + name);  // from the last checkpoint
    ASSERT_EQ(again.code, 0) << again.err;
    const std::string resumed = read_text(dir() / name / "summary.json");
    for (const char* key : {"p_wave_speed", "s_wave_speed", "youngs_modulus", "poisson_ratio"}) {
      if (!has_key(full, key)) continue;
      EXPECT_EQ(json_number(full, key), json_number(resumed, key)) << name << " " << key;
    }
  }
}

}  // namespace
}  // namespace lsm
