#pragma once
// Drives a scenario: builds the model, checks it, steps it, and hands samples to the observers.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "lsm/experiment/experiment.hpp"
#include "lsm/output/files.hpp"
#include "lsm/run/rank_role.hpp"
#include "lsm/scenario/config.hpp"
#include "lsm/stepper/simulation.hpp"

namespace lsm {

// The stepper's settings that a scenario gives.
StepParams step_params(const Config& c);

// Builds the model (letting the experiment prepare it) and checks dt against the stability limit;
// throws InputError on bad input.
Simulation make_simulation(const Config& c, Experiment* experiment = nullptr);

struct RunOptions {
  std::filesystem::path out_dir;
  bool overwrite = false;
  int threads = 1;  // the command line defaults it to default_threads() (LSM_THREADS, else 1)
  RankRole mpi;
  // When set, receives summary.json's text on every rank (a rank other than 0 has no file to read).
  std::string* summary = nullptr;
  bool side_run = false;  // an experiment's side run: a stop is reported by the run it serves
  bool* stop_seen = nullptr;  // set when a stop signal ended the run (whatever its exit: unstable at the stop's check too)
};

inline constexpr int exit_ok = 0;
inline constexpr int exit_bad_input = 2;
inline constexpr int exit_unstable = 3;
inline constexpr int exit_interrupted = 4;  // SIGINT / SIGTERM: checkpoint written, run stopped

// Thrown by an experiment whose side run (the gouge's bare fault) a stop signal ended: the run
// stops too, its checkpoint at its last step, and a resume runs the side run again.
struct SideRunInterrupted {};

// Runs the scenario into out_dir (energy.csv, summary.json, checkpoint.lsmc every
// output.checkpoint_interval steps); returns exit_ok, exit_unstable or exit_interrupted (after a
// SIGINT or SIGTERM, at the end of the step it came in, with a checkpoint written).
int run_scenario(const Config& c, const RunOptions& o);

// out/<name>, the output folder of a run given none; refuses a name that cannot make one (a path).
std::filesystem::path default_out_dir(const Config& c);

// Rank 0 holds `dir` (FolderLock; the others pass an empty path); a refusal stops every rank
// alike, after one collective when there are ranks.
void hold_folder(std::optional<FolderLock>& held, const std::filesystem::path& dir, const RankRole& mpi);

// Continues the run in o.out_dir from its checkpoint.lsmc to the step it was going to, or
// `more_steps` past the checkpoint; appends to energy.csv and contacts.csv (first dropping their
// rows after the checkpoint). Throws InputError for a missing, corrupt or truncated checkpoint.
int resume_run(const RunOptions& o, std::optional<std::int64_t> more_steps = std::nullopt);

}  // namespace lsm
