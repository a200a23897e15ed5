#pragma once
// Drives a scenario: builds the model, checks it, steps it, and hands samples to the observers.
#include <filesystem>
#include <string>

#include "lsm/scenario/config.hpp"
#include "lsm/stepper/simulation.hpp"

namespace lsm {

// The stepper's settings that a scenario gives.
StepParams step_params(const Config& c);

// Builds the model and checks dt against the stability limit; throws InputError on bad input.
Simulation make_simulation(const Config& c);

struct RunOptions {
  std::filesystem::path out_dir;
  bool overwrite = false;
  int threads = 1;
};

inline constexpr int exit_ok = 0;
inline constexpr int exit_bad_input = 2;
inline constexpr int exit_unstable = 3;

// Runs the scenario into out_dir (energy.csv, summary.json); returns exit_ok or exit_unstable.
int run_scenario(const Config& c, const RunOptions& o);

}  // namespace lsm
