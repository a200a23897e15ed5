#pragma once
// Experiments (EXPERIMENTS.md): observers that turn a run into the figures users come for. Each
// reads the simulation, writes its own files (series.csv and the like) and adds its figures to
// summary.json; only prepare() touches the model, once, before the stepper is built.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "lsm/model/model.hpp"
#include "lsm/run/rank_role.hpp"
#include "lsm/scenario/config.hpp"
#include "lsm/stepper/simulation.hpp"

namespace lsm {

class Experiment {
 public:
  virtual ~Experiment() = default;
  // Before the Simulation is built: sponge damping, an initial pulse, choosing receivers.
  virtual void prepare(Model& /*model*/) {}
  // After building (or resuming), before the first step.
  virtual void start(const Simulation& /*sim*/) {}
  // After every step: keep it O(1) or O(receivers).
  virtual void after_step(const Simulation& /*sim*/) {}
  // Whether after_step reads particles (under MPI the runner then syncs the state every step).
  virtual bool reads_every_step() const { return false; }
  // Every output.series_interval steps and at the last step.
  virtual void sample(const Simulation& /*sim*/) {}
  // Whether sample reads particles (under MPI the runner then syncs the state for it).
  virtual bool samples_particles() const { return true; }
  // When sample reads a few particles: which, besides the plates' members (global ids; none
  // but those: empty). Under MPI the runner then gathers their positions, velocities and forces
  // alone. nullopt: it may read any particle.
  virtual std::optional<std::vector<GlobalId>> sampled_particles() const { return std::nullopt; }
  // Whether sample reads the energy (Simulation::energy): the runner then has the step sum the
  // potential in its own force pass, as at an energy sample, instead of a whole pass after it.
  virtual bool samples_energy() const { return false; }
  virtual void stage_started(const Simulation& /*sim*/, int /*index*/, const std::string& /*name*/) {}
  // Just before summary.json is written: the experiment's figures.
  virtual void finish(const Simulation& /*sim*/, toml::table& /*summary*/) {}
  // Before a checkpoint: flush the files, and name them (relative to the output folder) so that
  // a resumed run cuts them back to their length at the checkpoint.
  virtual void flush() {}
  // What a resumed run cannot make again from the files it reads back, kept in checkpoints.
  virtual std::vector<double> state() const { return {}; }
  virtual void restore(const std::vector<double>& /*state*/) {}
  virtual std::vector<std::string> files() const { return {}; }
  // The run's ranks (the runner sets them before start()): an experiment's own side runs are
  // distributed over them too, called alike on every rank.
  void set_ranks(const RankRole& r) { ranks_ = r; }

 protected:
  RankRole ranks_;
};

// The experiment the scenario names (experiment.type); "none" gives one that does nothing.
// Files are opened in start(), after the output folder is prepared; resumed: append to them.
std::unique_ptr<Experiment> make_experiment(const Config& c, const std::filesystem::path& out_dir,
                                            bool resumed = false);

// The experiments, one file each.
std::unique_ptr<Experiment> make_waves(const Config& c, const std::filesystem::path& out_dir, bool resumed);
std::unique_ptr<Experiment> make_elastic(const Config& c, const std::filesystem::path& out_dir, bool resumed);
std::unique_ptr<Experiment> make_fault(const Config& c, const std::filesystem::path& out_dir, bool resumed);
std::unique_ptr<Experiment> make_fracture(const Config& c, const std::filesystem::path& out_dir, bool resumed);

}  // namespace lsm
