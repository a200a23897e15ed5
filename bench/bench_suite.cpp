// The benchmark suite of issue 8: three workloads at three sizes, one line of figures each.
//
//   bench_suite [--cases lattice,friction,fracture] [--sizes 64k,256k,1M] [--threads N]
//               [--seconds S | --steps N] [--speedup 0|1] [--output-interval N] [--friction-warmup N]
//               [--friction-sizes 64k,256k,1M] [--chain 0|1]
//
// lattice   bonded periodic triangular lattice with viscosity (nu 0.01, rms velocity 0.01, dt 0.2),
//           unbreakable: no contacts, the bond loop and the kicks (bench_lattice's workload).
// friction  bench_friction's sheared packing (its defaults: unbonded triangular packing compressed
//           by 1%, 6 contacts per particle, periodic in x between walls, the top one sliding at
//           1e-3, mu 0.5, nu 0.05, tolerance 1e-10, line solves on).
// fracture  the bonded lattice stretched at once by a cell strain of 0.6% along x, bonds with
//           Weibull strengths (mean eps_c 0.01, shape 4): the weakest break, cracks grow and the
//           broken pairs become contacts (frictionless), so bond breaking and the pair list work.
//
// Sizes: 64k = 256 x 256, 256k = 512 x 512, 1M = 1024 x 1024 particles; the friction case runs
// at --friction-sizes (default 64k only: its first solves start from rest and take minutes above
// that; --friction-warmup steps, default 160, before timing: with fewer the larger packings are
// still settling from rest and take many more sweeps a solve). Each case warms up, then
// steps for --seconds of wall time (default 3; at least 3 steps) with an energy sample written to
// a file every --output-interval steps (default 100, as output.energy_interval), as a run does.
// Per case it prints: particle-steps/s by wall time, per core (divided by the threads), memory per
// particle (capacities of the particle store, bonds, pair list and friction contacts; the heap in
// use at the end less before the build, everything the simulation holds, which the target and the
// cost model take; and the VmRSS growth over building the simulation), and the share of the step time in forces /
// friction (contact build + solve) / neighbour search / integration (kicks, drift, the rest of
// the friction kick) / output (the phase timers of Simulation::phase_times and the bench's own
// around the energy sample). --speedup 1 (default) also times the 1M lattice on 1 and 2 threads:
// one run each, then in turn, 10 steps on each count by turns in one simulation (the target's
// figure: the machine's speed changes fall on both). --chain 0 runs every pass apart.
// At the end: the targets of issue 8, met or not.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <malloc.h>
#include <map>
#include <numbers>
#include <string>
#include <unistd.h>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "bench_clock.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/model/build.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"
#include "lsm/stepper/bond_kernels.hpp"
#include "lsm/stepper/simulation.hpp"

namespace {

using lsm::bench::process_cpu_seconds;
using lsm::bench::vm_rss_bytes;

using clock_type = std::chrono::steady_clock;

struct Options {
  std::vector<std::string> cases{"lattice", "friction", "fracture"};
  std::vector<int> sides{256, 512, 1024};
  int threads = 1;
  double seconds = 3.0;
  std::int64_t steps = 0;  // > 0: exactly this many timed steps (same work for before/after runs)
  bool speedup = true;
  std::int64_t output_interval = 100;
  // The friction packing's first solves start from rest (at 64k: 26 and 13 cpu seconds, then
  // ~170 sweeps per solve for a few steps), so it warms up longer and runs at 64k unless asked;
  // 160 steps let even the 1M packing shear steadily (after 60 it took 8x the sweeps a solve).
  int friction_warmup = 160;
  std::vector<int> friction_sides{256};
  bool chain = true;  // steps between samples chained (Simulation::step's next_follows)
};

Options parse(int argc, char** argv) {
  Options o;
  CLI::App app{"bench_suite: bonded lattice, sheared frictional packing and fracture at 64k, 256k, 1M"};
  const std::map<std::string, int> side_of{{"16k", 128}, {"64k", 256}, {"256k", 512}, {"1M", 1024}};
  std::vector<std::string> sizes, friction_sizes;
  app.add_option("--cases", o.cases, "workloads, comma-separated")
      ->delimiter(',')->check(CLI::IsMember({"lattice", "friction", "fracture"}));
  app.add_option("--sizes", sizes, "sizes of lattice and fracture")->delimiter(',')->check(CLI::IsMember(side_of));
  app.add_option("--friction-sizes", friction_sizes, "sizes of the frictional packing (default 64k)")
      ->delimiter(',')->check(CLI::IsMember(side_of));
  app.add_option("--threads", o.threads, "threads")->check(CLI::Range(1, 4096));
  app.add_option("--seconds", o.seconds, "wall time a measurement");
  app.add_option("--steps", o.steps, "exactly this many timed steps (same work for before/after runs)");
  app.add_option("--speedup", o.speedup, "the 1M lattice on 1 and 2 threads (0|1)");
  app.add_option("--output-interval", o.output_interval, "steps between samples")->check(CLI::PositiveNumber);
  app.add_option("--friction-warmup", o.friction_warmup, "warm-up steps of the frictional packing");
  app.add_option("--chain", o.chain, "chained steps between samples (0|1)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    std::exit(app.exit(e) == 0 ? 0 : 2);
  }
  if (!sizes.empty()) {
    o.sides.clear();
    for (const auto& z : sizes) o.sides.push_back(side_of.at(z));
  }
  if (!friction_sizes.empty()) {
    o.friction_sides.clear();
    for (const auto& z : friction_sizes) o.friction_sides.push_back(side_of.at(z));
  }
  return o;
}

lsm::Config lattice_config(int side) {
  lsm::Config c;
  c.name = "bench_suite_lattice";
  c.lattice = lsm::LatticeConfig{};
  c.lattice->nx = side;
  c.lattice->ny = side;
  c.boundary_x = c.boundary_y = lsm::Boundary::periodic;
  c.viscosity = 0.01;
  c.dt = 0.2;
  c.initial_velocity_rms = 0.01;
  return c;
}

lsm::Config fracture_config(int side) {
  lsm::Config c = lattice_config(side);
  c.name = "bench_suite_fracture";
  c.bond_eps_c = 0.01;
  c.bond_weibull_shape = 4.0;
  c.cell_strain = {0.006, 0.0, 0.0};
  return c;
}

// bench_friction's packing at its defaults (see bench/bench_friction.cpp for why it is at yield).
lsm::Config friction_config(int side) {
  lsm::Config c;
  c.name = "bench_suite_friction";
  const double compression = 0.01, r0 = 1.0, rad = 0.5 * r0, s = (1.0 - compression) * r0;
  const double row = s * std::numbers::sqrt3 / 2.0;
  c.particles.reserve(static_cast<std::size_t>(side) * side);
  for (int b = 0; b < side; ++b)
    for (int i = 0; i < side; ++i)
      c.particles.push_back(lsm::ParticleSpec{
          .x = i * s + ((b % 2) ? 0.5 * s : 0.0), .y = b * row, .radius = rad, .mass = 1.0});
  c.lattice_bonds = false;
  c.boundary_x = lsm::Boundary::periodic;
  c.boundary_y = lsm::Boundary::free;
  const double y_top = (side - 1) * row;
  c.box = std::array<double, 4>{-0.25 * s, -r0, -0.25 * s + side * s, y_top + r0};
  const double wall_overlap = 2.0 * c.contact_k * compression * r0 * std::numbers::sqrt3 / 2.0;
  lsm::WallSpec bottom;
  bottom.name = "bottom";
  bottom.point = {0.0, -(rad - wall_overlap)};
  bottom.normal = {0.0, 1.0};
  lsm::WallSpec top;
  top.name = "top";
  top.point = {0.0, y_top + (rad - wall_overlap)};
  top.normal = {0.0, -1.0};
  top.velocity = {1e-3, 0.0};
  c.walls = {bottom, top};
  c.mu_s = c.mu_d = 0.5;
  c.viscosity = 0.05;
  c.dt = 0.2;
  return c;
}

template <class T> std::size_t bytes(const std::vector<T>& v) { return v.capacity() * sizeof(T); }

// Heap in use (glibc: small blocks and mmapped ones): its growth over building and running a case
// counts everything the simulation holds, the solvers' scratch included, which state_bytes omits.
std::size_t heap_bytes() {
  const struct mallinfo2 mi = mallinfo2();
  return mi.uordblks + mi.hblkhd;
}

// Bytes held by the state the stepper works on: particle store (with its id map), bonds, broken
// pairs, the pair list and the friction contacts.
std::size_t state_bytes(const lsm::Simulation& sim) {
  const lsm::Model& m = sim.model();
  const lsm::ParticleStore& p = m.particles;
  const lsm::BondList& b = m.bonds;
  const lsm::PairList& pl = sim.neighbours().pairs();
  const lsm::FrictionContacts& fc = sim.contacts();
  std::size_t s = bytes(p.x) + bytes(p.y) + bytes(p.vx) + bytes(p.vy) + bytes(p.fx) + bytes(p.fy) +
                  bytes(p.mass) + bytes(p.radius) + bytes(p.damping) +
                  bytes(p.gid) + bytes(p.grain) + bytes(p.tags) + bytes(p.motion_group) +
                  bytes(p.broken_bonds) + bytes(p.heat) + bytes(p.omega) + bytes(p.theta) +
                  bytes(p.torque) + bytes(p.inertia) + p.index_of.capacity_bytes();
  s += bytes(b.i) + bytes(b.j) + bytes(b.image_x) + bytes(b.image_y) + bytes(b.r0) +
       bytes(b.k_class) + bytes(b.stiffness) + bytes(b.r_cut) + m.broken.capacity_bytes();
  s += bytes(pl.i) + bytes(pl.j) + bytes(pl.image_x) + bytes(pl.image_y) + bytes(pl.r0) +
       bytes(pl.prior) + bytes(pl.friction);
  s += bytes(fc.i) + bytes(fc.j) + bytes(fc.tx) + bytes(fc.ty) + bytes(fc.normal) + bytes(fc.kind) +
       bytes(fc.kinds) + bytes(fc.prior) + bytes(fc.u_start) + bytes(fc.force) +
       bytes(fc.state) + bytes(fc.next_prior) + bytes(fc.heat) + bytes(fc.u_end);
  return s;
}

// Touching pairs and wall contacts per particle (a pair counts for both of its particles).
double contacts_per_particle(const lsm::Simulation& sim) {
  const lsm::Model& m = sim.model();
  const lsm::ParticleStore& p = m.particles;
  const lsm::PairList& pl = sim.neighbours().pairs();
  const double lx = m.box.length[0], ly = m.box.length[1];
  double c = 0;
  for (std::size_t q = 0; q < pl.size(); ++q) {
    const double dx = p.x[pl.j[q]] - p.x[pl.i[q]] + pl.image_x[q] * lx;
    const double dy = p.y[pl.j[q]] - p.y[pl.i[q]] + pl.image_y[q] * ly;
    if (dx * dx + dy * dy < pl.r0[q] * pl.r0[q]) c += 2;
  }
  for (std::size_t w = 0; w < m.walls.size(); ++w)
    for (lsm::Index i : sim.neighbours().walls()[w].particle)
      if (m.walls[w].distance(p.x[i], p.y[i], sim.time()) < p.radius[i]) c += 1;
  return c / static_cast<double>(p.size());
}

struct Result {
  std::string name;
  std::size_t particles = 0;
  int threads = 1;
  std::int64_t steps = 0, broken = 0, rebuilds = 0, chained = 0;
  double wall = 0, cpu = 0, build = 0;
  double state_bpp = 0, rss_bpp = 0, heap_bpp = 0, contacts = 0, sweeps = 0;
  lsm::PhaseTimes ph;
  double output = 0;
  std::string warmup;  // cpu seconds of each warm-up step
  std::vector<double> step_seconds;  // wall time of each timed step (the energy sample's included)
  double median_ms() const {
    if (step_seconds.empty()) return 0;
    std::vector<double> t = step_seconds;
    std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
    return 1e3 * t[t.size() / 2];
  }
  double rate() const { return static_cast<double>(particles) * steps / wall; }
  double per_core() const { return rate() / threads; }
  // By process cpu time (all threads): what a core does when it runs, on a shared machine.
  double per_core_cpu() const { return static_cast<double>(particles) * steps / cpu; }
  double ms_per_step() const { return 1e3 * wall / steps; }
};

Result run_case(const std::string& name, int side, int threads, const Options& o) {
  lsm::set_threads(threads);
  const lsm::Config cfg = name == "lattice"    ? lattice_config(side)
                          : name == "fracture" ? fracture_config(side)
                                               : friction_config(side);
  Result r;
  r.name = name;
  r.threads = threads;
  const long long rss0 = vm_rss_bytes();
  const std::size_t heap0 = heap_bytes();
  const auto tb = clock_type::now();
  lsm::Simulation sim = lsm::make_simulation(cfg);
  // Warm-up: the friction packing's first solves start from rest (about 1000 sweeps); the
  // fracture's first steps break the weakest bonds at once.
  const int warmup = name == "friction" ? o.friction_warmup : 5;
  std::string warm;
  for (int w = 0; w < warmup; ++w) {
    const double cw = process_cpu_seconds();
    sim.step(false);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%s%.2f", w ? " " : "", process_cpu_seconds() - cw);
    warm += buf;
  }
  r.warmup = warm;
  r.build = std::chrono::duration<double>(clock_type::now() - tb).count();
  const long long rss1 = vm_rss_bytes();
  r.particles = sim.model().particles.size();
  const lsm::PhaseTimes ph0 = sim.phase_times();
  const auto ft0 = sim.friction_totals();
  const std::int64_t broken0 = sim.broken_bonds(), builds0 = sim.neighbours().builds();
  const std::string out_path = "/tmp/bench_suite_energy_" + std::to_string(::getpid()) + ".csv";
  std::FILE* out = std::fopen(out_path.c_str(), "w");
  const double c0 = process_cpu_seconds();
  const auto t0 = clock_type::now();
  double elapsed = 0;
  double last = 0;
  do {
    const bool sample = (sim.step_count() + 1) % o.output_interval == 0;
    sim.step(sample, o.chain && !sample);  // as the runner: chained up to the sample
    ++r.steps;
    r.chained += sim.mid_step();
    if (sample) {  // what the runner does at an energy sample: evaluate and write a row
      const auto ts = clock_type::now();
      const lsm::EnergySample e = sim.energy();
      if (out)
        std::fprintf(out, "%lld,%.17g,%.17g,%.17g,%.17g\n", static_cast<long long>(e.step), e.time,
                     e.kinetic, e.elastic, e.correction);
      r.output += std::chrono::duration<double>(clock_type::now() - ts).count();
    }
    elapsed = std::chrono::duration<double>(clock_type::now() - t0).count();
    r.step_seconds.push_back(elapsed - last);
    last = elapsed;
  } while (o.steps > 0 ? r.steps < o.steps : (r.steps < 3 || elapsed < o.seconds));
  r.cpu = process_cpu_seconds() - c0;
  r.wall = elapsed;
  if (sim.mid_step()) sim.step(false);  // the next step began in the last one: end it (untimed)
  if (out) std::fclose(out);
  std::remove(out_path.c_str());
  const lsm::PhaseTimes& ph = sim.phase_times();
  r.ph = {ph.forces - ph0.forces, ph.friction - ph0.friction, ph.neighbour - ph0.neighbour,
          ph.integration - ph0.integration};
  const auto& ft = sim.friction_totals();
  r.sweeps = ft.solves > ft0.solves
                 ? static_cast<double>(ft.sweeps - ft0.sweeps) / static_cast<double>(ft.solves - ft0.solves)
                 : 0.0;
  r.broken = sim.broken_bonds() - broken0;
  r.rebuilds = sim.neighbours().builds() - builds0;
  r.state_bpp = static_cast<double>(state_bytes(sim)) / r.particles;
  r.heap_bpp = (static_cast<double>(heap_bytes()) - static_cast<double>(heap0)) / r.particles;
  r.rss_bpp = rss0 >= 0 && rss1 >= 0 ? static_cast<double>(rss1 - rss0) / r.particles : -1;
  r.contacts = contacts_per_particle(sim);
  if (auto inst = sim.check_stability(true))
    std::printf("  WARNING: %s unstable at step %lld: %s\n", name.c_str(),
                static_cast<long long>(inst->step), inst->what.c_str());
  return r;
}

// The 1M lattice on 1 and 2 threads in turn, `burst` steps each, in one simulation, until each
// count had `seconds`: the VM's speed changes (the same binary 13 or 19 ms a step) then fall on
// both alike. Each burst's steps are chained up to its last. Returns the per-step times of the
// bursts, 1 thread then 2.
std::pair<std::vector<double>, std::vector<double>> interleaved_threads(const Options& o) {
  constexpr int burst = 10;
  lsm::Simulation sim = lsm::make_simulation(lattice_config(1024));
  for (int w = 0; w < 5; ++w) sim.step(false);
  std::vector<double> per[2];
  double spent[2] = {0, 0};
  while (spent[0] < o.seconds || spent[1] < o.seconds || per[1].size() < 3) {
    for (int t = 0; t < 2; ++t) {
      lsm::set_threads(t + 1);
      const auto t0 = clock_type::now();
      for (int k = 0; k < burst; ++k) sim.step(false, o.chain && k + 1 < burst);
      const double dt = std::chrono::duration<double>(clock_type::now() - t0).count();
      per[t].push_back(dt / burst);
      spent[t] += dt;
    }
  }
  lsm::set_threads(o.threads);
  return {per[0], per[1]};
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

void print(const Result& r) {
  const double tot = r.ph.total() + r.output;
  auto pct = [&](double t) { return 100.0 * t / tot; };
  std::printf("%-9s %8zu  %2d thr  %5lld steps  %7.2f ms/step (median %.2f)  %.3g p-steps/s  %.3g per core "
              "(cpu time: %.3g)  "
              "%6.1f B/p (heap %6.1f, rss %6.1f)  contacts/p %.2f  forces %4.1f%% friction %4.1f%% "
              "neighbour %4.1f%% integration %4.1f%% output %4.1f%%",
              r.name.c_str(), r.particles, r.threads, static_cast<long long>(r.steps),
              r.ms_per_step(), r.median_ms(), r.rate(), r.per_core(), r.per_core_cpu(), r.state_bpp, r.heap_bpp, r.rss_bpp, r.contacts,
              pct(r.ph.forces), pct(r.ph.friction), pct(r.ph.neighbour), pct(r.ph.integration),
              pct(r.output));
  if (r.name == "friction") std::printf("  sweeps/solve %.2f", r.sweeps);
  if (r.name == "fracture") std::printf("  broken %lld", static_cast<long long>(r.broken));
  std::printf("  chained %lld", static_cast<long long>(r.chained));
  std::printf("  rebuilds %lld  (build+warm-up %.1f s, warm-up steps %s cpu s; cpu/wall %.2f)\n",
              static_cast<long long>(r.rebuilds), r.build, r.warmup.c_str(), r.cpu / r.wall);
  std::fflush(stdout);
}

std::string load_average() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
#if defined(LSM_NATIVE_BUILD)
  const char* variant = "-march=native";
#else
  const char* variant = "portable";
#endif
  std::printf("bench_suite (%s build, OpenMP %s, bond kernel %s, load average %s)\n", variant,
              lsm::threads_available() ? "on" : "off", lsm::bond_kernel_name(lsm::bond_kernel()),
              load_average().c_str());
  std::vector<Result> all;
  for (const auto& name : o.cases)
    for (const int side : name == "friction" ? o.friction_sides : o.sides) {
      all.push_back(run_case(name, side, o.threads, o));
      print(all.back());
    }
  double speedup = 0;
  if (o.speedup && lsm::threads_available()) {
    const Result one = run_case("lattice", 1024, 1, o);
    print(one);
    const Result two = run_case("lattice", 1024, 2, o);
    print(two);
    speedup = one.ms_per_step() / two.ms_per_step();
    // The median step leaves out the steps where another job held one of the cores.
    std::printf("threads   1M lattice: %.2fx on 2 threads over 1 by mean step (%.2f -> %.2f ms), %.2fx by "
                "median step (%.2f -> %.2f ms) (target 1.8x; load average %s)\n",
                speedup, one.ms_per_step(), two.ms_per_step(), one.median_ms() / two.median_ms(),
                one.median_ms(), two.median_ms(), load_average().c_str());
    // The same in turn, burst by burst: the figure the target is judged by.
    const auto [t1, t2] = interleaved_threads(o);
    double s1 = 0, s2 = 0;
    for (const double t : t1) s1 += t;
    for (const double t : t2) s2 += t;
    speedup = median(t1) / median(t2);
    std::printf("threads   1M lattice in turn (%zu bursts of 10 steps each, one simulation): %.2fx by median "
                "burst (%.2f -> %.2f ms a step), %.2fx by mean (%.2f -> %.2f ms) (target 1.8x; load "
                "average %s)\n",
                t1.size(), speedup, 1e3 * median(t1), 1e3 * median(t2), s1 / s2, 1e3 * s1 / t1.size(),
                1e3 * s2 / t2.size(), load_average().c_str());
  }
  // Cost model: per workload, cpu time per step = a + b N fitted over the sizes (least squares),
  // and per contact (pairs touching) for the friction packing; the prediction for 1e8 particles.
  std::printf("cost model (cpu seconds per step on one core; load average %s):\n", load_average().c_str());
  for (const auto& name : o.cases) {
    double sn = 0, st = 0, snn = 0, snt = 0, m = 0, bpp = 0, cpp = 0;
    for (const Result& r : all) {
      if (r.name != name) continue;
      const double n = static_cast<double>(r.particles), t = r.cpu / r.steps;
      sn += n; st += t; snn += n * n; snt += n * t; m += 1;
      bpp = std::max(bpp, r.heap_bpp);
      cpp = r.contacts;
    }
    if (m == 0) continue;
    double b = st / sn, a = 0;  // one size: through the origin
    if (m >= 2) {
      b = (m * snt - sn * st) / (m * snn - sn * sn);
      a = (st - b * sn) / m;
    }
    std::printf("  %-9s t = %.3g s + %.3g ns x N", name.c_str(), a, 1e9 * b);
    if (name == "friction" && cpp > 0) std::printf(" (%.2f contacts per particle: %.3g ns per contact-step)", cpp, 1e9 * b / cpp);
    std::printf("; 1e8 particles: %.3g s per step on one core (%.3g on 2 threads at 1.8x), %.3g GB\n",
                a + b * 1e8, (a + b * 1e8) / 1.8, bpp * 1e8 / 1e9);
  }
  // Targets of issue 8 (single core: the suite's threads = 1).
  double lattice_min = 1e300, friction_min = 1e300, bpp_max = 0, fracture_bpp = 0;
  for (const Result& r : all) {
    if (r.name == "lattice") lattice_min = std::min(lattice_min, r.per_core_cpu());
    if (r.name == "friction") friction_min = std::min(friction_min, r.per_core_cpu());
    if (r.name == "lattice") bpp_max = std::max(bpp_max, r.heap_bpp);
    if (r.name == "fracture") fracture_bpp = std::max(fracture_bpp, r.heap_bpp);
  }
  std::printf("targets (per core by cpu time; load average %s):\n", load_average().c_str());
  if (lattice_min < 1e300)
    std::printf("  bonded lattice >= 4e7 particle-steps/s per core: slowest size %.3g: %s\n",
                lattice_min, lattice_min >= 4e7 ? "met" : "NOT met");
  if (friction_min < 1e300)
    std::printf("  frictional packing >= 1e7 particle-steps/s per core: slowest size %.3g: %s\n",
                friction_min, friction_min >= 1e7 ? "met" : "NOT met");
  if (bpp_max > 0)
    std::printf("  <= 200 bytes per particle (bonded lattice, heap in use): largest %.1f: %s\n", bpp_max,
                bpp_max <= 200 ? "met" : "NOT met");
  if (fracture_bpp > 0)  // not a target: the lattice plus the contacts and pairs of broken bonds
    std::printf("  (fracture: %.1f bytes per particle with its contacts and broken pairs)\n", fracture_bpp);
  if (speedup > 0)
    std::printf("  >= 1.8x on 2 threads, 1M lattice: %.2fx: %s\n", speedup,
                speedup >= 1.8 ? "met" : "NOT met");
  return 0;
}
