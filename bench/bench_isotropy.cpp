// Isotropy of fracture strength (issue 6): the fracture experiment's peak stress with the load at
// several angles to the specimen, over seeds, with the scenario's grains and without them.
//
//   bench_isotropy [--scenario FILE] [--angles 0,15,30] [--seeds 5] [--load compression|tension]
//                  [--only grains|plain] [--assert-below PCT] [--out DIR] [--set key=value]...
//
// FILE defaults to examples/fracture_grains.toml (a lattice cut to a rectangle, lattice.region, so
// the plates are flat at any angle). Each run is the scenario with seed = 1..N and the specimen
// turned by each angle: lattice.angle for a [lattice], packing.angle for a [packing] (the same
// packing per seed, cut at each angle from a larger one); once as given and once with its [grains]
// table removed (the plain specimen). --load tension pulls instead (the strain rate's sign turned).
// Prints every run's peak stress and wall time, then per angle the mean and its standard error
// over the seeds, and the anisotropy (max - min) / mean of the angle means with its standard error
// sqrt(se_max^2 + se_min^2) / mean (the seed-to-seed scatter). Even an isotropic specimen shows a
// range of means from the scatter alone: it is printed as the noise floor, the range k means of
// standard error se exceed with probability 5% (the studentized range q(0.95; k) se, se pooled),
// and the anisotropy is called real only above it. --assert-below PCT exits 1 unless the anisotropy
// with grains, and its noise floor, are below PCT percent (the long-label ctests
// isotropy_random_grains_* run it; cmake -DLSM_LONG_TESTS=ON registers them).
#include <algorithm>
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

#include <CLI/CLI.hpp>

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

struct MeanError {
  double mean = 0, error = 0;  // mean and its standard error (sample deviation / sqrt n)
};

MeanError mean_error(const std::vector<double>& v) {
  MeanError r;
  for (double x : v) r.mean += x / static_cast<double>(v.size());
  if (v.size() < 2) return r;
  double ss = 0;
  for (double x : v) ss += (x - r.mean) * (x - r.mean);
  r.error = std::sqrt(ss / static_cast<double>(v.size() - 1) / static_cast<double>(v.size()));
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario = std::string(LSM_SOURCE_DIR_BENCH) + "/examples/fracture_grains.toml";
  std::vector<double> angles{0, 15, 30};
  int seeds = 5;
  std::filesystem::path out = std::filesystem::temp_directory_path() / "lsm_isotropy";
  std::vector<std::string> sets;
  std::string load = "compression", only;
  double assert_below = NAN;
  CLI::App app{"bench_isotropy: a specimen's peak strength turned by each angle, over seeds"};
  app.add_option("--scenario", scenario, "fracture scenario (a lattice or a packing)");
  app.add_option("--angles", angles, "angles in degrees, comma-separated")->delimiter(',');
  app.add_option("--seeds", seeds, "seeds per angle")->check(CLI::PositiveNumber);
  app.add_option("--load", load, "loading")->check(CLI::IsMember({"compression", "tension"}));
  app.add_option("--only", only, "one kind of specimen")->check(CLI::IsMember({"grains", "plain"}));
  app.add_option("--assert-below", assert_below, "exit 1 unless the spread is below this percentage");
  app.add_option("--out", out, "folder of the runs");
  app.add_option("--set", sets, "key=value for the scenario (repeatable)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (angles.empty()) {
    std::fprintf(stderr, "bench_isotropy: --angles needs at least one angle\n");
    return 2;
  }
  const lsm::Config base = lsm::load_scenario(scenario, sets);
  const std::string angle_key = base.packing ? "packing.angle" : "lattice.angle";
  if (load == "tension")
    sets.push_back("fracture.strain_rate=" + std::to_string(-std::abs(base.fracture.strain_rate)));
  std::printf("scenario %s, %s, specimen turned by %s, %d seeds per angle\n", scenario.c_str(), load.c_str(),
              angle_key.c_str(), seeds);
  int status = 0;
  for (const bool grains : {true, false}) {
    if (!only.empty() && grains != (only == "grains")) continue;
    if (grains && !base.grains) continue;
    std::vector<MeanError> per_angle;
    double total_seconds = 0, slowest = 0;
    for (const double angle : angles) {
      std::vector<double> peaks;
      for (int seed = 1; seed <= seeds; ++seed) {
        std::vector<std::string> o = sets;
        o.push_back("seed=" + std::to_string(seed));
        o.push_back(angle_key + "=" + std::to_string(angle));
        o.push_back("output.progress=0");
        o.push_back("output.snapshot_interval=0");
        lsm::Config c = lsm::load_scenario(scenario, o);
        if (!grains) {
          c.grains.reset();
          c.resolved_toml.clear();
        }
        lsm::RunOptions ro;
        ro.out_dir = out / (std::string(grains ? "grains" : "plain") + "_" + load + "_" +
                            std::to_string(static_cast<int>(angle)) + "_" + std::to_string(seed));
        ro.overwrite = true;
        const auto t0 = std::chrono::steady_clock::now();
        if (lsm::run_scenario(c, ro) != lsm::exit_ok) return 1;
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double peak = std::abs(summary_number(ro.out_dir / "summary.json", "peak_stress"));
        total_seconds += seconds;
        slowest = std::max(slowest, seconds);
        peaks.push_back(peak);
        std::printf("  %-6s angle %4.1f seed %d: peak stress %.5g (%.1f s)\n", grains ? "grains" : "plain", angle, seed,
                    peak, seconds);
        std::fflush(stdout);
      }
      per_angle.push_back(mean_error(peaks));
    }
    std::size_t lo = 0, hi = 0;
    double mean = 0;
    for (std::size_t k = 0; k < per_angle.size(); ++k) {
      if (per_angle[k].mean < per_angle[lo].mean) lo = k;
      if (per_angle[k].mean > per_angle[hi].mean) hi = k;
      mean += per_angle[k].mean / static_cast<double>(per_angle.size());
    }
    const double anisotropy = 100 * (per_angle[hi].mean - per_angle[lo].mean) / mean;
    const double scatter = 100 * std::hypot(per_angle[hi].error, per_angle[lo].error) / mean;
    // q(0.95; k, infinite degrees of freedom) for k = 2..8 means (tables of the studentized range).
    constexpr double q95[] = {2.77, 3.31, 3.63, 3.86, 4.03, 4.17, 4.29};
    double pooled = 0;
    for (const MeanError& e : per_angle) pooled += e.error * e.error / static_cast<double>(per_angle.size());
    const std::size_t k = std::clamp<std::size_t>(per_angle.size(), 2, 8);
    const double floor = 100 * q95[k - 2] * std::sqrt(pooled) / mean;
    std::printf("[ figures ] isotropy %s, %s, %d seeds: mean peak stress +- standard error per angle",
                grains ? "with grains" : "plain", load.c_str(), seeds);
    for (std::size_t k = 0; k < angles.size(); ++k)
      std::printf("%s %g deg %.4g +- %.2g", k ? "," : "", angles[k], per_angle[k].mean, per_angle[k].error);
    std::printf("; anisotropy (max - min) / mean %.1f%% +- %.1f%%, noise floor %.1f%% (%s); runs %.0f s in all, slowest %.1f s\n",
                anisotropy, scatter, floor, per_angle.size() < 2 ? "one angle" : anisotropy > floor ? "real" : "not above the scatter",
                total_seconds, slowest);
    if (grains && std::isfinite(assert_below) && !(anisotropy < assert_below)) {
      std::printf("FAILED: anisotropy with grains %.1f%% is not below %g%%\n", anisotropy, assert_below);
      status = 1;
    }
    if (grains && std::isfinite(assert_below) && !(floor < assert_below)) {
      std::printf("FAILED: the noise floor %.1f%% is not below %g%%: too few seeds to judge the target\n", floor, assert_below);
      status = 1;
    }
  }
  return status;
}
