#include "lsm/dem/compare.hpp"

#include <chrono>
#include <cmath>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <fmt/format.h>
#include <toml++/toml.h>

#include "lsm/core/error.hpp"
#include "lsm/dem/calibrate.hpp"
#include "lsm/output/files.hpp"
#include "lsm/output/scratch.hpp"
#include "lsm/run/provenance.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;

struct SubRun {
  std::string text;  // its summary.json
  double wall = 0, simulated = 0;
  int code = exit_ok;
};

SubRun run_into(const Config& c, const fs::path& dir, const RunOptions& o, const std::string& scenario,
                const std::string& what) {
  RunOptions sub = o;
  sub.out_dir = dir;
  Config run = c;
  run.resolved_toml.clear();  // the dem-compare scenario is not this run's
  run.made_by = "dem-compare: " + what;
  run.made_from_toml = scenario;
  fmt::print(stderr, "lsm: dem-compare: {} {} into {}\n", c.model, c.experiment, dir.string());
  const auto t0 = std::chrono::steady_clock::now();
  SubRun r;
  sub.summary = &r.text;  // every rank's own (under mpirun the others write no folder of `dir`)
  r.code = run_scenario(run, sub);
  r.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// A top-level number of a summary.json (its figures have unique names).
double number(const SubRun& r, const std::string& key) {
  std::smatch m;
  const std::regex re("\"" + key + "\"\\s*:\\s*\"?([-+0-9.eE]+|NaN|nan)\"?");
  if (!std::regex_search(r.text, m, re)) throw InputError(fmt::format("dem-compare: a run gave no {}", key));
  return std::stod(m[1].str());
}

Config as_elastic(Config c) {
  c.experiment = "elastic";
  c.steps = dem_compare_elastic_steps;
  c.stages.clear();
  c.series_interval = 20;
  c.snapshot_interval = 0;
  c.checkpoint_interval = 0;
  return c;
}

// A top-level true/false of a summary.json.
bool flag(const SubRun& r, const std::string& key) {
  std::smatch m;
  const std::regex re("\"" + key + "\"\\s*:\\s*(true|false)");
  if (!std::regex_search(r.text, m, re)) throw InputError(fmt::format("dem-compare: a run gave no {}", key));
  return m[1].str() == "true";
}

// The gouge experiment of examples/gouge.toml sized down, with the scenario's bonds, friction and
// step: a fault between two thin blocks dem_compare_gouge_rows rows high and the packing region's
// width (periodic in x), a 6 r0 layer, consolidated at 0.005 and sheared 8 r0 at V = 0.01. The
// lattice solid model's layer is grains of 1-6 particles as in the example; the DEM's is of its
// own coarser discs, unbonded (its discs are the grains).
Config gouge_experiment(const Config& c, bool dem) {
  Config g;
  g.name = c.name + "-gouge";
  g.seed = c.seed;
  g.experiment = "gouge";
  g.model = c.model;
  g.dem = c.dem;
  const int nx = std::max(8, static_cast<int>(std::lround(c.packing->region[2] - c.packing->region[0])));
  const double row = std::sqrt(3.0) / 2.0, height = dem_compare_gouge_rows * row;
  if (dem) {
    PackingConfig k = *c.packing;
    k.region = {0.0, 0.0, static_cast<double>(nx), height};
    g.packing = k;
  } else {
    g.lattice = LatticeConfig{};
    g.lattice->nx = nx;
    g.lattice->ny = dem_compare_gouge_rows;
    GrainConfig grains;
    grains.distribution = GrainSizeLaw::powerlaw;
    grains.exponent = 1.6;
    grains.min_size = 1;
    grains.max_size = 6;
    grains.fill = GrainFill::gouge;
    grains.intra_eps_c = 0.1;
    grains.bonded_between = false;
    g.grains = grains;
  }
  g.boundary_x = Boundary::periodic;
  // The blocks only carry the shear to the layer: their bonds do not break (the friction is the
  // layer's, not that of blocks cracking under the drive).
  g.bond_k = c.bond_k;
  g.bond_eps_c = unbreakable;
  g.dem.tensile = g.dem.shear = unbreakable;
  g.contact_k = c.contact_k;
  g.mu_s = c.mu_s;
  g.mu_d = c.mu_d;
  g.friction_tolerance = 1e-7;  // a dense layer, as examples/gouge.toml
  g.dt = c.dt;
  FaultConfig fault;
  fault.profile = FaultProfileKind::sinusoids;
  fault.modes = {FaultMode{0.35, 0.5 * nx, 0.0}};
  fault.gouge_thickness = 6.0;
  g.fault = fault;
  g.shear.event_threshold = 2.0;
  g.shear.steady_tolerance = 0.1;
  // The plates: the discs whose centre is within one largest diameter of each end (the DEM), the
  // lattice's two end rows.
  const double reach = dem ? 2.0 * c.packing->radius[1] : 1.0;
  PlateSpec bottom, top;
  bottom.name = "bottom";
  bottom.region = {-1.0, -0.5, nx + 1.0, reach};
  top.name = "top";
  top.region = {-1.0, dem ? height - reach : (dem_compare_gouge_rows - 2) * row - 0.1, nx + 1.0, height + 1.0};
  top.normal = std::array<double, 2>{0.0, -1.0};
  top.damping = 5.0;
  g.plates = {bottom, top};
  StageSpec consolidate, shear;
  consolidate.name = "consolidate";
  consolidate.steps = 20000;
  consolidate.until = StageEnd::settled;
  consolidate.settle_speed = 1e-5;
  consolidate.viscosity = 0.2;
  LoadChange press;
  press.plate = "top";
  press.pressure = 0.005;
  consolidate.loads = {press};
  shear.name = "shear";
  shear.steps = 200000;
  shear.until = StageEnd::displacement;
  shear.plate = "bottom";
  shear.displacement = dem_compare_gouge_displacement;
  shear.viscosity = 0.002;
  LoadChange drive;
  drive.plate = "bottom";
  drive.velocity = std::array<double, 2>{0.01, 0.0};
  drive.ramp_time = 20.0;
  shear.loads = {drive};
  g.stages = {consolidate, shear};
  g.steps = consolidate.steps + shear.steps;
  g.energy_interval = c.energy_interval;
  g.series_interval = 10;
  g.snapshot_interval = c.snapshot_interval;  // (as the scenario asks; no checkpoints: run_dem_compare)
  g.progress_seconds = c.progress_seconds;
  return g;
}

void put_gouge(toml::table& t, const SubRun& go) {
  t.insert("gouge_particles", static_cast<std::int64_t>(number(go, "particles")));
  t.insert("gouge_friction", number(go, "friction_steady"));
  t.insert("gouge_friction_std", number(go, "friction_steady_std"));
  t.insert("gouge_steady", flag(go, "steady"));
  t.insert("gouge_heat", number(go, "heat"));
  t.insert("gouge_work", number(go, "work_shear"));
  t.insert("gouge_heat_over_work", number(go, "heat_over_work"));
  t.insert("gouge_wall_seconds_per_unit_time", go.wall / number(go, "simulated_time"));
}

toml::table model_row(const SubRun& el, const SubRun& fr) {
  toml::table t;
  t.insert("particles", static_cast<std::int64_t>(number(fr, "particles")));
  t.insert("youngs_modulus", number(el, "youngs_modulus"));
  t.insert("poisson_ratio", number(el, "poisson_ratio"));
  t.insert("peak_stress", number(fr, "peak_stress"));
  t.insert("strain_at_peak", number(fr, "strain_at_peak"));
  t.insert("stress_final", number(fr, "stress_final"));
  t.insert("broken_bonds", static_cast<std::int64_t>(number(fr, "broken_bonds")));
  t.insert("initial_bonds", static_cast<std::int64_t>(number(fr, "initial_bonds")));
  t.insert("fracture_wall_seconds", fr.wall);
  t.insert("fracture_simulated_time", number(fr, "simulated_time"));
  // Cost: wall-clock seconds of the fracture run per unit of simulated time.
  t.insert("wall_seconds_per_unit_time", fr.wall / number(fr, "simulated_time"));
  for (const char* key : {"crack_bond_angle_mean", "crack_band_angle", "crack_band_fraction"}) t.insert(key, number(fr, key));
  return t;
}

}  // namespace

int run_dem_compare(const Config& c, const RunOptions& o) {
  if (!c.packing) throw InputError("experiment.type = \"dem-compare\" needs a [packing] (a random packing: on a regular lattice nu = 1/3 forces ks = 0)");
  if (c.model != "lsm") throw InputError("dem-compare: leave model as \"lsm\" (the DEM is made and calibrated by the experiment)");
  if (!std::isfinite(c.bond_eps_c)) throw InputError("dem-compare: needs [bond] eps_c (the fracture runs break bonds)");
  // Under mpirun every rank checks (so all refuse alike, before any run is distributed); rank 0
  // alone writes the folder, once all have looked.
  const bool writes = o.mpi.rank == 0;
  std::optional<FolderLock> held;  // (its runs hold their own folders as they go)
  {
    std::error_code ec;
    if (writes && !fs::exists(o.out_dir, ec)) fs::create_directories(o.out_dir, ec);
    hold_folder(held, writes ? o.out_dir : fs::path{}, o.mpi);
  }
  if (fs::exists(o.out_dir / "summary.json") && !o.overwrite)
    throw InputError(fmt::format("output folder '{}' has a run; pass --overwrite to replace it", o.out_dir.string()));
  if (o.mpi.barrier) o.mpi.barrier();
  if (writes) {
    fs::create_directories(o.out_dir);
    fs::remove(o.out_dir / "summary.json");
  }

  Config lsm_fracture = c;
  lsm_fracture.experiment = "fracture";
  // No checkpoints: a run's scenario here is made in code, not a file a checkpoint could carry to
  // `lsm resume` (a stopped comparison is run again).
  lsm_fracture.checkpoint_interval = 0;
  // The first and last state pictured (the crack pattern), unless the scenario asks for more.
  if (lsm_fracture.snapshot_interval == 0) lsm_fracture.snapshot_interval = lsm_fracture.steps;
  const Config lsm_elastic = as_elastic(lsm_fracture);
  // (a) The lattice solid model's moduli on the scenario's packing.
  const SubRun lsm_el = run_into(lsm_elastic, o.out_dir / "lsm" / "elastic", o, c.resolved_toml,
                                 "the lattice solid model's elastic run on the scenario's packing");
  if (lsm_el.code != exit_ok) return lsm_el.code;
  const double E = number(lsm_el, "youngs_modulus"), nu = number(lsm_el, "poisson_ratio");

  // (b) The lattice solid model's fracture run: the peak the DEM's bonds are calibrated to.
  const SubRun lsm_fr = run_into(lsm_fracture, o.out_dir / "lsm" / "fracture", o, c.resolved_toml,
                                 "the lattice solid model's fracture run");
  if (lsm_fr.code != exit_ok) return lsm_fr.code;
  const double peak = number(lsm_fr, "peak_stress");

  // (c) The DEM on a coarser packing, calibrated to the moduli, then its bond strength to the peak.
  Config dem_fracture = lsm_fracture;
  dem_fracture.model = "dem";
  dem_fracture.dem.on = true;
  dem_fracture.packing->radius[0] *= dem_compare_radius_scale;
  dem_fracture.packing->radius[1] *= dem_compare_radius_scale;
  CalibrationResult cal;
  StrengthFit strength;
  {
    const ScratchDir work("dem-compare");  // the probes' files, on every rank
    cal = calibrate_dem(as_elastic(dem_fracture), {.youngs_modulus = E, .poisson_ratio = nu, .tensile_strength = {}},
                        work.path(), true, o.mpi);
    // First guess: a parallel bond that breaks in tension at the lattice bonds' strain eps_c,
    // F_n / w = kn eps_c (w ~ r0).
    strength = fit_bond_strength(dem_fracture, cal.kn, cal.ks, peak, cal.kn * c.bond_eps_c,
                                 dem_compare_peak_tolerance, 6, work.path(), true, o.mpi);
  }
  dem_fracture.dem.kn = cal.kn;
  dem_fracture.dem.ks = cal.ks;
  dem_fracture.dem.tensile = dem_fracture.dem.shear = strength.bond_strength;
  // (the calibrated DEM's constants named in its runs' provenance)
  const std::string dem_made = fmt::format("the DEM calibrated to it (kn {:.17g}, ks {:.17g}, bond strength {:.17g}, "
                                           "radii x{:g})", cal.kn, cal.ks, strength.bond_strength,
                                           dem_compare_radius_scale);
  const SubRun dem_el = run_into(as_elastic(dem_fracture), o.out_dir / "dem" / "elastic", o, c.resolved_toml,
                                 "the elastic run of " + dem_made);
  if (dem_el.code != exit_ok) return dem_el.code;
  const SubRun dem_fr = run_into(dem_fracture, o.out_dir / "dem" / "fracture", o, c.resolved_toml,
                                 "the fracture run of " + dem_made);
  if (dem_fr.code != exit_ok) return dem_fr.code;

  // (d) The gouge experiment with both.
  const SubRun lsm_go = run_into(gouge_experiment(lsm_fracture, false), o.out_dir / "lsm" / "gouge", o,
                                 c.resolved_toml, "the lattice solid model's gouge run");
  if (lsm_go.code != exit_ok) return lsm_go.code;
  const SubRun dem_go = run_into(gouge_experiment(dem_fracture, true), o.out_dir / "dem" / "gouge", o,
                                 c.resolved_toml, "the gouge run of " + dem_made);
  if (dem_go.code != exit_ok) return dem_go.code;

  // (e) The side-by-side table.
  toml::table t;
  t.insert("experiment", "dem-compare");
  toml::table lsm_row = model_row(lsm_el, lsm_fr), dem_row = model_row(dem_el, dem_fr);
  put_gouge(lsm_row, lsm_go);
  put_gouge(dem_row, dem_go);
  t.insert("lsm", std::move(lsm_row));
  t.insert("dem", std::move(dem_row));
  toml::table calib;
  calib.insert("target_youngs_modulus", E);
  calib.insert("target_poisson_ratio", nu);
  calib.insert("kn", cal.kn);
  calib.insert("ks", cal.ks);
  calib.insert("ks_over_kn", cal.ks / cal.kn);
  calib.insert("bond_tensile", dem_fracture.dem.tensile);
  calib.insert("bond_shear", dem_fracture.dem.shear);
  calib.insert("bond_strength_first_guess", cal.kn * c.bond_eps_c);
  calib.insert("target_peak_stress", peak);
  calib.insert("peak_stress", number(dem_fr, "peak_stress"));
  calib.insert("peak_ratio", number(dem_fr, "peak_stress") / peak);
  calib.insert("peak_tolerance", dem_compare_peak_tolerance);
  calib.insert("strength_runs", strength.runs);
  calib.insert("youngs_modulus", cal.youngs_modulus);
  calib.insert("poisson_ratio", cal.poisson_ratio);
  calib.insert("runs", cal.runs);
  calib.insert("radius_scale", dem_compare_radius_scale);
  t.insert("calibration", std::move(calib));
  t.insert("provenance", run_provenance(c, o.threads, o.mpi.ranks));  // (its runs' own: in their folders)
  if (writes) {
    std::ofstream out(o.out_dir / "summary.json");
    out << toml::json_formatter{t} << "\n";
  }
  const toml::table& l = *t["lsm"].as_table();
  const toml::table& d = *t["dem"].as_table();
  fmt::print("lsm: dem-compare: DEM kn {:.6g}, ks {:.6g} (ks/kn {:.4f}), calibrated in {} runs; bond strength "
             "{:.5g} (first guess kn eps_c {:.5g}) in {} runs: peak {:.5g} against the lattice's {:.5g} (x{:.4f}, "
             "tolerance {:.0f}%)\n",
             cal.kn, cal.ks, cal.ks / cal.kn, cal.runs, strength.bond_strength, cal.kn * c.bond_eps_c, strength.runs,
             number(dem_fr, "peak_stress"), peak, number(dem_fr, "peak_stress") / peak,
             100 * dem_compare_peak_tolerance);
  fmt::print("| figure | lsm | dem |\n|---|---|---|\n");
  for (const char* key : {"particles", "youngs_modulus", "poisson_ratio", "peak_stress", "strain_at_peak",
                          "stress_final", "broken_bonds", "crack_bond_angle_mean", "crack_band_angle",
                          "crack_band_fraction", "wall_seconds_per_unit_time", "gouge_particles", "gouge_friction",
                          "gouge_friction_std", "gouge_heat_over_work", "gouge_wall_seconds_per_unit_time"})
    fmt::print("| {} | {:.5g} | {:.5g} |\n", key, l[key].value<double>().value_or(0.0), d[key].value<double>().value_or(0.0));
  auto yes_no = [](const toml::table& row) { return row["gouge_steady"].value_or(false) ? "yes" : "no"; };
  fmt::print("| gouge_steady | {} | {} |\n", yes_no(l), yes_no(d));
  return exit_ok;
}

}  // namespace lsm
