// lsm: the command line. Every error reaches the user as one line and a non-zero exit.
#include <CLI/CLI.hpp>
#include <cmath>
#include <csignal>
#include <unistd.h>
#include <filesystem>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <stdexcept>
#include <string>
#include <limits>
#include <optional>
#include <fmt/format.h>
#include <toml++/toml.h>

#include "lsm/core/error.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/dem/calibrate.hpp"
#include "lsm/dem/compare.hpp"
#include "lsm/output/scratch.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/scenario.hpp"
#include "lsm/scenario/schema.hpp"
#include "lsm/version.hpp"
#include "plot.hpp"
#if defined(LSM_WITH_MPI)
#include <mpi.h>

#include <memory>

#include "lsm/parallel/mpi_step.hpp"
#endif

namespace {
// The rank count mpirun (OpenMPI, or a PMI launcher) started this process with; 1 when started alone.
int launched_ranks() {
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"})
    if (const char* v = std::getenv(var)) return std::max(1, std::atoi(v));
  return 1;
}

// Under mpirun: MPI for the run's lifetime, this rank's role, and quiet ranks other than 0 (every
// rank runs the same loop; rank 0 alone speaks and writes the run folder).
struct MpiSession {
  lsm::RankRole role;
#if defined(LSM_WITH_MPI)
  bool on = false;
  MpiSession(int& argc, char**& argv) {
    if (launched_ranks() <= 1 && !std::getenv("OMPI_COMM_WORLD_RANK")) return;
    MPI_Init(&argc, &argv);
    on = true;
    MPI_Comm_rank(MPI_COMM_WORLD, &role.rank);
    MPI_Comm_size(MPI_COMM_WORLD, &role.ranks);
    if (role.rank != 0) {
      (void)std::freopen("/dev/null", "w", stdout);
      (void)std::freopen("/dev/null", "w", stderr);
    }
    role.barrier = [] { MPI_Barrier(MPI_COMM_WORLD); };
    role.max_over_ranks = [](int v) {
      int out = v;
      MPI_Allreduce(&v, &out, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
      return out;
    };
    role.distribute = [this](lsm::Simulation& sim) {
      distributed = true;  // (from here an error may hit one rank alone: stop_all)
      // A model of fewer sum blocks than ranks cannot give every rank a share (a rank owns whole
      // blocks): the step would wait on every collective for no work split, so each rank runs
      // the whole step instead, as one process does (the same bits, no messages but the stop
      // signal's). LSM_MPI_SPLIT=always splits it anyway (ranks that own nothing: the tests).
      const std::size_t blocks = lsm::block_count(sim.model().particles.size());
      const char* force = std::getenv("LSM_MPI_SPLIT");
      // (agreed by every rank: mpirun need not hand the environment to every node)
      const bool always = role.max_over_ranks(force && std::string(force) == "always" ? 1 : 0) > 0;
      if (blocks < static_cast<std::size_t>(role.ranks) && !always) {
        if (!whole_blocks) {
          whole_blocks = blocks;
          whole_particles = sim.model().particles.size();
        }
        return;
      }
      auto s = std::make_shared<lsm::parallel::DistributedStep>(MPI_COMM_WORLD, sim.model());
      if (!split) split = s;  // the report is the first split run's (an experiment's side runs come later)
      sim.set_distribution(s);
    };
  }
  // The split's figures on rank 0's stderr, after a run (every rank calls it).
  void report() const {
    if (whole_blocks && role.rank == 0)
      fmt::print(stderr, "lsm: mpi: {} ranks, but the model's {} particles make {} sum block(s) (of at most {} "
                 "particles), fewer than the ranks: every rank ran the whole step, as one process "
                 "does (a model of as many blocks as ranks or more is split; LSM_MPI_SPLIT=always splits any)\n",
                 role.ranks, *whole_particles, *whole_blocks, lsm::sum_block);
    if (!split) return;
    const std::string line = split->report();
    if (role.rank == 0) fmt::print(stderr, "{}\n", line);
  }
  // An error once the run is distributed may hit one rank only (rank 0's output folder, a write):
  // the others would wait in the next collective for ever, so every rank is stopped. Errors
  // before that (the scenario, the refusals) happen on every rank alike and end normally.
  void stop_all(int code) const {
    if (!on || role.ranks <= 1 || !distributed) return;
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, code);
  }
  bool distributed = false;
  std::shared_ptr<lsm::parallel::DistributedStep> split;
  std::optional<std::size_t> whole_blocks, whole_particles;  // the first run left unsplit
  // Ends MPI early (before rank 0 hands its process to the plotting package: a rank that ends
  // without MPI_Finalize makes mpirun fail the job).
  void end() {
    if (on) MPI_Finalize();
    on = false;
  }
  ~MpiSession() { end(); }
#else
  void end() {}
  void report() const {}
  void stop_all(int) const {}
  MpiSession(int&, char**&) {
    if (launched_ranks() > 1)
      throw std::runtime_error(fmt::format("started on {} ranks, but this lsm was built without MPI "
                                           "(LSM_MPI off or MPI not found): run it alone", launched_ranks()));
  }
#endif
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
};
// Outside a run's steps (building the model, between dem-compare's or calibrate's runs) a stop
// signal ends the process at once, in one line; a run's steps install their own handler, which
// finishes the step and writes a checkpoint (runner.cpp).
extern "C" void on_signal_outside_steps(int s) {
  static const char term[] = "lsm: stopped by SIGTERM outside a run's steps (no checkpoint written)\n";
  static const char intr[] = "lsm: stopped by SIGINT outside a run's steps (no checkpoint written)\n";
  if (s == SIGINT) (void)!::write(2, intr, sizeof intr - 1);
  else (void)!::write(2, term, sizeof term - 1);
  ::_exit(lsm::exit_interrupted);
}

// A number option's check, in one plain line (CLI11's own prints the range's ends in full).
CLI::Validator number_above(double low, bool inclusive) {
  return CLI::Validator(
      [low, inclusive](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size()) return "'" + text + "' is not a number";
        if (!std::isfinite(v) || (inclusive ? v < low : v <= low))
          return fmt::format("must be {} {}, got {}", inclusive ? ">=" : ">", low, text);
        return {};
      },
      inclusive ? "NUMBER >= " + fmt::format("{}", low) : "NUMBER > " + fmt::format("{}", low));
}
}  // namespace

int main(int argc, char** argv) {
  std::optional<MpiSession> mpi;
  try {
    mpi.emplace(argc, argv);
  } catch (const std::exception& e) {
    fmt::print(stderr, "lsm: error: {}\n", e.what());
    return lsm::exit_bad_input;
  }
  const lsm::RankRole& role = mpi->role;
  // The command as it was started (./build/lsm), so that the line to plot with can be pasted.
  const std::string self = std::strchr(argv[0], '/') ? argv[0] : "lsm";
  CLI::App app{"lsm: the lattice solid model of rock (bonds that break, friction, energy budget)"};
  app.set_version_flag("--version", std::string(lsm::version));
  app.require_subcommand(1);

  std::string scenario_path, out_dir;
  bool overwrite = false;
  int threads = lsm::default_threads();  // LSM_THREADS, else 1
  std::vector<std::string> overrides;
  auto* run = app.add_subcommand("run", "Run a scenario file and write its outputs to a folder");
  run->add_option("scenario", scenario_path, "Scenario file (TOML); `lsm keys` lists its keys")
      ->required();
  auto* out_option = run->add_option("-o,--out", out_dir, "Output folder (default: out/<scenario name>)");
  run->add_flag("--overwrite", overwrite, "Replace the files of a non-empty output folder");
  run->add_option("--set", overrides,
                  "Override a scenario key, e.g. --set time.steps=5000 (repeatable)")
      ->take_all();
  run->add_option("--threads", threads, "Threads to use (default: LSM_THREADS, else 1; results do not depend on it)")
      ->check(CLI::Range(1, 4096));
  bool plot_at_end = false;
  run->add_flag("--plot", plot_at_end, "Draw the figures at the end (lsm plot OUT)");

  std::string resume_dir;
  std::int64_t more_steps = -1;
  auto* resume = app.add_subcommand(
      "resume", "Continue the run in a folder from its last checkpoint (checkpoint.lsmc)");
  resume->add_option("dir", resume_dir, "Output folder of the run")->required();
  resume->add_option("--steps", more_steps,
                     "Run this many steps past the checkpoint (default: to the run's end)")
      ->check(CLI::Range(std::int64_t{0}, std::numeric_limits<std::int64_t>::max()));
  resume->add_option("--threads", threads, "Threads to use (default: LSM_THREADS, else 1; results do not depend on it)")
      ->check(CLI::Range(1, 4096));

  std::string calibrate_path;
  double target_E = 0, target_nu = 0, target_tensile = 0;
  std::vector<std::string> calibrate_overrides;
  auto* calibrate = app.add_subcommand(
      "calibrate", "Find the DEM's kn, ks (and bond strength) that give target moduli (and tensile "
                   "strength) on the scenario's packing, by running the elastic (and tension) experiment");
  calibrate->add_option("scenario", calibrate_path, "Scenario file (TOML) with the packing")->required();
  calibrate->add_option("--target-E", target_E, "Young's modulus (2D) to reach")->required()->check(number_above(0, false));
  calibrate->add_option("--target-nu", target_nu, "Poisson's ratio (2D) to reach, in (-1, 1)")->required()
      ->check(number_above(-1, false))
      ->check(CLI::Validator([](std::string& t) { return std::strtod(t.c_str(), nullptr) < 1 ? std::string{} : "must be < 1, got " + t; }, ""));
  calibrate->add_option("--target-tensile", target_tensile, "Tensile strength (peak stress in tension) to reach")
      ->check(number_above(0, false));
  calibrate->add_option("--set", calibrate_overrides, "Override a scenario key (repeatable)")->take_all();

  std::string plot_dir, plot_color, plot_snapshots, movie_format;
  bool movie = false;
  int movie_frames = 0;
  auto* plot = app.add_subcommand("plot", "Draw a run's figures into DIR/figures/*.png");
  plot->add_option("dir", plot_dir, "Output folder of the run")->required();
  plot->add_option("--color", plot_color,
                   "Colour particles by broken_bonds (default), speed, heat, a list or all");
  plot->add_option("--snapshots", plot_snapshots,
                   "Snapshots to picture: first, last, all or indices (default first,last)");
  plot->add_flag("--movie", movie, "Also animate the snapshots (GIF, or MP4 with ffmpeg)");
  plot->add_option("--movie-format", movie_format, "auto (default), gif or mp4");
  plot->add_option("--movie-frames", movie_frames, "At most this many frames (default 100)")
      ->check(CLI::Range(1, 100000));

  auto* keys = app.add_subcommand("keys", "Print every scenario key with its unit, default and range");

  if (argc >= 2 && argv[1][0] != '-') {  // (CLI11 would say only that a command is required)
    const std::string first = argv[1];
    bool known = false;
    for (const CLI::App* sc : app.get_subcommands({})) known = known || sc->get_name() == first;
    if (!known) {
      fmt::print(stderr, "lsm: error: unknown command '{}' (commands: run, resume, calibrate, plot, keys; see lsm --help)\n", first);
      return lsm::exit_bad_input;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    fmt::print(stderr, "lsm: error: {} (see lsm --help)\n", e.what());
    return lsm::exit_bad_input;
  }

  // LSM_THREADS where it gives the thread count (no --threads): else a typo ran on one thread unsaid.
  const bool env_threads = (*run && run->count("--threads") == 0) || (*resume && resume->count("--threads") == 0) || *calibrate;
  if (env_threads && lsm::threads_from_environment() < 0) {
    fmt::print(stderr, "lsm: error: LSM_THREADS: '{}' is not a thread count (a whole number from 1 to 4096)\n",
               std::getenv("LSM_THREADS"));
    return lsm::exit_bad_input;
  }
  if (*run || *resume || *calibrate) {
    struct sigaction sa {};
    sa.sa_handler = on_signal_outside_steps;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
  }
  try {
    if (*keys) {
      fmt::print("{}", lsm::schema_markdown());
      return 0;
    }
    if (*plot) {
      // Under mpirun rank 0 draws the figures; the others have nothing to do.
      if (role.rank != 0) return 0;
      mpi->end();
      std::vector<std::string> args;  // as --key=value: a value such as -1 stays a value
      if (!plot_color.empty()) args.push_back("--color=" + plot_color);
      if (!plot_snapshots.empty()) args.push_back("--snapshots=" + plot_snapshots);
      if (movie) args.push_back("--movie");
      if (!movie_format.empty()) args.push_back("--movie-format=" + movie_format);
      if (movie_frames > 0) args.push_back("--movie-frames=" + std::to_string(movie_frames));
      lsm::exec_plot(plot_dir, args);
    }
    if (*calibrate) {
      const lsm::Config c = lsm::load_scenario(calibrate_path, calibrate_overrides);
      lsm::CalibrationTargets t{.youngs_modulus = target_E, .poisson_ratio = target_nu, .tensile_strength = {}};
      if (target_tensile > 0) t.tensile_strength = target_tensile;
      lsm::CalibrationResult r;
      {
        const lsm::ScratchDir work("calibrate");  // the probe runs' files (each rank its own)
        r = lsm::calibrate_dem(c, t, work.path(), true, role);
      }
      mpi->report();
      fmt::print("lsm: calibrate: {} runs; reached E {:.6g} (target {:.6g}, {:+.2f}%), nu {:.6g} (target {:.6g}, {:+.2f}%)",
                 r.runs, r.youngs_modulus, target_E, 100 * (r.youngs_modulus / target_E - 1), r.poisson_ratio,
                 target_nu, 100 * (r.poisson_ratio / target_nu - 1));
      if (t.tensile_strength)
        fmt::print(", tensile strength {:.6g} (target {:.6g}, {:+.2f}%)", r.tensile_strength, target_tensile,
                   100 * (r.tensile_strength / target_tensile - 1));
      fmt::print("\nmodel = \"dem\"\n[dem]\nkn = {:.8g}\nks = {:.8g}   # ks/kn = {:.6g}\n", r.kn, r.ks, r.ks / r.kn);
      if (t.tensile_strength) fmt::print("tensile = {:.8g}\nshear = {:.8g}\n", r.bond_tensile, r.bond_tensile);
      return 0;
    }
    if (*resume) {
      lsm::RunOptions o;
      o.out_dir = resume_dir;
      o.threads = threads;
      o.mpi = role;
      const int code = lsm::resume_run(
          o, more_steps >= 0 ? std::optional<std::int64_t>(more_steps) : std::nullopt);
      mpi->report();
      if (code == lsm::exit_ok) fmt::print("plot with: {} plot {}\n", self, resume_dir);
      return code;
    }
    // (an empty --out, a variable that was not set, would write to out/<name> unsaid)
    if (out_option->count() > 0 && out_dir.empty())
      throw lsm::InputError("--out: the output folder is an empty name (leave --out out for out/<scenario name>)");
    const lsm::Config c = lsm::load_scenario(scenario_path, overrides);
    lsm::RunOptions o;
    o.out_dir = out_dir.empty() ? lsm::default_out_dir(c) : std::filesystem::path(out_dir);
    o.overwrite = overwrite;
    o.threads = threads;
    o.mpi = role;
    const int code = c.experiment == "dem-compare" ? lsm::run_dem_compare(c, o) : lsm::run_scenario(c, o);
    mpi->report();
    if (code != lsm::exit_ok) return code;
    if (plot_at_end && role.rank == 0) {
      mpi->end();
      lsm::exec_plot(o.out_dir.string(), {});
    }
    fmt::print("plot with: {} plot {}\n", self, o.out_dir.string());
    return code;
  } catch (const lsm::AgreedInputError& e) {  // (every rank has it: each ends normally)
    fmt::print(stderr, "lsm: error: {}\n", e.what());
    return lsm::exit_bad_input;
  } catch (const std::exception& e) {
    fmt::print(stderr, "lsm: error: {}\n", e.what());
    mpi->stop_all(lsm::exit_bad_input);
    return lsm::exit_bad_input;
  }
}
