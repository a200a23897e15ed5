// Isotropy of fracture strength (issue 6): the fracture experiment's peak stress with the load at
// several angles to the lattice, averaged over seeds, with the scenario's grains and without them.
//
//   bench_isotropy [--scenario FILE] [--angles 0,15,30] [--seeds 5] [--out DIR] [--set key=value]...
//
// FILE defaults to examples/fracture_grains.toml (a lattice cut to a rectangle, lattice.region, so
// the plates are flat at any angle). Each run is the scenario with seed = 1..N and lattice.angle =
// each angle, once as given and once with its [grains] table removed (the plain lattice). Prints
// every run's peak stress and wall time, the mean per angle, and the spread of the means,
// (max - min) / mean over the angles. The full sweep is not part of the test suite (30 runs of
// a few seconds); tests/test_grains.cpp runs a reduced one.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "lsm/run/runner.hpp"
#include "lsm/scenario/scenario.hpp"

namespace {

double summary_number(const std::filesystem::path& file, const std::string& key) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  const std::string s = text.str();
  std::smatch m;
  if (!std::regex_search(s, m, std::regex("\"" + key + "\"\\s*:\\s*([-+0-9.eE]+)"))) return NAN;
  return std::stod(m[1].str());
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario = std::string(LSM_SOURCE_DIR_BENCH) + "/examples/fracture_grains.toml";
  std::vector<double> angles{0, 15, 30};
  int seeds = 5;
  std::filesystem::path out = std::filesystem::temp_directory_path() / "lsm_isotropy";
  std::vector<std::string> sets;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    auto next = [&] { return a + 1 < argc ? std::string(argv[++a]) : std::string(); };
    if (arg == "--scenario") scenario = next();
    else if (arg == "--seeds") seeds = std::stoi(next());
    else if (arg == "--out") out = next();
    else if (arg == "--set") sets.push_back(next());
    else if (arg == "--angles") {
      angles.clear();
      std::stringstream list(next());
      for (std::string v; std::getline(list, v, ',');) angles.push_back(std::stod(v));
    } else {
      std::fprintf(stderr, "usage: bench_isotropy [--scenario FILE] [--angles 0,15,30] [--seeds N] [--out DIR] [--set key=value]...\n");
      return 2;
    }
  }
  std::printf("scenario %s, %d seeds per angle\n", scenario.c_str(), seeds);
  for (const bool grains : {true, false}) {
    std::vector<double> means;
    double total_seconds = 0, slowest = 0;
    for (const double angle : angles) {
      double sum = 0;
      for (int seed = 1; seed <= seeds; ++seed) {
        std::vector<std::string> o = sets;
        o.push_back("seed=" + std::to_string(seed));
        o.push_back("lattice.angle=" + std::to_string(angle));
        o.push_back("output.progress=0");
        o.push_back("output.snapshot_interval=0");
        lsm::Config c = lsm::load_scenario(scenario, o);
        if (!grains) {
          c.grains.reset();
          c.resolved_toml.clear();
        }
        lsm::RunOptions ro;
        ro.out_dir = out / (std::string(grains ? "grains" : "plain") + "_" + std::to_string(static_cast<int>(angle)) +
                            "_" + std::to_string(seed));
        ro.overwrite = true;
        const auto t0 = std::chrono::steady_clock::now();
        if (lsm::run_scenario(c, ro) != lsm::exit_ok) return 1;
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double peak = std::abs(summary_number(ro.out_dir / "summary.json", "peak_stress"));
        total_seconds += seconds;
        slowest = std::max(slowest, seconds);
        sum += peak;
        std::printf("  %-6s angle %4.1f seed %d: peak stress %.5g (%.1f s)\n", grains ? "grains" : "plain", angle, seed,
                    peak, seconds);
      }
      means.push_back(sum / seeds);
    }
    double lo = INFINITY, hi = -INFINITY, mean = 0;
    for (double m : means) lo = std::min(lo, m), hi = std::max(hi, m), mean += m / static_cast<double>(means.size());
    std::printf("[ figures ] isotropy %s: mean peak stress per angle", grains ? "with grains" : "plain lattice");
    for (std::size_t k = 0; k < angles.size(); ++k) std::printf(" %g deg %.5g", angles[k], means[k]);
    std::printf("; spread (max - min) / mean %.1f%%; runs %.1f s in all, slowest %.1f s\n", 100 * (hi - lo) / mean,
                total_seconds, slowest);
  }
  return 0;
}
