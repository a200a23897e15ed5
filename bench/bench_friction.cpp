// Cost of the exact Coulomb friction solve on a compressed, quasi-statically sheared packing.
//
//   bench_friction [--nx N] [--ny N] [--steps N] [--seconds S] [--warmup N] [--mu MU]
//                  [--viscosity NU] [--dt DT] [--compression C] [--shear-speed V] [--rms V]
//                  [--tolerance T] [--max-sweeps N] [--polish-max N] [--only friction|frictionless]
//                  [--wall-mu MU] [--radius-spread S] [--trace 1] [--line-solves 0|1]
//                  [--state FILE] [--shuffle 0|1] [--rows 0|1] [--hilbert 0|1] [--threads N]
//
// An nx x ny triangular packing (default 256 x 256) of unbonded particles of radius r0/2 at spacing
// (1 - C) r0 (default C = 0.01: every neighbour pair overlaps by C r0), periodic in x, free in y,
// between two walls: the bottom one at rest, the top one sliding along +x at --shear-speed (default
// 1e-3 r0/sqrt(m/k)). Each wall overlaps its row by the amount that balances the packing's
// vertical stress, so the packing starts in equilibrium, compressed, and the moving wall shears it
// through friction. mu (default 0.5) is the particles' and the walls' static and dynamic friction;
// viscosity nu = 0.05 keeps the shear quasi-static; dt = 0.2. --wall-mu sets the walls' friction
// apart from the particles'; --radius-spread S gives radii r0/2 (1 + S u), u uniform in [-1, 1]
// (a fixed sequence), to break the crystal's symmetry.
//
// The shear is quasi-static (inertial number about (1e-3 / 222) r0 / sqrt(P/rho) = 5e-5), but at
// yield in every layer, so most contacts slip: a crystal of non-rotating discs held at all six
// contacts is rigid (three tangential constraints per particle against two degrees of freedom;
// only translation and isotropic compression keep t.L.d = 0 along all three directions), so any
// shear strain is slip; and the top wall's grip mu N_wall equals each row interface's,
// 2 mu N sin 60, so the slip is spread over all interfaces. The held set (the horizontal contacts
// and some more, about 40%) must then balance a slip pattern that reshuffles, which Gauss-Seidel
// does slowly at tight tolerances. --wall-mu 0.25 is the other extreme: the wall slides over the
// packing and 99.7% of contacts stay held; warm starts then settle a 64 x 64 solve in about 4
// sweeps, but at 256 x 256 the held network's slow modes still take over 1000 sweeps at 1e-10.
//
// Runs --warmup steps (default 50), then times steps until --seconds of wall time (default 5) or
// exactly --steps; then builds the identical packing with mu = 0 and times the same number of
// steps (more if they take under a second, for a steady timing; the cost is compared per step). Reports particle-steps/s of each (wall and thread cpu time), their cost ratio, the share
// of the friction run's time in the friction path (contact build + solve, phase_times().friction),
// the sweeps per solve and the unconverged solves, and the contacts per particle (a particle pair
// counts for both particles, a wall contact for its particle), the friction path's parts per
// step (wall time: Simulation::friction_times()) and a hash of the end state (positions and
// velocities: equal hashes, equal bits). The rest of the friction kick
// (start velocities, contact memory, heat and work) is counted by the stepper as integration.
//
// --only friction|frictionless runs one of the two (for profiling: perf record -e cpu-clock -g).
// --state FILE keeps the friction run's state after the warm-up in a checkpoint (for the same
// options): read from FILE when it exists, so the warm-up (minutes at 256 x 256: its first solves
// start from rest) is skipped, else written there after it. For before/after timings. The
// solver options (--tolerance, --max-sweeps, --relaxation, --polish-max, --line-solves) are this run's, not FILE's.
// --threads N runs the steps on N threads (default LSM_THREADS, else 1; results do not depend on it).
// --trace 1 prints each timed step of the friction run: its time, sweeps and contact states.
// --shuffle 1 renumbers the particles at random before the timing, --rows 1 / --hilbert 1 then in
// rows of cells / along the Hilbert curve (bench_order.hpp): the cost of the particles' order.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "bench_cli.hpp"
#include "bench_clock.hpp"
#include "bench_order.hpp"
#include "lsm/core/error.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/model/build.hpp"
#include "lsm/output/checkpoint.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"
#include "lsm/stepper/simulation.hpp"

namespace {

using lsm::bench::thread_cpu_seconds;

struct Options {
  int nx = 256, ny = 256;
  std::int64_t steps = 0;      // 0: as many as fit in `seconds` (friction run; frictionless the same)
  double seconds = 5.0;
  int warmup = 50;
  double mu = 0.5, viscosity = 0.05, dt = 0.2, compression = 0.01, shear_speed = 1e-3, rms = 0.0;
  double wall_mu = -1;         // < 0: mu
  double radius_spread = 0;    // radii r0/2 (1 + spread u), u uniform in [-1, 1]
  double tolerance = -1;       // < 0: Config's default
  long long max_sweeps = -1, polish_max = -1;
  double relaxation = -1;
  bool line_solves = true;     // FrictionParams::line_solves
  bool trace = false;          // print every timed step of the friction run
  lsm::bench::OrderOptions order;  // --shuffle, --hilbert
  std::string only;            // "", "friction" or "frictionless"
  std::string state;           // checkpoint of the friction run after its warm-up ("": none)
};

Options parse(int argc, char** argv) {
  Options o;
  CLI::App app{"bench_friction: the sheared frictional packing against the same packing frictionless"};
  app.add_option("--nx", o.nx, "particles per row (>= 4)");
  app.add_option("--ny", o.ny, "rows (>= 4, even)");
  app.add_option("--steps", o.steps, "timed steps (0: as many as fit in --seconds)");
  app.add_option("--seconds", o.seconds, "wall time of the friction run");
  app.add_option("--warmup", o.warmup, "steps before the timing");
  app.add_option("--mu", o.mu, "friction coefficient (0: frictionless only)");
  app.add_option("--viscosity", o.viscosity, "viscous damping nu");
  app.add_option("--dt", o.dt, "time step");
  app.add_option("--compression", o.compression, "overlap of neighbours / r0, in [0, 0.04)");
  app.add_option("--shear-speed", o.shear_speed, "top wall speed");
  app.add_option("--rms", o.rms, "initial random velocity");
  app.add_option("--tolerance", o.tolerance, "friction solve tolerance (< 0: the default)");
  app.add_option("--max-sweeps", o.max_sweeps, "sweeps per pass (< 0: the default)");
  app.add_option("--relaxation", o.relaxation, "over-relaxation of the sweeps after the eighth of a pass (< 0: the default)");
  app.add_option("--polish-max", o.polish_max, "exact-solve size limit (< 0: the default)");
  app.add_option("--only", o.only, "run one of the two")->check(CLI::IsMember({"friction", "frictionless"}));
  app.add_option("--wall-mu", o.wall_mu, "walls' friction (< 0: mu)");
  app.add_option("--radius-spread", o.radius_spread, "radii r0/2 (1 + spread u), u in [-1, 1]");
  app.add_option("--trace", o.trace, "print every timed step (0|1)");
  app.add_option("--line-solves", o.line_solves, "line solves between sweeps (0|1)");
  o.order.add_to(app);
  app.add_option("--state", o.state, "checkpoint of the warmed-up friction run (read, or written)");
  lsm::bench::parse_with_threads(app, argc, argv);
  if (o.nx < 4 || o.ny < 4 || o.ny % 2 != 0 || o.steps < 0 || o.warmup < 0 ||
      !(o.compression >= 0 && o.compression < 0.04) || !(o.mu >= 0)) {
    std::fprintf(stderr, "bench_friction: need nx, ny >= 4, ny even, 0 <= compression < 0.04, mu >= 0\n");
    std::exit(2);
  }
  return o;
}

// The packing: rows of nx particles at spacing s = (1 - C) r0, odd rows shifted by s/2, every
// neighbour pair overlapping by C r0; walls below and above.
lsm::Config packing_config(const Options& o, double mu) {
  lsm::Config c;
  c.name = "bench_friction";
  const double r0 = 1.0, rad = 0.5 * r0, s = (1.0 - o.compression) * r0;
  const double row = s * std::numbers::sqrt3 / 2.0;
  c.particles.reserve(static_cast<std::size_t>(o.nx) * o.ny);
  std::uint64_t seed = 12345;
  auto uniform = [&] {  // in [-1, 1), a fixed sequence
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(seed >> 11) * 0x1.0p-52 - 1.0;
  };
  for (int b = 0; b < o.ny; ++b)
    for (int i = 0; i < o.nx; ++i)
      c.particles.push_back(lsm::ParticleSpec{.x = i * s + ((b % 2) ? 0.5 * s : 0.0),
                                              .y = b * row,
                                              .radius = rad * (1.0 + o.radius_spread * uniform()),
                                              .mass = 1.0});
  c.lattice_bonds = false;
  c.boundary_x = lsm::Boundary::periodic;
  c.boundary_y = lsm::Boundary::free;
  const double y_top = (o.ny - 1) * row;
  c.box = std::array<double, 4>{-0.25 * s, -r0, -0.25 * s + o.nx * s, y_top + r0};
  // A boundary row's particle has two neighbours inward, each pushing it out with k C r0 sin 60;
  // the wall's k (r - d) balances that.
  const double wall_overlap = 2.0 * c.contact_k * o.compression * r0 * std::numbers::sqrt3 / 2.0;
  lsm::WallSpec bottom;
  bottom.name = "bottom";
  bottom.point = {0.0, -(rad - wall_overlap)};
  bottom.normal = {0.0, 1.0};
  lsm::WallSpec top;
  top.name = "top";
  top.point = {0.0, y_top + (rad - wall_overlap)};
  top.normal = {0.0, -1.0};
  top.velocity = {o.shear_speed, 0.0};
  if (o.wall_mu >= 0 && mu > 0) {
    for (lsm::WallSpec* w : {&bottom, &top}) w->mu_s = w->mu_d = o.wall_mu;
  }
  c.walls = {bottom, top};
  c.mu_s = c.mu_d = mu;  // the walls default to the same
  c.viscosity = o.viscosity;
  c.dt = o.dt;
  c.initial_velocity_rms = o.rms;
  if (o.tolerance >= 0) c.friction_tolerance = o.tolerance;
  if (o.max_sweeps >= 0) c.friction_max_sweeps = o.max_sweeps;
  if (o.relaxation >= 0) c.friction_relaxation = o.relaxation;
  if (o.polish_max >= 0) c.friction_polish_max = o.polish_max;
  return c;
}

// Touching contacts at the current positions, from the neighbour list (the friction run's
// contacts() holds the same, but the frictionless run builds none).
struct ContactCount {
  std::int64_t pairs = 0, wall = 0, listed = 0;  // listed: the neighbour list's pairs
  double per_particle(std::size_t n) const {
    return (2.0 * static_cast<double>(pairs) + static_cast<double>(wall)) / static_cast<double>(n);
  }
};

ContactCount count_contacts(const lsm::Simulation& sim) {
  const lsm::Model& m = sim.model();
  const lsm::ParticleStore& p = m.particles;
  const lsm::PairList& pl = sim.neighbours().pairs();
  const double lx = m.box.length[0], ly = m.box.length[1];
  ContactCount c;
  c.listed = static_cast<std::int64_t>(pl.size());
  for (std::size_t q = 0; q < pl.size(); ++q) {
    const double dx = p.x[pl.j[q]] - p.x[pl.i[q]] + pl.image_x[q] * lx;
    const double dy = p.y[pl.j[q]] - p.y[pl.i[q]] + pl.image_y[q] * ly;
    if (dx * dx + dy * dy < pl.r0[q] * pl.r0[q]) ++c.pairs;
  }
  for (std::size_t w = 0; w < m.walls.size(); ++w)
    for (lsm::Index i : sim.neighbours().walls()[w].particle)
      if (m.walls[w].distance(p.x[i], p.y[i], sim.time()) < p.radius[i]) ++c.wall;
  return c;
}

struct RunResult {
  bool ran = false;
  std::int64_t steps = 0;
  double wall = 0, cpu = 0;          // seconds over the timed steps
  lsm::PhaseTimes phases;            // over the timed steps
  lsm::FrictionTimes ftimes;         // over the timed steps
  std::int64_t solves = 0, sweeps = 0, unconverged = 0;
  int sweeps_max = 0;                // over the whole run, warm-up included
  std::int64_t counts[lsm::contact_state_count] = {0, 0, 0, 0, 0};
  ContactCount contacts;             // at the end
  std::size_t solver_contacts = 0;   // contacts().size() at the end (friction run)
  std::size_t particles = 0;
  std::int64_t sorts = 0;            // renumberings in the timed steps (neighbour.sort)
  double p10_step = 0;               // 10th percentile of single-step wall times
  double wall_travel = 0;
  std::uint64_t state_hash = 0;      // of positions and velocities at the end: same bits, same run
  std::string unstable;

  double rate() const { return static_cast<double>(particles) * steps / wall; }
  double cpu_rate() const { return static_cast<double>(particles) * steps / cpu; }
};

// Times `steps` steps after the warm-up, or (steps = 0) as many as fit in `seconds`; with both,
// at least `steps` and at least `seconds`.
RunResult run(const Options& o, double mu, std::int64_t steps, double seconds) {
  using clock = std::chrono::steady_clock;
  RunResult r;
  r.ran = true;
  const lsm::Config cfg = packing_config(o, mu);
  lsm::StepParams params = lsm::step_params(cfg);
  params.friction.line_solves = o.line_solves;
  std::optional<lsm::Simulation> made;
  const bool keep = mu > 0 && !o.state.empty();
  if (keep && std::filesystem::exists(o.state)) {
    made = std::move(lsm::read_checkpoint(o.state).sim);
    made->set_friction_params(params.friction);  // this run's solver options, not the kept ones
  } else {
    made.emplace(lsm::build_model(cfg), params);
    for (int w = 0; w < o.warmup; ++w) made->step(false);
    if (keep) {
      lsm::RunProgress none;  // only the simulation is wanted back
      made->complete_pair_memory();
      lsm::write_checkpoint(o.state, cfg.resolved_toml, *made, none);
    }
  }
  lsm::Simulation& sim = *made;
  o.order.apply(sim);
  r.particles = sim.model().particles.size();
  const lsm::PhaseTimes ph0 = sim.phase_times();
  const lsm::FrictionTotals ft0 = sim.friction_totals();
  const lsm::FrictionTimes fs0 = sim.friction_times();
  const std::int64_t sorts0 = sim.particle_sorts();
  std::vector<double> step_seconds;
  const double c0 = thread_cpu_seconds();
  const auto t0 = clock::now();
  auto last = t0;
  double elapsed = 0;
  do {
    const lsm::FrictionTotals before = sim.friction_totals();
    const double fric_before = sim.phase_times().friction;
    sim.step(false);
    ++r.steps;
    const auto now = clock::now();
    step_seconds.push_back(std::chrono::duration<double>(now - last).count());
    if (o.trace && mu > 0) {
      const lsm::FrictionTotals& a = sim.friction_totals();
      std::printf("  step %lld: %.3f ms (friction %.3f ms), %lld sweeps in %lld solves, "
                  "%zu contacts, stick %lld slip %lld start %lld stop %lld bounce %lld\n",
                  static_cast<long long>(sim.step_count()), 1e3 * step_seconds.back(),
                  1e3 * (sim.phase_times().friction - fric_before),
                  static_cast<long long>(a.sweeps - before.sweeps),
                  static_cast<long long>(a.solves - before.solves), sim.contacts().size(),
                  static_cast<long long>(a.counts[0] - before.counts[0]),
                  static_cast<long long>(a.counts[1] - before.counts[1]),
                  static_cast<long long>(a.counts[2] - before.counts[2]),
                  static_cast<long long>(a.counts[3] - before.counts[3]),
                  static_cast<long long>(a.counts[4] - before.counts[4]));
    }
    last = now;
    elapsed = std::chrono::duration<double>(now - t0).count();
  } while (r.steps < steps || (seconds > 0 && elapsed < seconds));
  r.cpu = thread_cpu_seconds() - c0;
  r.wall = elapsed;
  const lsm::PhaseTimes& ph = sim.phase_times();
  r.phases = {ph.forces - ph0.forces, ph.friction - ph0.friction, ph.neighbour - ph0.neighbour,
              ph.integration - ph0.integration};
  const lsm::FrictionTimes& fs = sim.friction_times();
  r.ftimes = {fs.build - fs0.build, fs.start - fs0.start, fs.sweeps - fs0.sweeps, fs.lines - fs0.lines,
              fs.polish - fs0.polish, fs.classify - fs0.classify, fs.write_back - fs0.write_back,
              fs.line_build - fs0.line_build, fs.carried - fs0.carried, fs.builds - fs0.builds,
              fs.kept - fs0.kept};
  const lsm::FrictionTotals& ft = sim.friction_totals();
  r.solves = ft.solves - ft0.solves;
  r.sweeps = ft.sweeps - ft0.sweeps;
  r.unconverged = ft.unconverged - ft0.unconverged;
  r.sweeps_max = ft.sweeps_max;
  for (int s = 0; s < lsm::contact_state_count; ++s) r.counts[s] = ft.counts[s] - ft0.counts[s];
  r.contacts = count_contacts(sim);
  r.solver_contacts = sim.contacts().size();
  r.sorts = sim.particle_sorts() - sorts0;
  std::sort(step_seconds.begin(), step_seconds.end());
  r.p10_step = step_seconds[step_seconds.size() / 10];
  r.wall_travel = o.shear_speed * sim.time();
  {
    const lsm::ParticleStore& p = sim.model().particles;
    std::uint64_t hsh = 1469598103934665603ULL;  // FNV-1a over the bits
    for (const auto* v : {&p.x, &p.y, &p.vx, &p.vy})
      for (double d : *v) {
        std::uint64_t bits;
        std::memcpy(&bits, &d, sizeof bits);
        hsh = (hsh ^ bits) * 1099511628211ULL;
      }
    r.state_hash = hsh;
  }
  if (auto inst = sim.check_stability(true))
    r.unstable = "step " + std::to_string(inst->step) + ": " + inst->what;
  return r;
}

void report(const char* label, const RunResult& r) {
  const double n = static_cast<double>(r.particles), tot = r.phases.total();
  std::printf("%s run: %lld steps in %.3f s (%.3f ms/step): %.4g particle-steps/s (cpu %.3f s, "
              "%.4g per cpu-second; 10th-percentile step %.3f ms, %.4g)\n",
              label, static_cast<long long>(r.steps), r.wall, 1e3 * r.wall / r.steps, r.rate(),
              r.cpu, r.cpu_rate(), 1e3 * r.p10_step, n / r.p10_step);
  std::printf("  phases               forces %.1f%%, friction %.1f%%, neighbour %.1f%%, "
              "integration %.1f%% (of %.3f s)\n",
              100 * r.phases.forces / tot, 100 * r.phases.friction / tot,
              100 * r.phases.neighbour / tot, 100 * r.phases.integration / tot, tot);
  std::printf("  contacts             %lld pairs (of %lld listed) + %lld wall = %.3f per particle (end of run)\n",
              static_cast<long long>(r.contacts.pairs), static_cast<long long>(r.contacts.listed),
              static_cast<long long>(r.contacts.wall), r.contacts.per_particle(r.particles));
  if (r.solves > 0) {
    const double kicks = static_cast<double>(r.counts[0] + r.counts[1] + r.counts[2] + r.counts[3] +
                                             r.counts[4]);
    std::printf("  friction solves      %lld: %.2f sweeps per solve (max %d over the run), "
                "%lld unconverged, %lld from the last one's warm start; %zu contacts in the last solve\n",
                static_cast<long long>(r.solves), static_cast<double>(r.sweeps) / r.solves,
                r.sweeps_max, static_cast<long long>(r.unconverged),
                static_cast<long long>(r.ftimes.carried), r.solver_contacts);
    const double ms = 1e3 / static_cast<double>(r.steps), sw = static_cast<double>(r.sweeps);
    const lsm::FrictionTimes& f = r.ftimes;
    std::printf("  friction ms/step     contact build %.2f, first pass %.2f, sweeps %.2f (%.2f per "
                "sweep), line passes %.2f (line build %.2f), exact solves %.2f, classification %.2f, "
                "write-back %.2f\n",
                f.build * ms, f.start * ms, f.sweeps * ms, sw > 0 ? 1e3 * f.sweeps / sw : 0.0,
                f.lines * ms, f.line_build * ms, f.polish * ms, f.classify * ms, f.write_back * ms);
    std::printf("  contact builds       %lld, %lld of them with the last one's contacts (geometry and memory alone); "
                "%lld renumberings of the particles\n",
                static_cast<long long>(f.builds), static_cast<long long>(f.kept), static_cast<long long>(r.sorts));
    std::printf("  contact-kicks        ");
    for (int s = 0; s < lsm::contact_state_count; ++s)
      std::printf("%s %.3g%%%s", lsm::contact_state_names[s], 100.0 * r.counts[s] / kicks,
                  s + 1 < lsm::contact_state_count ? ", " : "\n");
  }
  std::printf("  state hash           %016llx (positions and velocities at the end)\n",
              static_cast<unsigned long long>(r.state_hash));
  if (!r.unstable.empty()) std::printf("  WARNING: unstable at %s\n", r.unstable.c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  std::printf("bench_friction: %dx%d unbonded packing, spacing %.4g r0 (compression %.3g) between "
              "walls, top wall sliding at %.3g; mu %.3g, nu %.3g, dt %.3g, %d warm-up steps, %d threads\n",
              o.nx, o.ny, 1.0 - o.compression, o.compression, o.shear_speed, o.mu, o.viscosity,
              o.dt, o.warmup, lsm::threads());
  std::fflush(stdout);
  RunResult fr, fl;
  try {
    if (o.only != "frictionless") {
      fr = run(o, o.mu, o.steps, o.steps > 0 ? 0.0 : o.seconds);
      report("friction", fr);
    }
    if (o.only != "friction") {
      // The same steps as the friction run, and at least a second of them for a steady timing.
      fl = fr.ran ? run(o, 0.0, fr.steps, std::min(1.0, o.seconds))
                  : run(o, 0.0, o.steps, o.steps > 0 ? 0.0 : o.seconds);
      report("frictionless", fl);
    }
  } catch (const lsm::InputError& e) {
    std::fprintf(stderr, "bench_friction: %s\n", e.what());
    return 2;
  }
  if (!fr.ran || !fl.ran) return 0;

  const double cpp = fr.contacts.per_particle(fr.particles);
  const double cost = (fr.wall / fr.steps) / (fl.wall / fl.steps);
  const double cpu_cost = (fr.cpu / fr.steps) / (fl.cpu / fl.steps);
  const double p10_cost = fr.p10_step / fl.p10_step;
  const double share = fr.phases.friction / fr.phases.total();
  const double sweeps = fr.solves > 0 ? static_cast<double>(fr.sweeps) / fr.solves : 0.0;
  std::printf("cost                 %.2fx per step by wall time, %.2fx by cpu time, %.2fx by "
              "10th-percentile step\n",
              cost, cpu_cost, p10_cost);
  std::printf("top wall travel      %.4g r0 by the end (shear strain %.3g)\n", fr.wall_travel,
              fr.wall_travel / ((o.ny - 1) * (1.0 - o.compression) * std::numbers::sqrt3 / 2.0));
  if (cpp < 5.0) std::printf("  WARNING: %.2f contacts per particle, below the 5 asked for\n", cpp);
  if (fr.unconverged > 0)
    std::printf("  WARNING: %lld friction solves did not converge\n",
                static_cast<long long>(fr.unconverged));
  std::printf("bench_friction: %dx%d sheared packing, %.1f contacts/particle: friction %.2g "
              "particle-steps/s, frictionless %.2g, cost %.3gx (target <= 3x), friction solve %.0f%% "
              "of the time, %.3g sweeps per solve\n",
              o.nx, o.ny, cpp, fr.rate(), fl.rate(), cost, 100 * share, sweeps);
  return 0;
}
