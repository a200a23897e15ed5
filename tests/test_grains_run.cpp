// grains.csv through the real `lsm` command: examples/fracture_grains.toml at a small size. One
// row per grain and sample, sizes adding up to the particles, the rotation starting at 0, broken
// grains in the summary as in the last sample, and a resumed run writing the same file.
#include <gtest/gtest.h>

#include <cstdio>
#include <cmath>
#include <map>
#include <regex>
#include <sstream>
#include <vector>

#include "lsm/run/runner.hpp"
#include "lsm/scenario/scenario.hpp"
#include "process_support.hpp"
#include "support.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;
using test::quote;
using test::read_text;
using test::run_lsm;

class GrainsRun : public test::TempDirTest {};

double json_number(const std::string& json, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + key + "\"\\s*:\\s*([-+0-9.eE]+)"))) {
    ADD_FAILURE() << "summary.json has no number " << key;
    return NAN;
  }
  return std::stod(m[1].str());
}

std::vector<std::vector<double>> rows_of(const std::string& csv, std::string& header) {
  std::istringstream in(csv);
  std::getline(in, header);
  std::vector<std::vector<double>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<double> cells;
    std::stringstream s(line);
    for (std::string cell; std::getline(s, cell, ',');) cells.push_back(std::stod(cell));
    rows.push_back(cells);
  }
  return rows;
}

TEST_F(GrainsRun, GrainsCsvFollowsEveryGrainAndResumesToTheSameFile) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "fracture_grains.toml";
  const std::string small = " --set lattice.region=[0.0,0.0,20.0,24.0] --set lattice.angle=15.0"
                            " --set output.snapshot_interval=0 --set output.progress=0 --set time.steps=8000"
                            " --set output.series_interval=500";
  ASSERT_EQ(run_lsm(dir(), "run " + quote(example.string()) + " --out full" + small).code, 0);
  ASSERT_EQ(run_lsm(dir(), "run " + quote(example.string()) + " --out part" + small +
                               " --set output.checkpoint_interval=3000").code, 0);
  const test::Result r = run_lsm(dir(), "resume part --steps 2000");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string full = read_text(dir() / "full" / "grains.csv");
  EXPECT_TRUE(test::same_file(dir() / "part" / "grains.csv", dir() / "full" / "grains.csv"));

  std::string header;
  const auto rows = rows_of(full, header);
  EXPECT_EQ(header, "step,time,grain,size,x,y,angle,angular_velocity,pieces");
  const std::string json = read_text(dir() / "full" / "summary.json");
  const auto grains = static_cast<std::size_t>(json_number(json, "grains"));
  const double particles = json_number(json, "particles");
  std::map<double, std::vector<const std::vector<double>*>> by_step;
  for (const auto& row : rows) by_step[row[0]].push_back(&row);
  ASSERT_EQ(by_step.size(), 8000u / 500u + 1);
  for (const auto& [step, sample] : by_step) {
    ASSERT_EQ(sample.size(), grains) << "step " << step;
    double total = 0;
    for (const auto* row : sample) {
      total += (*row)[3];
      EXPECT_GE((*row)[8], 1.0);
      if (step == 0) {
        EXPECT_EQ((*row)[6], 0.0);  // no rotation at the start
        EXPECT_EQ((*row)[8], 1.0);  // every grain whole
      }
    }
    EXPECT_EQ(total, particles);
  }
  int broken = 0;
  double turned = 0;
  for (const auto* row : by_step.rbegin()->second) broken += (*row)[8] > 1, turned = std::max(turned, std::abs((*row)[6]));
  EXPECT_EQ(json_number(json, "grains_broken"), broken);
  EXPECT_DOUBLE_EQ(json_number(json, "grain_rotation_max"), turned);
  // The rotation's rms over the grains of two or more particles (a lone particle does not rotate).
  double several = 0, turned2 = 0;
  for (const auto* row : by_step.rbegin()->second)
    if ((*row)[3] >= 2) ++several, turned2 += (*row)[6] * (*row)[6];
  EXPECT_EQ(json_number(json, "grains_of_several"), several);
  ASSERT_GT(several, 0);
  EXPECT_NEAR(json_number(json, "grain_rotation_rms"), std::sqrt(turned2 / several), 1e-12);
  std::printf("[ figures ] fracture with grains, 20 x 24 at 15 degrees: %zu grains, %d broken apart, "
              "largest rotation %.3g rad, peak stress %.4g\n",
              grains, broken, turned, json_number(json, "peak_stress"));
}


// Peak strength against the load's direction at test size (20 x 24, 8000 steps): grains on the
// random lattice (examples/fracture_random_grains.toml, the packing turned by packing.angle), seeds
// 1-3, have mean peaks at 0 and 30 degrees within 25% of each other (measured 15%: at this size one
// run scatters by about 11%, so a band closer than that would test the seeds); grains on the regular
// lattice (fracture_grains.toml) are over twice as strong at 30 degrees as at 0 (the bonds' three
// directions; at 30 the stress still rises at the end, so the ratio is a lower bound), so the band
// tells the two apart. The full sweep: bench_isotropy (README).
TEST_F(GrainsRun, GrainsOnTheRandomLatticeAreAsStrongAtZeroAndThirtyDegreesAndOnTheRegularOneNot) {
  auto peak = [&](const std::string& example, const std::vector<std::string>& sets, const std::string& name) {
    std::vector<std::string> o = sets;
    for (const char* s : {"time.steps=8000", "output.progress=0", "output.snapshot_interval=0",
                          "output.series_interval=100", "output.energy_interval=1000"})
      o.push_back(s);
    const Config c = load_scenario((fs::path(LSM_SOURCE_DIR) / "examples" / example).string(), o);
    RunOptions ro;
    ro.out_dir = dir() / name;
    EXPECT_EQ(run_scenario(c, ro), exit_ok);
    return test::json_number(read_text(ro.out_dir / "summary.json"), "peak_stress");
  };
  double random[2] = {0, 0};
  for (int seed = 1; seed <= 3; ++seed)
    for (int a = 0; a < 2; ++a)
      random[a] += peak("fracture_random_grains.toml",
                        {"packing.region=[0.0,0.0,20.0,24.0]", "packing.angle=" + std::to_string(30 * a),
                         "seed=" + std::to_string(seed)},
                        "random_" + std::to_string(a) + "_" + std::to_string(seed)) / 3.0;
  double lattice[2];
  for (int a = 0; a < 2; ++a)
    lattice[a] = peak("fracture_grains.toml", {"lattice.region=[0.0,0.0,20.0,24.0]", "lattice.angle=" + std::to_string(30 * a)},
                      "lattice_" + std::to_string(a));
  const double random_spread = std::abs(random[1] - random[0]) / (0.5 * (random[0] + random[1]));
  std::printf("[ figures ] peak stress with grains, 20 x 24, at 0 / 30 degrees: random lattice (mean of seeds 1-3) %.4g / "
              "%.4g (differ by %.1f%%), regular lattice %.4g / %.4g (ratio %.2f)\n",
              random[0], random[1], 100 * random_spread, lattice[0], lattice[1], lattice[1] / lattice[0]);
  EXPECT_LT(random_spread, 0.25);
  EXPECT_GT(lattice[1] / lattice[0], 1.5);
}

}  // namespace
}  // namespace lsm
