// Throughput of the single-threaded stepper on a bonded periodic triangular lattice with viscosity.
//
//   bench_lattice [--nx N] [--ny N] [--steps N] [--reps N] [--seconds S] [--warmup N]
//                 [--viscosity NU] [--rms V] [--eps-c E] [--digest N] [--kernels N] [--chain 0|1]
//                 [--shuffle 0|1] [--rows 0|1] [--hilbert 0|1]
//
// Builds an nx x ny lattice (default 512 x 512), warms up 20 steps, then times repetitions of
// sim.step(false): each lasts at least --seconds of wall time (default 3), or exactly --steps steps
// when given. Reports the best and the median of --reps repetitions (default 3) in particle-steps
// per second (per core: the stepper is single-threaded), and the memory per particle, both from the
// sizes of the arrays and from VmRSS before/after building the simulation.
//
// --digest N: instead of timing, run N steps from the start and print a hash of the state (positions,
// velocities, forces, energy accounts, potential every 10 steps), to check that an optimisation
// leaves results bit-identical. --viscosity, --rms and --eps-c (default 0.01, 0.01, unbreakable)
// vary the scenario, e.g. --eps-c 0.005 --rms 0.05 breaks bonds and exercises the pair list.
//
// --chain 0|1 (default 1): the steps between samples are chained (Simulation::step's next_follows:
// the second kick, the next first kick and the drift done block by block inside the force pass),
// as a run chains them; 0 runs every pass apart. The digest is the same either way.
//
// --shuffle 1 renumbers the particles at random before the warm-up (a scattered order, as an
// imported file's), --rows 1 / --hilbert 1 then in rows of cells / along the Hilbert curve (model/reorder.hpp; bench_order.hpp).
//
// --kernels N: after the warm-up, N steps with each bond kernel this CPU runs (scalar, SSE2, AVX2,
// AVX-512; stepper/bond_kernels.hpp), taken in turn step by step in one simulation (they give the
// same bits), so that a shared machine's changing speed falls on all alike; prints each kernel's
// median and 10th-percentile step and force pass by thread cpu time. LSM_SIMD chooses the kernel
// of the other modes.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include "bench_cli.hpp"
#include "bench_clock.hpp"
#include "bench_order.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"
#include "lsm/stepper/bond_kernels.hpp"
#include "lsm/stepper/simulation.hpp"

namespace {

using lsm::bench::thread_cpu_seconds;
using lsm::bench::vm_rss_bytes;

struct Options {
  int nx = 512, ny = 512;
  std::int64_t steps = 0;      // 0: as many as fit in `seconds`
  int reps = 3;
  double seconds = 3.0;
  std::int64_t digest = 0;     // > 0: print a state hash after that many steps and exit
  std::int64_t kernels = 0;    // > 0: steps per bond kernel, kernels taken in turn
  int warmup = 20;
  double viscosity = 0.01, rms = 0.01, eps_c = lsm::unbreakable;
  bool chain = true;
  lsm::bench::OrderOptions order;  // --shuffle, --hilbert
};

Options parse(int argc, char** argv) {
  Options o;
  CLI::App app{"bench_lattice: the periodic bonded lattice, particle-steps per second"};
  app.add_option("--nx", o.nx, "particles per row (>= 4)");
  app.add_option("--ny", o.ny, "rows (>= 4, even)");
  app.add_option("--steps", o.steps, "timed steps a repetition (0: as many as fit in --seconds)");
  app.add_option("--reps", o.reps, "repetitions");
  app.add_option("--seconds", o.seconds, "wall time a repetition");
  app.add_option("--warmup", o.warmup, "steps before the timing");
  app.add_option("--viscosity", o.viscosity, "viscous damping nu");
  app.add_option("--rms", o.rms, "initial random velocity");
  app.add_option("--eps-c", o.eps_c, "bonds' breaking strain");
  app.add_option("--digest", o.digest, "print a state hash after that many steps and exit");
  app.add_option("--kernels", o.kernels, "steps per bond kernel, the kernels in turn");
  app.add_option("--chain", o.chain, "chained steps (0|1)");
  o.order.add_to(app);
  lsm::bench::parse_with_threads(app, argc, argv);
  if (o.nx < 4 || o.ny < 4 || o.ny % 2 != 0 || o.reps < 1 || o.steps < 0 || o.warmup < 0) {
    std::fprintf(stderr, "bench_lattice: need nx, ny >= 4, ny even, reps >= 1\n");
    std::exit(2);
  }
  return o;
}

lsm::Config lattice_config(const Options& o) {
  lsm::Config c;
  c.lattice = lsm::LatticeConfig{};
  c.lattice->nx = o.nx;
  c.lattice->ny = o.ny;
  c.boundary_x = c.boundary_y = lsm::Boundary::periodic;
  c.viscosity = o.viscosity;
  c.dt = 0.2;
  c.initial_velocity_rms = o.rms;
  c.bond_eps_c = o.eps_c;
  return c;
}

// Bytes a vector holds (its capacity), or uses (its size) when `used_only` is set.
bool used_only = false;
template <class T>
std::size_t bytes(const std::vector<T>& v) { return (used_only ? v.size() : v.capacity()) * sizeof(T); }


struct MemoryEstimate {
  std::size_t particles = 0, index_map = 0, bonds = 0, pairs = 0, broken = 0;
  std::size_t total() const { return particles + index_map + bonds + pairs + broken; }
};

MemoryEstimate array_bytes(const lsm::Simulation& sim) {
  const lsm::Model& m = sim.model();
  const lsm::ParticleStore& p = m.particles;
  const lsm::BondList& b = m.bonds;
  const lsm::PairList& pl = sim.neighbours().pairs();
  MemoryEstimate e;
  e.particles = bytes(p.x) + bytes(p.y) + bytes(p.vx) + bytes(p.vy) + bytes(p.fx) + bytes(p.fy) +
                bytes(p.mass) + bytes(p.radius) + bytes(p.damping) +
                bytes(p.gid) + bytes(p.grain) + bytes(p.tags) + bytes(p.motion_group) +
                bytes(p.broken_bonds) + bytes(p.heat) + bytes(p.omega) + bytes(p.theta) +
                bytes(p.torque) + bytes(p.inertia);
  e.index_map = p.index_of.capacity_bytes();
  e.bonds = bytes(b.i) + bytes(b.j) + bytes(b.image_x) + bytes(b.image_y) + bytes(b.r0) +
            bytes(b.k_class) + bytes(b.stiffness) + bytes(b.r_cut);
  e.pairs = bytes(pl.i) + bytes(pl.j) + bytes(pl.image_x) + bytes(pl.image_y) + bytes(pl.r0);
  e.broken = m.broken.capacity_bytes();
  return e;
}

// FNV-1a over the raw bytes of the state: equal digests mean bit-identical results.
struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void add(const void* data, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < n; ++k) { h ^= c[k]; h *= 1099511628211ull; }
  }
  template <class T> void add(const std::vector<T>& v) { add(v.data(), v.size() * sizeof(T)); }
  void add(double d) { add(&d, sizeof d); }
};

int run_digest(const Options& o) {
  lsm::Simulation sim = lsm::make_simulation(lattice_config(o));
  Fnv f;
  for (std::int64_t n = 1; n <= o.digest; ++n) {
    sim.step(n % 10 == 0, o.chain && n % 10 != 0 && n < o.digest);
    if (n % 10 == 0) f.add(sim.energy().elastic);
  }
  const lsm::ParticleStore& p = sim.model().particles;
  f.add(p.x); f.add(p.y); f.add(p.vx); f.add(p.vy); f.add(p.fx); f.add(p.fy);
  const lsm::EnergyAccounts& a = sim.accounts();
  f.add(a.viscous); f.add(a.work); f.add(a.fracture); f.add(a.bookkeeping);
  const lsm::EnergySample s = sim.energy();
  f.add(sim.model().bonds.i); f.add(sim.model().bonds.j);
  const lsm::PairList& pl = sim.neighbours().pairs();
  f.add(pl.i); f.add(pl.j); f.add(pl.r0);
  std::printf("bench_lattice digest: %dx%d, %lld steps: %016llx  (K %.17g, U %.17g, viscous %.17g, "
              "broken %lld, pairs %zu, rebuilds %lld)\n",
              o.nx, o.ny, static_cast<long long>(o.digest), static_cast<unsigned long long>(f.h),
              s.kinetic, s.elastic, a.viscous, static_cast<long long>(sim.broken_bonds()),
              pl.size(), static_cast<long long>(sim.neighbours().builds()));
  return 0;
}

double percentile(std::vector<double> v, double f) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(f * static_cast<double>(v.size() - 1))];
}

// The bond kernels in turn, one step each (see --kernels).
int run_kernels(const Options& o, lsm::Simulation& sim) {
  std::vector<lsm::BondKernel> ks;
  for (const auto k : {lsm::BondKernel::scalar, lsm::BondKernel::sse2, lsm::BondKernel::avx2, lsm::BondKernel::avx512})
    if (lsm::bond_kernel_supported(k)) ks.push_back(k);
  const lsm::BondKernel chosen = lsm::bond_kernel();
  std::vector<std::vector<double>> step(ks.size()), force(ks.size());
  for (std::int64_t s = 0; s < o.kernels * static_cast<std::int64_t>(ks.size()); ++s) {
    const std::size_t k = static_cast<std::size_t>(s) % ks.size();
    lsm::set_bond_kernel(ks[k]);
    const double f0 = sim.phase_times().forces, c0 = thread_cpu_seconds();
    sim.step(false);
    step[k].push_back(thread_cpu_seconds() - c0);
    force[k].push_back(sim.phase_times().forces - f0);
  }
  lsm::set_bond_kernel(chosen);
  const double n = static_cast<double>(sim.model().particles.size());
  std::printf("bond kernels, %lld steps each in turn (thread cpu time; force pass by wall time):\n",
              static_cast<long long>(o.kernels));
  for (std::size_t k = 0; k < ks.size(); ++k) {
    const double med = percentile(step[k], 0.5), p10 = percentile(step[k], 0.1);
    std::printf("  %-7s step median %.3f ms (%.4g particle-steps per cpu-second), 10th percentile %.3f ms; "
                "force pass median %.3f ms, 10th percentile %.3f ms\n",
                lsm::bond_kernel_name(ks[k]), 1e3 * med, n / med, 1e3 * p10, 1e3 * percentile(force[k], 0.5),
                1e3 * percentile(force[k], 0.1));
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using clock = std::chrono::steady_clock;
  const Options o = parse(argc, argv);
  if (o.digest > 0) return run_digest(o);

  const lsm::Config c = lattice_config(o);
  const long long rss0 = vm_rss_bytes();
  const auto t_build0 = clock::now();
  lsm::Simulation sim = lsm::make_simulation(c);
  const double build_s = std::chrono::duration<double>(clock::now() - t_build0).count();
  const long long rss1 = vm_rss_bytes();

  const std::size_t n = sim.model().particles.size();
  const std::size_t nb = sim.model().bonds.size();
  const MemoryEstimate mem = array_bytes(sim);
  used_only = true;
  const MemoryEstimate mem_used = array_bytes(sim);

  o.order.apply(sim);
  for (int w = 0; w < o.warmup; ++w) sim.step(false);
  if (o.kernels > 0) return run_kernels(o, sim);
  std::printf("bond kernel          %s\n", lsm::bond_kernel_name(lsm::bond_kernel()));

  std::vector<double> rates, cpu_rates, step_seconds;
  std::int64_t total_steps = 0;
  for (int r = 0; r < o.reps; ++r) {
    std::int64_t steps = 0;
    const double c0 = thread_cpu_seconds();
    const auto t0 = clock::now();
    double elapsed = 0;
    auto last = t0;
    do {
      sim.step(false, o.chain);
      ++steps;
      const auto now = clock::now();
      step_seconds.push_back(std::chrono::duration<double>(now - last).count());
      last = now;
      elapsed = std::chrono::duration<double>(now - t0).count();
    } while (o.steps > 0 ? steps < o.steps : elapsed < o.seconds);
    const double cpu = thread_cpu_seconds() - c0;
    const double rate = static_cast<double>(n) * static_cast<double>(steps) / elapsed;
    const double cpu_rate = static_cast<double>(n) * static_cast<double>(steps) / cpu;
    rates.push_back(rate);
    cpu_rates.push_back(cpu_rate);
    total_steps += steps;
    std::printf("  rep %d: %lld steps in %.3f s: %.4g particle-steps/s (%.3f ms/step; cpu %.3f s, "
                "%.4g per cpu-second)\n",
                r + 1, static_cast<long long>(steps), elapsed, rate, 1e3 * elapsed / steps, cpu,
                cpu_rate);
    std::fflush(stdout);
  }
  if (sim.mid_step()) sim.step(false);  // the last timed step began one more: end it
  if (auto inst = sim.check_stability())
    std::printf("  WARNING: unstable at step %lld: %s\n", static_cast<long long>(inst->step),
                inst->what.c_str());

  std::vector<double> sorted = rates;
  std::sort(sorted.begin(), sorted.end());
  const double best = sorted.back(), median = sorted[sorted.size() / 2];
  std::sort(cpu_rates.begin(), cpu_rates.end());
  const double per = static_cast<double>(n);

  std::printf("particles            %zu\n", n);
  std::printf("bonds                %zu (%.3f per particle)\n", nb, nb / per);
  std::printf("unbonded pairs       %zu\n", sim.neighbours().pairs().size());
  std::printf("broken bonds         %lld\n", static_cast<long long>(sim.broken_bonds()));
  std::printf("neighbour rebuilds   %lld\n", static_cast<long long>(sim.neighbours().builds()));
  std::printf("build time           %.3f s\n", build_s);
  std::printf("steps                %lld timed (%d reps) after %d warm-up\n",
              static_cast<long long>(total_steps), o.reps, o.warmup);
  std::printf("particle-steps/s     best %.4g, median %.4g (per core, single-threaded)\n", best,
              median);
  std::printf("  by thread cpu time best %.4g, median %.4g (differs from wall when the core is "
              "shared)\n",
              cpu_rates.back(), cpu_rates[cpu_rates.size() / 2]);
  // Single steps: the fastest ones show the code's speed when a shared machine is noisy.
  std::sort(step_seconds.begin(), step_seconds.end());
  const double p10 = step_seconds[step_seconds.size() / 10], p50 = step_seconds[step_seconds.size() / 2];
  std::printf("single steps         fastest %.3f ms, 10th percentile %.3f ms (%.4g particle-steps/s), "
              "median %.3f ms\n",
              1e3 * step_seconds.front(), 1e3 * p10, per / p10, 1e3 * p50);
  std::printf("memory (arrays)      %.1f B/particle: particles %.1f, index map %.1f, bonds %.1f, "
              "pairs %.1f, broken %.1f\n",
              mem.total() / per, mem.particles / per, mem.index_map / per, mem.bonds / per,
              mem.pairs / per, mem.broken / per);
  std::printf("  of which in use     %.1f B/particle (vectors' sizes; the rest is capacity slack)\n",
              mem_used.total() / per);
  if (rss0 >= 0 && rss1 >= 0)
    std::printf("memory (VmRSS delta) %.1f B/particle (%.1f MiB over building the simulation)\n",
                (rss1 - rss0) / per, (rss1 - rss0) / (1024.0 * 1024.0));
  std::printf("bench_lattice: %dx%d bonded lattice with viscosity: %.2g particle-steps/s per core "
              "(floor 2e7, aim 4e7)\n",
              o.nx, o.ny, median);
  return 0;
}
