#include "lsm/dem/calibrate.hpp"

#include <cmath>
#include <fmt/format.h>
#include <toml++/toml.h>

#include "lsm/core/error.hpp"
#include "lsm/experiment/experiment.hpp"
#include "lsm/run/runner.hpp"

namespace lsm {
namespace {

// Runs the scenario's experiment in-process (no energy or summary files) and returns its figures.
// Distributed, every rank reads particles only after a sync (a collective, called alike on all).
toml::table run_experiment(const Config& c, const std::filesystem::path& dir, const RankRole& mpi) {
  std::filesystem::create_directories(dir);
  std::unique_ptr<Experiment> e = make_experiment(c, dir, false);
  Simulation sim = make_simulation(c, e.get());
  if (mpi.ranks > 1 && mpi.distribute) mpi.distribute(sim);
  e->start(sim);
  const std::int64_t interval = std::max<std::int64_t>(1, c.series_interval);
  for (std::int64_t n = 1; n <= c.steps; ++n) {
    sim.step();
    if (e->reads_every_step()) sim.sync_full_state();
    e->after_step(sim);
    if (n % interval == 0 || n == c.steps) {
      sim.sync_full_state();
      e->sample(sim);
    }
  }
  sim.sync_full_state();
  toml::table summary;
  e->finish(sim, summary);
  return summary;
}

double figure(const toml::table& t, const char* key) {
  const auto v = t[key].value<double>();
  if (!v) throw InputError(fmt::format("calibrate: the experiment gave no {}", key));
  return *v;
}

Config as_dem(const Config& scenario, double kn, double ks) {
  Config c = scenario;
  c.model = "dem";
  c.dem.on = true;
  c.dem.kn = kn;
  c.dem.ks = ks;
  return c;
}

}  // namespace

Moduli dem_elastic_moduli(const Config& scenario, double kn, double ks, const std::filesystem::path& work,
                          const RankRole& mpi) {
  Config c = as_dem(scenario, kn, ks);
  c.experiment = "elastic";
  const toml::table t = run_experiment(c, work / "elastic", mpi);
  return {figure(t, "youngs_modulus"), figure(t, "poisson_ratio")};
}

double dem_peak_stress(const Config& scenario, double kn, double ks, double bond_strength,
                       const std::filesystem::path& work, const RankRole& mpi) {
  Config c = as_dem(scenario, kn, ks);
  c.experiment = "fracture";
  c.dem.tensile = c.dem.shear = bond_strength;
  c.snapshot_interval = 0;
  const toml::table t = run_experiment(c, work / "fracture", mpi);
  return std::abs(figure(t, "peak_stress"));
}

double dem_tensile_strength(const Config& scenario, double kn, double ks, double bond_tensile,
                            const std::filesystem::path& work, const RankRole& mpi) {
  Config c = scenario;
  if (c.fracture.strain_rate > 0) c.fracture.strain_rate = -c.fracture.strain_rate;  // pull
  c.viscosity = 0.0;
  return dem_peak_stress(c, kn, ks, bond_tensile, work, mpi);
}

StrengthFit fit_bond_strength(const Config& scenario, double kn, double ks, double target, double first_guess,
                              double tolerance, int tries, const std::filesystem::path& work, bool verbose,
                              const RankRole& mpi) {
  StrengthFit best;
  double strength = first_guess;
  for (int it = 0; it < tries; ++it) {
    const double peak = dem_peak_stress(scenario, kn, ks, strength, work, mpi);
    ++best.runs;
    if (verbose) fmt::print("lsm: calibrate: bond strength {:.5g}: peak stress {:.5g}\n", strength, peak);
    if (it == 0 || std::abs(peak - target) < std::abs(best.peak - target)) {
      best.bond_strength = strength;
      best.peak = peak;
    }
    if (std::abs(peak - target) <= tolerance * target) break;
    strength *= target / peak;
  }
  return best;
}

CalibrationResult calibrate_dem(const Config& scenario, const CalibrationTargets& targets,
                                const std::filesystem::path& work, bool verbose, const RankRole& mpi) {
  CalibrationResult out;
  // The DEM's moduli come from a random packing of discs (a regular lattice of equal discs is
  // floppy or rigid in shear by its geometry, whatever ks is).
  if (!scenario.packing && !scenario.imported)
    throw InputError("calibrate: the scenario needs a [packing] (or an [import]ed packing) to calibrate the DEM on");
  auto measure = [&](double ratio) {
    const Moduli m = dem_elastic_moduli(scenario, 1.0, ratio, work, mpi);
    ++out.runs;
    if (verbose)
      fmt::print("lsm: calibrate: ks/kn {:.5f}: E {:.5f} kn, nu {:.5f}\n", ratio, m.youngs_modulus, m.poisson_ratio);
    return m;
  };
  const double nu_t = targets.poisson_ratio;
  // Bracket [lo, hi] on the ratio with nu(lo) >= target >= nu(hi); nu falls as ks grows.
  double lo = 0.0, hi = 1.0;
  Moduli m_lo = measure(lo);
  if (m_lo.poisson_ratio < nu_t)
    throw InputError(fmt::format("calibrate: target nu {} is above {:.4f}, what this packing gives "
                                 "with ks = 0 (a shear stiffness only lowers nu)",
                                 nu_t, m_lo.poisson_ratio));
  Moduli m_hi = measure(hi);
  while (m_hi.poisson_ratio > nu_t && hi < 64) { lo = hi; m_lo = m_hi; hi *= 2; m_hi = measure(hi); }
  double ratio = lo;
  Moduli m = m_lo;
  for (int it = 0; it < 12; ++it) {
    // Secant inside the bracket (nu is smooth in the ratio), falling back to bisection.
    const double slope = (m_hi.poisson_ratio - m_lo.poisson_ratio) / (hi - lo);
    double next = lo + (nu_t - m_lo.poisson_ratio) / slope;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    ratio = next;
    m = measure(ratio);
    if (std::abs(m.poisson_ratio - nu_t) <= 2e-3 * std::abs(nu_t)) break;
    if (m.poisson_ratio > nu_t) { lo = ratio; m_lo = m; } else { hi = ratio; m_hi = m; }
  }
  // E is proportional to kn at a fixed ratio, up to the loading's rate against the contacts' time
  // scale sqrt(m/kn): a few corrections at the final kn, nu by the bracket's slope.
  const double slope = (m_hi.poisson_ratio - m_lo.poisson_ratio) / (hi - lo);
  double kn = targets.youngs_modulus / m.youngs_modulus;
  Moduli reached;
  for (int it = 0; it < 4; ++it) {
    reached = dem_elastic_moduli(scenario, kn, ratio * kn, work, mpi);
    ++out.runs;
    if (verbose)
      fmt::print("lsm: calibrate: kn {:.5f}, ks/kn {:.5f}: E {:.5f}, nu {:.5f}\n", kn, ratio,
                 reached.youngs_modulus, reached.poisson_ratio);
    out.kn = kn;
    out.ks = ratio * kn;
    if (std::abs(reached.youngs_modulus / targets.youngs_modulus - 1) <= 2e-3 &&
        std::abs(reached.poisson_ratio - nu_t) <= 2e-3 * std::abs(nu_t))
      break;
    kn *= targets.youngs_modulus / reached.youngs_modulus;
    if (slope < 0) ratio = std::max(0.0, ratio + (nu_t - reached.poisson_ratio) / slope);
  }
  out.youngs_modulus = reached.youngs_modulus;
  out.poisson_ratio = reached.poisson_ratio;
  if (targets.tensile_strength) {
    Config pull = scenario;
    if (pull.fracture.strain_rate > 0) pull.fracture.strain_rate = -pull.fracture.strain_rate;
    pull.viscosity = 0.0;
    // A first guess: the bond as strong as the block.
    const StrengthFit fit = fit_bond_strength(pull, out.kn, out.ks, *targets.tensile_strength,
                                              *targets.tensile_strength, 0.005, 4, work, verbose, mpi);
    out.bond_tensile = fit.bond_strength;
    out.tensile_strength = fit.peak;
    out.runs += fit.runs;
  }
  return out;
}

}  // namespace lsm
