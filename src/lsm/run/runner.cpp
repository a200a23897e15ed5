#include "lsm/run/runner.hpp"
#include "lsm/run/provenance.hpp"

#include "lsm/core/threads.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <optional>
#include <regex>
#include <fmt/format.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>
#include <sstream>
#include <toml++/toml.h>

#include "lsm/core/error.hpp"
#include "lsm/version.hpp"
#include "lsm/model/build.hpp"
#include "lsm/output/checkpoint.hpp"
#include "lsm/output/files.hpp"
#include "lsm/output/grains_csv.hpp"
#include "lsm/output/scratch.hpp"
#include "lsm/experiment/series.hpp"
#include "lsm/output/vtk.hpp"
#include "lsm/scenario/scenario.hpp"
#include "lsm/stepper/stability.hpp"

namespace lsm {

StepParams step_params(const Config& c) {
  StepParams p;
  p.dt = c.dt;
  p.skin = c.skin;
  p.sort = c.sort == "never" ? SortMode::never : c.sort == "always" ? SortMode::always : SortMode::automatic;
  p.sort_order = c.sort_order == "hilbert" ? SortOrder::hilbert : c.sort_order == "grid" ? SortOrder::grid : SortOrder::rows;
  p.sort_grid = c.sort_grid;
  p.adaptive = c.adaptive;
  p.alpha = c.dt_alpha;
  p.dt_min = c.dt_min;
  p.refine_fraction = c.refine_fraction;
  p.friction.tolerance = c.friction_tolerance;
  p.friction.max_sweeps = static_cast<int>(c.friction_max_sweeps);
  p.friction.polish_max = static_cast<std::size_t>(c.friction_polish_max);
  p.friction.relaxation = c.friction_relaxation;
  p.friction.relax_after = static_cast<int>(std::min<std::int64_t>(c.friction_relaxation_after, 1 << 30));
  p.friction.replicate_at_most = static_cast<std::size_t>(c.friction_replicate_at_most);
  return p;
}

Simulation make_simulation(const Config& c, Experiment* experiment) {
  Model model = build_model(c);
  if (experiment) experiment->prepare(model);
  Simulation sim(std::move(model), step_params(c));
  const StabilityLimit lim = stability_limit(sim.model(), sim.neighbours().pairs());
  if (c.dt >= lim.dt_limit)
    throw InputError(fmt::format("time.dt: {} is above the stability limit {:.4g} sqrt(m/k) "
                                 "(omega_max {:.4g}, set by particle {}{})",
                                 c.dt, lim.dt_limit, lim.omega_max, sim.model().particles.gid[lim.stiffest],
                                 lim.by_contact ? ", the lightest, in a contact it may make: contact.k or a wall's k"
                                                : ""));
  return sim;
}

toml::table run_provenance(const Config& c, int threads, int ranks) {
  toml::table prov;
  prov.insert("version", std::string(version));
  prov.insert("git_commit", std::string(git_commit));
  prov.insert("build_type", std::string(build_type));
  prov.insert("threads", threads);
  prov.insert("ranks", ranks);
  prov.insert("seed", static_cast<std::int64_t>(c.seed));
  auto insert_scenario = [&](const char* key, const std::string& text) {
    try {
      prov.insert(key, toml::parse(text));
    } catch (const toml::parse_error&) {
      prov.insert(key, text);
    }
  };
  if (!c.resolved_toml.empty()) insert_scenario("scenario", c.resolved_toml);
  if (!c.made_by.empty()) prov.insert("made_by", c.made_by);
  if (!c.made_from_toml.empty()) insert_scenario("made_from", c.made_from_toml);
  return prov;
}

namespace {

// wall: this invocation's loop, which made steps_here of the run's steps (all but a resumed
// run's first ones).
std::string summary_json(const Config& c, const Simulation& sim, const EnergyBalance& bal,
                         double wall, std::int64_t steps_here, int threads, int ranks, Experiment& experiment,
                         GrainsCsv& grains) {
  toml::table t;
  t.insert("experiment", c.experiment);
  t.insert("particles", static_cast<std::int64_t>(sim.model().particles.n_owned));
  t.insert("steps", sim.step_count());
  // With units.output = "SI" times are in s and energies in J (of a slice of thickness b).
  const bool si = c.units.output_si;
  const double ts = si ? c.units.time : 1.0, es = si ? c.units.energy() : 1.0;
  t.insert("simulated_time", ts * sim.time());
  t.insert("wall_seconds", wall);
  t.insert("particle_steps_per_second",
           wall > 0 ? static_cast<double>(sim.model().particles.n_owned) * static_cast<double>(steps_here) / wall
                    : 0.0);
  // The process's peak resident memory (rank 0's under mpirun), for sizing larger runs: the model
  // build's peak, or the run's if higher.
  rusage use{};
  getrusage(RUSAGE_SELF, &use);
  t.insert("peak_memory_bytes", static_cast<std::int64_t>(use.ru_maxrss) * 1024);  // (KiB on Linux)
  t.insert("energy_balance_error_max", bal.max_corrected());
  t.insert("energy_balance_error_final", bal.last().corrected);
  t.insert("energy_balance_error_raw_max", bal.max_raw());
  t.insert("energy_balance_error_raw_final", bal.last().raw);
  t.insert("broken_bonds", sim.broken_bonds());
  t.insert("initial_bonds", sim.model().initial_bonds);
  if (const SpecimenFigures& f = sim.model().specimen; f.source != "lattice" && f.source != "listed") {
    toml::table spec;  // a random or imported packing: how dense and how well bonded it is at t = 0
    spec.insert("source", f.source);
    spec.insert("solid_fraction", f.solid_fraction);
    spec.insert("coordination", f.coordination);
    spec.insert("max_overlap", f.max_overlap);
    if (f.source == "random") spec.insert("relax_iterations", f.relax_iterations);
    spec.insert("seconds", f.seconds);
    t.insert("packing", std::move(spec));
  }
  t.insert("neighbour_rebuilds", sim.neighbours().builds());
  t.insert("heat", es * sim.accounts().heat);
  t.insert("step_size_min", ts * sim.dt_min_used());
  t.insert("step_size_max", ts * sim.dt_max_used());
  t.insert("step_size_mean", ts * (sim.step_count() > 0 ? sim.time() / sim.step_count() : sim.dt()));
  t.insert("particle_sorts", sim.particle_sorts());  // (this invocation's renumberings, neighbour.sort)
  const FrictionTotals& ft = sim.friction_totals();
  t.insert("friction_solves", ft.solves);
  t.insert("friction_sweeps_mean", ft.solves > 0 ? static_cast<double>(ft.sweeps) / ft.solves : 0.0);
  t.insert("friction_sweeps_max", ft.sweeps_max);
  t.insert("friction_unconverged", ft.unconverged);
  t.insert("friction_unconverged_residual_max", ft.unconverged_residual);  // (0 when none)
  if (ft.solves > 0) {  // where the friction path's wall time went, in this invocation
    const FrictionTimes& fw = sim.friction_times();
    toml::table secs;
    secs.insert("contacts", fw.build);        // finding the contacts of each step
    secs.insert("first_pass", fw.start);      // the solves' warm starts
    secs.insert("sweeps", fw.sweeps);
    secs.insert("line_solves", fw.lines);
    secs.insert("exact_solves", fw.polish);   // the active-set Newton method
    secs.insert("classification", fw.classify);
    secs.insert("write_back", fw.write_back);
    t.insert("friction_seconds", std::move(secs));
    // (this invocation's: a resumed run's first build is a full one)
    t.insert("contact_builds", toml::table{{"all", fw.builds}, {"kept", fw.kept}});
  }
  toml::table states;
  for (int k = 0; k < contact_state_count; ++k) states.insert(contact_state_names[k], ft.counts[k]);
  t.insert("contact_kicks", std::move(states));
  t.insert("units", si ? fmt::format("SI (times in s, energies in J for a slice {} m thick; r0 = {} m, "
                                      "k = {} N/m, m = {} kg, sqrt(m/k) = {} s)",
                                      c.units.thickness, c.units.length, c.units.stiffness,
                                      c.units.mass, c.units.time)
                      : std::string("model (r0 = 1, m = 1, k = 1, time in sqrt(m/k))"));
  t.insert("provenance", run_provenance(c, threads, ranks));
  grains.summarise(sim.model(), ts, t);
  experiment.finish(sim, t);
  std::ostringstream os;
  os << toml::json_formatter{t} << "\n";
  return os.str();
}

volatile std::sig_atomic_t stop_signal = 0;
extern "C" void on_stop_signal(int s) { stop_signal = s; }

// While a run goes on, SIGINT and SIGTERM only set a flag that the run loop reads after each
// step; the previous handlers come back after the run.
class StopSignals {
 public:
  StopSignals() {
    // A run's own: an earlier run's stop is forgotten; a side run's (inside a run): a signal that
    // came while it was being set up is its to stop at.
    if (depth_++ == 0) stop_signal = 0;
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sa.sa_flags = SA_RESTART;  // file writes in progress go on
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~StopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
    --depth_;
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

 private:
  struct sigaction old_int_ {}, old_term_ {};
  static inline int depth_ = 0;
};

// The stages the run goes through: the scenario's, or one of time.steps.
std::vector<StageSpec> stages_of(const Config& c) {
  if (!c.stages.empty()) return c.stages;
  StageSpec one;
  one.name = "run";
  one.steps = c.steps;
  return {one};
}

// plates.csv: each plate's and wall's position, velocity and force at each series sample.
class PlatesCsv {
 public:
  PlatesCsv(const std::filesystem::path& path, const Model& m, bool append) {
    for (const Plate& g : m.plates) names_.push_back(g.name);
    for (const Wall& w : m.walls) names_.push_back(w.name);
    if (!names_.empty())
      csv_.emplace(path, std::vector<std::string>{"step", "time", "plate", "x", "y", "vx", "vy", "fx", "fy"}, append);
  }
  void write(const Simulation& sim, double time_scale) {
    if (!csv_) return;
    for (const std::string& name : names_) {
      const auto d = sim.driver_state(name);
      csv_->row(name, {static_cast<double>(sim.step_count()), time_scale * sim.time(), d.position[0],
                       d.position[1], d.velocity[0], d.velocity[1], d.force[0], d.force[1]});
    }
  }
  void flush() {
    if (csv_) csv_->flush();
  }
  bool active() const { return csv_.has_value(); }

 private:
  std::vector<std::string> names_;
  std::optional<SeriesCsv> csv_;
};

// Whether a stage that ends on a condition has reached it (checked at its series samples, and
// every step for a displacement).
// (Under MPI a collective, from the owned particles.)
bool settled(Simulation& sim, double speed) {
  const Model& m = sim.model();
  for (const Plate& g : m.plates)
    if (g.load.on && std::abs(g.load.speed) >= speed) return false;
  for (const Wall& w : m.walls)
    if (w.load.on && std::abs(w.load.speed) >= speed) return false;
  return sim.speed_square_sum() < speed * speed * static_cast<double>(std::max<std::size_t>(1, m.particles.size()));
}

// A check that some ranks make (rank 0's folder): its refusal on any rank stops every rank alike,
// each ending normally (AgreedInputError), `elsewhere` the message of the ranks that did not refuse.
template <class Check>
void agree_refusal(const RankRole& mpi, const char* elsewhere, Check&& check) {
  std::string refused;
  try {
    check();
  } catch (const InputError& e) {
    refused = e.what();
  }
  const bool any = mpi.ranks > 1 && mpi.max_over_ranks ? mpi.max_over_ranks(refused.empty() ? 0 : 1) > 0 : !refused.empty();
  if (any) throw AgreedInputError(refused.empty() ? std::string(elsewhere) : refused);
}

// The run loop of a new run (resumed == nullptr) or of one resumed from its checkpoint.
int drive(const Config& c, const RunOptions& o, Checkpoint* resumed) {
  set_threads(o.threads);  // results do not depend on it (core/threads.hpp)
  using clock = std::chrono::steady_clock;
  // (an experiment's side run names its folder in what it prints: its stages would look like the
  // run starting again)
  const std::string tag = o.side_run ? fmt::format("lsm: {}: ", o.out_dir.filename().string()) : std::string("lsm: ");
  // All input checks happen before any file is touched.
  std::unique_ptr<Experiment> experiment = make_experiment(c, o.out_dir, resumed != nullptr);
  experiment->set_ranks(o.mpi);
  Simulation sim = resumed ? std::move(*resumed->sim) : make_simulation(c, experiment.get());
  if (resumed) {  // (not among a checkpoint's step parameters: how ranks share the solve changes no result)
    FrictionParams f = sim.friction_params();
    f.replicate_at_most = static_cast<std::size_t>(c.friction_replicate_at_most);
    sim.set_friction_params(f);
  }
  // Rank 0's folder (the others write a scratch copy), agreed before the run is distributed.
  if (!resumed) agree_refusal(o.mpi, "output folder refused (rank 0 says why)", [&] { prepare_output_dir(o.out_dir, o.overwrite); });
  if (o.mpi.ranks > 1 && o.mpi.distribute) o.mpi.distribute(sim);
  if (const SpecimenFigures& f = sim.model().specimen; !resumed && f.source != "lattice" && f.source != "listed")
    fmt::print(stderr, "{}{} packing: {} particles, {} bonds, solid fraction {:.4f}, coordination {:.3f}, "
               "max overlap {:.2g}, made in {:.2f} s\n", tag, f.source, sim.model().particles.n_owned,
               sim.model().initial_bonds, f.solid_fraction, f.coordination, f.max_overlap, f.seconds);
  const StopSignals signals;
  const bool si = c.units.output_si;
  const double time_scale = si ? c.units.time : 1.0;
  EnergyCsv energy_csv(o.out_dir / "energy.csv", resumed != nullptr, time_scale, si ? c.units.energy() : 1.0);
  // A relative balance error means nothing while every energy is at round-off level (a lattice
  // at rest): the denominator never drops below a floor far above round-off, far below motion.
  const double spacing = sim.model().typical_spacing;
  EnergyBalance balance(1e-20 * static_cast<double>(sim.model().particles.n_owned) *
                        std::max(c.bond_k, c.contact_k) * spacing * spacing);
  if (resumed) balance = resumed->progress.balance;
  const auto start = clock::now();
  const std::int64_t steps_before = sim.step_count();  // a resumed run's, at its checkpoint
  auto last_progress = start;
  ContactsCsv contacts_csv(o.out_dir / "contacts.csv", resumed != nullptr);
  PlatesCsv plates_csv(o.out_dir / "plates.csv", sim.model(), resumed != nullptr);
  // Grains are measured against the model as built (rebuilt from the scenario on resume, when it
  // has grains: a grain id never changes). Both sides of the choice are references: a ternary of
  // a built Model and sim.model() copied the whole model on every run.
  std::optional<Model> built_again;
  const std::vector<std::int32_t>& grain_of = sim.model().particles.grain;
  if (resumed && std::any_of(grain_of.begin(), grain_of.end(), [](std::int32_t g) { return g >= 0; }))
    built_again.emplace(build_model(c));
  const Model& as_built = built_again ? *built_again : sim.model();
  GrainsCsv grains_csv(o.out_dir / "grains.csv", as_built, resumed != nullptr);
  experiment->start(sim);
  if (resumed) experiment->restore(resumed->progress.experiment);
  // Totals at the last contacts.csv row.
  FrictionTotals reported = resumed ? resumed->progress.reported : FrictionTotals{};
  const std::vector<StageSpec> stages = stages_of(c);
  const std::int64_t first = sim.step_count() + 1;
  const std::int64_t target = resumed ? resumed->progress.target_step : -1;
  std::int64_t planned = 0;  // for the progress line: the steps of all stages, at most
  for (const StageSpec& st : stages) planned += st.steps;
  if (target >= 0) planned = target;
  std::size_t stage = resumed ? static_cast<std::size_t>(resumed->progress.stage) : 0;
  std::int64_t stage_step = resumed ? resumed->progress.stage_step : 0;
  std::array<double, 2> stage_origin = resumed ? resumed->progress.stage_origin : std::array<double, 2>{0, 0};
  std::int64_t energy_interval = c.energy_interval, series_interval = c.series_interval,
               snapshot_interval = c.snapshot_interval;
  // A stage's intervals hold from its start to the next stage that sets them.
  auto apply_intervals = [&](const StageSpec& st) {
    if (st.energy_interval) energy_interval = *st.energy_interval;
    if (st.series_interval) series_interval = *st.series_interval;
    if (st.snapshot_interval) snapshot_interval = *st.snapshot_interval;
  };
  for (std::size_t k = 0; k + 1 <= stage && k < stages.size(); ++k) apply_intervals(stages[k]);
  auto travelled = [&](const StageSpec& st) {
    const auto d = sim.driver_state(st.plate).displacement;
    return std::hypot(d[0] - stage_origin[0], d[1] - stage_origin[1]);
  };
  auto begin_stage = [&](std::size_t k) {
    const StageSpec& st = stages[k];
    apply_intervals(st);
    if (st.viscosity) sim.set_viscosity(*st.viscosity);
    for (const LoadChange& load : st.loads) {
      if (load.velocity) sim.set_velocity(load.plate, *load.velocity, load.ramp_time);
      if (load.pressure) sim.set_pressure(load.plate, *load.pressure);
    }
    stage_origin = st.plate.empty() ? std::array<double, 2>{0, 0} : sim.driver_state(st.plate).displacement;
    stage_step = 0;
    experiment->stage_started(sim, static_cast<int>(k), st.name);
    if (stages.size() > 1)
      fmt::print(stderr, "{}stage {} '{}' from step {}\n", tag, k + 1, st.name, sim.step_count());
  };
  auto checkpoint = [&] {
    energy_csv.flush();
    contacts_csv.flush();
    plates_csv.flush();
    grains_csv.flush();
    experiment->flush();
    RunProgress pr{balance, reported, std::filesystem::file_size(o.out_dir / "energy.csv"),
                   std::filesystem::file_size(o.out_dir / "contacts.csv"), target,
                   static_cast<std::int64_t>(stage), stage_step, stage_origin, {}};
    std::vector<std::string> others = experiment->files();
    if (plates_csv.active()) others.push_back("plates.csv");
    if (grains_csv.active()) others.push_back("grains.csv");
    for (const std::string& f : others) pr.files.emplace_back(f, std::filesystem::file_size(o.out_dir / f));
    pr.marks.push_back(file_mark(o.out_dir / "energy.csv", pr.energy_csv_bytes));
    pr.marks.push_back(file_mark(o.out_dir / "contacts.csv", pr.contacts_csv_bytes));
    for (const auto& [f, bytes] : pr.files) pr.marks.push_back(file_mark(o.out_dir / f, bytes));
    pr.experiment = experiment->state();
    sim.complete_pair_memory();
    write_checkpoint(o.out_dir / checkpoint_file_name, c.resolved_toml, sim, pr);
  };
  auto sample = [&] {
    const EnergySample s = sim.energy();
    const auto e = balance.update(s);
    energy_csv.write(s, e);
    const FrictionTotals& ft = sim.friction_totals();
    std::int64_t counts[contact_state_count];
    for (int k = 0; k < contact_state_count; ++k) counts[k] = ft.counts[k] - reported.counts[k];
    const std::int64_t solves = ft.solves - reported.solves;
    contacts_csv.write(sim.step_count(), sim.time(), sim.contacts().size(), counts,
                       solves > 0 ? static_cast<double>(ft.sweeps - reported.sweeps) / solves : 0.0,
                       ft.unconverged - reported.unconverged);
    if (ft.unconverged > reported.unconverged)
      fmt::print(stderr, "{}warning: {} friction solves did not converge by step {} "
                 "(friction.max_sweeps = {}, tolerance {:.2g}; largest residual left so far {:.2g})\n",
                 tag, ft.unconverged - reported.unconverged, sim.step_count(), c.friction_max_sweeps,
                 c.friction_tolerance, ft.unconverged_residual);
    reported = ft;
    return std::make_pair(s, e);
  };
  auto unstable = [&](const Instability& bad) {
    energy_csv.flush();
    fmt::print(stderr, "{}unstable at step {}, particle {}: {}\n", tag, bad.step, bad.particle, bad.what);
    return exit_unstable;
  };
  // Runaway energy, found at an energy sample or before a checkpoint: the step it was found at
  // (the energy is not summed at every step) and the fastest particle.
  auto runaway = [&](double error) {
    energy_csv.flush();
    sim.sync_full_state();  // (the sample read the owned particles alone: the fastest of all)
    fmt::print(stderr, "{}unstable at step {}, particle {} (the fastest): runaway energy, balance error {:.3g} "
               "above check.runaway {:.3g} (found at an energy sample, every {} steps, or a checkpoint; "
               "the last checkpoint kept is from before)\n",
               tag, sim.step_count(), sim.fastest_particle(), error, c.runaway_factor, energy_interval);
    return exit_unstable;
  };
  if (!resumed) {
    sample();
    plates_csv.write(sim, time_scale);
    grains_csv.write(sim.model(), sim.step_count(), sim.time(), time_scale);
    experiment->sample(sim);
  }
  // Particle snapshots (snapshots/*.vtu and particles.pvd) at step 0 and every snapshot_interval;
  // a resumed run continues the series from its step.
  std::optional<SnapshotSeries> snapshots;
  auto snapshot = [&] {
    if (!snapshots) snapshots.emplace(o.out_dir, sim.step_count());
    snapshots->write(sim);
  };
  if (!resumed && snapshot_interval > 0) snapshot();
  if (resumed && snapshot_interval > 0) snapshots.emplace(o.out_dir, sim.step_count());
  if (!resumed && !stages.empty()) begin_stage(0);
  // A stop signal (SIGINT, SIGTERM) as every rank knows it; under MPI checked every 16 steps.
  int stop = 0;
  const bool distributed = o.mpi.ranks > 1 && o.mpi.max_over_ranks != nullptr;
  constexpr std::int64_t stop_check_interval = 16;
  // `lsm resume --steps` past the end of the stages goes on with the last stage's loading.
  while (stage < stages.size() || (target >= 0 && sim.step_count() < target)) {
    const bool extending = stage >= stages.size();
    const StageSpec& st = stages[std::min(stage, stages.size() - 1)];
    const std::int64_t n = sim.step_count() + 1;
    if (target >= 0 && n > target) break;
    ++stage_step;
    bool last = (!extending && stage_step >= st.steps) || (target >= 0 && n == target);
    const bool series_now = stage_step % series_interval == 0;
    // Under MPI a signal reaches the ranks at different steps: they stop at the first multiple of
    // stop_check_interval steps at which any rank has it (one small collective every few steps).
    if (!distributed) stop = stop_signal;
    else if (n % stop_check_interval == 0) stop = o.mpi.max_over_ranks(stop_signal);
    const bool sample_now = last || stage_step % energy_interval == 0;
    const bool snapshot_now = snapshot_interval > 0 && n % snapshot_interval == 0;
    const bool checkpoint_planned = c.checkpoint_interval > 0 && n % c.checkpoint_interval == 0;
    // Nothing reads the state after this step: the next one may begin inside it (Simulation::step).
    const bool next_follows = !sample_now && !series_now && !snapshot_now && !checkpoint_planned &&
                              stop == 0 && !experiment->reads_every_step() &&
                              (extending || st.until != StageEnd::displacement);
    // The potential energy only when sampled (by the energy series or the experiment's series),
    // and at a checkpoint, whose state is checked for runaway energy before it is written.
    sim.step(sample_now || checkpoint_planned || (series_now && experiment->samples_energy()), next_follows);
    // Under MPI each rank's copy of the other ranks' particles is current only after a sync (a
    // collective, called alike on every rank): before anything reads particles.
    if (experiment->reads_every_step()) {
      if (const auto few = experiment->sampled_particles()) sim.sync_particles(*few, false);
      else sim.sync_full_state();
    }
    experiment->after_step(sim);
    if (auto bad = sim.check_stability()) return unstable(*bad);
    if (!extending && st.until == StageEnd::displacement && travelled(st) >= st.displacement) last = true;
    if (!extending && st.until == StageEnd::settled && series_now && settled(sim, st.settle_speed)) last = true;
    if (stage_step % energy_interval == 0 || last) {
      const auto [s, e] = sample();
      if (!std::isfinite(s.total())) {
        const auto bad = sim.check_stability(true);
        energy_csv.flush();
        fmt::print(stderr, "{}unstable at step {}, particle {}: non-finite energy\n", tag, n,
                   bad ? bad->particle : sim.fastest_particle());  // (check_stability synced the state)
        return exit_unstable;
      }
      if (e.corrected > c.runaway_factor) return runaway(e.corrected);
      const auto now = clock::now();
      if (c.progress_seconds > 0 &&
          std::chrono::duration<double>(now - last_progress).count() >= c.progress_seconds) {
        const double el = std::chrono::duration<double>(now - start).count();
        const double rate = static_cast<double>(n - first + 1) / el;
        fmt::print(stderr, "step {}/{}  {:.3g} steps/s  {:.0f} s left at most  balance error {:.2e}\n", n,
                   planned, rate, static_cast<double>(planned - n) / rate, e.corrected);
        last_progress = now;
      }
    }
    // A signal during a step that began the next one is taken after that next step (a checkpoint
    // holds whole steps; the next one is not chained, every rank knowing the same stop).
    const bool stop_now = stop != 0 && !sim.mid_step();
    if (stop_now && o.stop_seen) *o.stop_seen = true;  // (every rank alike: the stop is agreed)
    const bool checkpoint_now = stop_now || checkpoint_planned;
    // (an energy sample alone reads the owned particles: Simulation::energy)
    // A series sample that reads a few particles (the plates' members, the grains', a fault's
    // bands, a gauge) gathers theirs alone.
    const bool reads = series_now && experiment->samples_particles();
    auto few = reads ? experiment->sampled_particles() : std::optional<std::vector<GlobalId>>{};
    const bool series_reads_all = reads && !few;
    if (series_reads_all || last || snapshot_now || checkpoint_now) {
      sim.sync_full_state();
    } else if (series_now && (plates_csv.active() || grains_csv.active() || reads)) {
      std::vector<GlobalId> ids = few ? std::move(*few) : std::vector<GlobalId>{};
      if (grains_csv.active()) ids.insert(ids.end(), grains_csv.particle_ids().begin(), grains_csv.particle_ids().end());
      sim.sync_particles(ids, true);  // (the plates' members for plates.csv)
    }
    if (series_now || last) {
      plates_csv.write(sim, time_scale);
      grains_csv.write(sim.model(), sim.step_count(), sim.time(), time_scale);
      experiment->sample(sim);
    }
    if (snapshot_now) snapshot();
    if (last && !extending) {
      ++stage;
      stage_step = 0;
      if (stage < stages.size() && !(target >= 0 && n == target)) begin_stage(stage);
    }
    if (checkpoint_now) {
      // Never replace the last good checkpoint with a state holding a NaN that the largest-speed
      // check (which skips NaN) let through, nor with one whose energy ran away since the last
      // energy sample (found only at the samples otherwise).
      // (A planned checkpoint's step summed the potential; at a signal's stop the sample sums it.)
      if (auto bad = sim.check_stability(true)) return unstable(*bad);
      const double error = balance.peek(sim.energy()).corrected;
      if (!std::isfinite(error) || error > c.runaway_factor) return runaway(error);
      checkpoint();
    }
    if (stop_now) {
      if (!c.made_by.empty() && !o.side_run)  // (a run made in code: its checkpoint has no scenario)
        fmt::print(stderr, "lsm: stopped at step {} ({}) in {}: such a run cannot be resumed; run it again "
                   "with --overwrite\n", n, stop == SIGINT ? "SIGINT" : "SIGTERM", c.made_by);
      else if (!o.side_run)
        fmt::print(stderr, "lsm: stopped at step {} ({}); resume with: lsm resume {}\n", n,
                   stop == SIGINT ? "SIGINT" : "SIGTERM", o.out_dir.string());
      return exit_interrupted;
    }
  }
  sim.sync_full_state();
  energy_csv.flush();
  contacts_csv.flush();
  plates_csv.flush();
  grains_csv.flush();
  experiment->flush();
  const double wall = std::chrono::duration<double>(clock::now() - start).count();
  std::string summary;
  try {
    summary = summary_json(c, sim, balance, wall, sim.step_count() - steps_before, o.threads, o.mpi.ranks,
                           *experiment, grains_csv);
  } catch (const SideRunInterrupted&) {
    checkpoint();  // (at the last step: the resumed run makes the summary, the side run again first)
    fmt::print(stderr, "lsm: stopped at step {} in the experiment's side run; resume with: lsm resume {}\n",
               sim.step_count(), o.out_dir.string());
    return exit_interrupted;
  }
  write_file_atomic(o.out_dir / "summary.json", summary);
  if (o.summary) *o.summary = summary;
  fmt::print("lsm: {} steps of {} particles in {:.2f} s; output in {}\n", sim.step_count(),
             sim.model().particles.n_owned, wall, o.out_dir.string());
  return exit_ok;
}


}  // namespace

std::filesystem::path default_out_dir(const Config& c) {
  if (c.name.empty() || c.name == "." || c.name == ".." || c.name.find('/') != std::string::npos ||
      c.name.find('\0') != std::string::npos)
    throw InputError(fmt::format("name: '{}' cannot name the output folder out/<name> (empty, '.', '..' or "
                                 "with a '/' or a NUL): give another name or --out", std::string(c.name.c_str())));
  return std::filesystem::path("out") / c.name;
}

void hold_folder(std::optional<FolderLock>& held, const std::filesystem::path& dir, const RankRole& mpi) {
  // (rank 0 alone holds the folder; the others would wait for it in the run's first collective)
  agree_refusal(mpi, "output folder in use (rank 0 says which)", [&] {
    if (!dir.empty()) held.emplace(dir);
  });
}

int run_scenario(const Config& c, const RunOptions& given) {
  RunOptions o = given;
  std::optional<ScratchDir> scratch;  // ranks other than 0 write their copy there
  std::optional<FolderLock> held;     // rank 0 holds the run's folder while it writes there
  // The folders made here (the output folder and any parents it lacked), gone again if the run
  // is refused while it holds them: a folder held by another run is never touched.
  std::vector<std::filesystem::path> made;
  if (o.mpi.rank != 0) {
    scratch.emplace(fmt::format("rank{}", o.mpi.rank));
    o.out_dir = scratch->path();
    o.overwrite = true;
  } else {
    std::error_code ec;
    for (std::filesystem::path d = std::filesystem::absolute(o.out_dir, ec).lexically_normal();
         !d.empty() && !std::filesystem::exists(d, ec) && d != d.parent_path(); d = d.parent_path())
      made.push_back(d);
    std::filesystem::create_directories(o.out_dir, ec);
  }
  try {
    hold_folder(held, o.mpi.rank == 0 ? o.out_dir : std::filesystem::path{}, o.mpi);  // (before its files are looked at)
    return drive(c, o, nullptr);
  } catch (const InputError&) {
    std::error_code ec;
    if (held)
      for (const std::filesystem::path& d : made) std::filesystem::remove(d, ec);  // (each only if empty, deepest first)
    throw;
  }
}

int resume_run(const RunOptions& given, std::optional<std::int64_t> more_steps) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(given.out_dir, ec))
    throw InputError(fs::exists(given.out_dir, ec)
                         ? fmt::format("run folder '{}' is a file, not a folder", given.out_dir.string())
                         : fmt::format("run folder '{}' not found", given.out_dir.string()));
  // Ranks other than 0 go on in a scratch folder with a copy of the run folder's files (what a
  // resumed run reads back or appends to: the checkpoint, the CSVs an experiment reads its series
  // from), not its folders (the snapshots, a side run's), taken before rank 0 trims its files.
  RunOptions o = given;
  std::optional<ScratchDir> scratch;
  std::optional<FolderLock> held;  // (before its files are read, trimmed or appended to)
  hold_folder(held, o.mpi.rank == 0 ? given.out_dir : std::filesystem::path{}, o.mpi);
  if (o.mpi.rank != 0) {
    scratch.emplace(fmt::format("rank{}", o.mpi.rank));
    for (const fs::directory_entry& e : fs::directory_iterator(given.out_dir))
      if (e.is_regular_file())
        fs::copy_file(e.path(), scratch->path() / e.path().filename(), fs::copy_options::overwrite_existing);
    o.out_dir = scratch->path();
  }
  if (o.mpi.barrier) o.mpi.barrier();
  Checkpoint ck = read_checkpoint(o.out_dir / checkpoint_file_name);
  if (ck.scenario_toml.empty())
    throw InputError(fmt::format("'{}' is the checkpoint of a run made in code (one of dem-compare's runs, or a "
                                 "gouge's bare-fault companion): it cannot be resumed; resume the gouge run that "
                                 "holds it (its companion runs again), or run dem-compare again with --overwrite",
                                 (given.out_dir / checkpoint_file_name).string()));
  Config c = parse_scenario_string(ck.scenario_toml, {}, "checkpoint scenario");
  c.resolved_toml = ck.scenario_toml;
  const std::int64_t at = ck.sim->step_count();
  if (more_steps) ck.progress.target_step = at + *more_steps;
  // A finished run resumed to end before its end would lose the steps after the new end, unsaid
  // (--steps counts from the checkpoint, which may be well before the end).
  if (more_steps && fs::exists(o.out_dir / "summary.json", ec)) {
    // (its last step: energy.csv's last row, the end being always sampled; read from its tail)
    std::ifstream in(o.out_dir / "energy.csv", std::ios::binary);
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    in.seekg(std::max<std::streamoff>(0, size - 4096));
    std::string line, last;
    while (std::getline(in, line))
      if (!line.empty()) last = line;
    std::smatch m;
    static const std::regex step_re("^([0-9]+),");
    if (std::regex_search(last, m, step_re)) {
      const std::int64_t done = std::stoll(m[1].str());
      if (ck.progress.target_step < done)
        throw InputError(fmt::format(
            "the run in '{}' is complete at step {} and its last checkpoint is of step {}: --steps {} would end it "
            "at step {}, cutting its files back; give --steps {} or more to go past its end",
            given.out_dir.string(), done, at, *more_steps, ck.progress.target_step, done - at + 1));
    }
  }
  std::vector<std::pair<std::string, std::uint64_t>> files = {{"energy.csv", ck.progress.energy_csv_bytes},
                                                              {"contacts.csv", ck.progress.contacts_csv_bytes}};
  files.insert(files.end(), ck.progress.files.begin(), ck.progress.files.end());
  if (ck.progress.marks.size() != files.size())
    throw InputError(fmt::format("checkpoint '{}' is corrupt (no mark of its output files); it cannot be resumed",
                                 (o.out_dir / checkpoint_file_name).string()));
  // Rows written after the checkpoint (by a run killed later) are dropped, once every file is
  // known to be the one the checkpoint was written with (nothing is cut before).
  for (std::size_t q = 0; q < files.size(); ++q) {
    const fs::path f = o.out_dir / files[q].first;
    const auto size = fs::file_size(f, ec);
    if (ec || size < files[q].second)
      throw InputError(fmt::format("'{}' is {} than at the checkpoint (step {}); cannot resume",
                                   f.string(), ec ? "missing, or shorter" : "shorter", at));
    if (file_mark(f, files[q].second) != ck.progress.marks[q])
      throw InputError(fmt::format("'{}' is not the file the checkpoint (step {}) was written with; cannot resume",
                                   f.string(), at));
  }
  for (const auto& [name, bytes] : files) fs::resize_file(o.out_dir / name, bytes);
  fs::remove(o.out_dir / "summary.json", ec);
  if (ck.progress.target_step >= 0)
    fmt::print(stderr, "lsm: resuming {} at step {} of {}\n", o.out_dir.string(), at, ck.progress.target_step);
  else if (static_cast<std::size_t>(ck.progress.stage) >= stages_of(c).size())
    fmt::print(stderr, "lsm: resuming {} at step {}, its last: its steps are done, the run's end follows\n",
               o.out_dir.string(), at);
  else
    fmt::print(stderr, "lsm: resuming {} at step {}, stage {}\n", o.out_dir.string(), at, ck.progress.stage + 1);
  return drive(c, o, &ck);
}

}  // namespace lsm
