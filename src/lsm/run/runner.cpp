#include "lsm/run/runner.hpp"

#include <algorithm>
#include <chrono>
#include <fmt/format.h>
#include <sstream>
#include <toml++/toml.h>

#include "lsm/core/error.hpp"
#include "lsm/version.hpp"
#include "lsm/model/build.hpp"
#include "lsm/output/files.hpp"
#include "lsm/stepper/stability.hpp"

namespace lsm {

StepParams step_params(const Config& c) {
  StepParams p;
  p.dt = c.dt;
  p.skin = c.skin;
  p.adaptive = c.adaptive;
  p.alpha = c.dt_alpha;
  p.dt_min = c.dt_min;
  p.refine_fraction = c.refine_fraction;
  p.friction.tolerance = c.friction_tolerance;
  p.friction.max_sweeps = static_cast<int>(c.friction_max_sweeps);
  p.friction.polish_max = static_cast<std::size_t>(c.friction_polish_max);
  return p;
}

Simulation make_simulation(const Config& c) {
  Simulation sim(build_model(c), step_params(c));
  const StabilityLimit lim = stability_limit(sim.model(), sim.neighbours().pairs());
  if (c.dt >= lim.dt_limit)
    throw InputError(fmt::format("time.dt: {} is above the stability limit {:.4g} sqrt(m/k) "
                                 "(omega_max {:.4g}, set by particle {})",
                                 c.dt, lim.dt_limit, lim.omega_max,
                                 sim.model().particles.gid[lim.stiffest]));
  return sim;
}

namespace {

std::string summary_json(const Config& c, const Simulation& sim, const EnergyBalance& bal,
                         double wall, int threads) {
  toml::table t;
  t.insert("particles", static_cast<std::int64_t>(sim.model().particles.n_owned));
  t.insert("steps", sim.step_count());
  t.insert("simulated_time", sim.time());
  t.insert("wall_seconds", wall);
  t.insert("particle_steps_per_second",
           wall > 0 ? static_cast<double>(sim.model().particles.n_owned) * sim.step_count() / wall : 0.0);
  t.insert("energy_balance_error_max", bal.max_corrected());
  t.insert("energy_balance_error_final", bal.last().corrected);
  t.insert("energy_balance_error_raw_max", bal.max_raw());
  t.insert("energy_balance_error_raw_final", bal.last().raw);
  t.insert("broken_bonds", sim.broken_bonds());
  t.insert("initial_bonds", sim.model().initial_bonds);
  t.insert("neighbour_rebuilds", sim.neighbours().builds());
  t.insert("units", "model (r0 = 1, m = 1, k = 1, time in sqrt(m/k))");
  toml::table prov;
  prov.insert("version", std::string(version));
  prov.insert("git_commit", std::string(git_commit));
  prov.insert("build_type", std::string(build_type));
  prov.insert("threads", threads);
  prov.insert("ranks", 1);
  prov.insert("seed", static_cast<std::int64_t>(c.seed));
  if (!c.resolved_toml.empty()) {
    try {
      prov.insert("scenario", toml::parse(c.resolved_toml));
    } catch (const toml::parse_error&) {
      prov.insert("scenario", c.resolved_toml);
    }
  }
  t.insert("provenance", std::move(prov));
  std::ostringstream os;
  os << toml::json_formatter{t} << "\n";
  return os.str();
}

}  // namespace

int run_scenario(const Config& c, const RunOptions& o) {
  using clock = std::chrono::steady_clock;
  Simulation sim = make_simulation(c);  // all input checks happen before any file is touched
  prepare_output_dir(o.out_dir, o.overwrite);
  EnergyCsv energy_csv(o.out_dir / "energy.csv");
  // A relative balance error means nothing while every energy is at round-off level (a lattice
  // at rest): the denominator never drops below a floor far above round-off, far below motion.
  const double spacing = sim.model().typical_spacing;
  EnergyBalance balance(1e-20 * static_cast<double>(sim.model().particles.n_owned) *
                        std::max(c.bond_k, c.contact_k) * spacing * spacing);
  const auto start = clock::now();
  auto last_progress = start;
  auto sample = [&] {
    const EnergySample s = sim.energy();
    const auto e = balance.update(s);
    energy_csv.write(s, e);
    return e;
  };
  sample();
  for (std::int64_t n = 1; n <= c.steps; ++n) {
    const bool sample_now = n % c.energy_interval == 0 || n == c.steps;
    sim.step(sample_now);
    if (auto bad = sim.check_stability()) {
      energy_csv.flush();
      fmt::print(stderr, "lsm: unstable at step {}, particle {}: {}\n", bad->step, bad->particle,
                 bad->what);
      return exit_unstable;
    }
    if (sample_now) {
      const auto e = sample();
      if (e.corrected > c.runaway_factor) {
        energy_csv.flush();
        fmt::print(stderr, "lsm: unstable at step {}: runaway energy, balance error {:.3g} above "
                   "check.runaway {:.3g}\n", n, e.corrected, c.runaway_factor);
        return exit_unstable;
      }
      const auto now = clock::now();
      if (c.progress_seconds > 0 &&
          std::chrono::duration<double>(now - last_progress).count() >= c.progress_seconds) {
        const double el = std::chrono::duration<double>(now - start).count();
        const double rate = n / el;
        fmt::print(stderr, "step {}/{}  {:.3g} steps/s  {:.0f} s left  balance error {:.2e}\n", n,
                   c.steps, rate, (c.steps - n) / rate, e.corrected);
        last_progress = now;
      }
    }
  }
  energy_csv.flush();
  const double wall = std::chrono::duration<double>(clock::now() - start).count();
  write_file_atomic(o.out_dir / "summary.json", summary_json(c, sim, balance, wall, o.threads));
  fmt::print("lsm: {} steps of {} particles in {:.2f} s; output in {}\n", sim.step_count(),
             sim.model().particles.n_owned, wall, o.out_dir.string());
  return exit_ok;
}

}  // namespace lsm
