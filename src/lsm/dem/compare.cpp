#include "lsm/dem/compare.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>
#include <fmt/format.h>
#include <toml++/toml.h>

#include "lsm/core/error.hpp"
#include "lsm/dem/calibrate.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;

struct SubRun {
  std::string text;  // its summary.json
  double wall = 0, simulated = 0;
  int code = exit_ok;
};

SubRun run_into(const Config& c, const fs::path& dir, const RunOptions& o) {
  RunOptions sub = o;
  sub.out_dir = dir;
  Config run = c;
  run.resolved_toml.clear();  // the dem-compare scenario is not this run's
  fmt::print(stderr, "lsm: dem-compare: {} {} into {}\n", c.model, c.experiment, dir.string());
  const auto t0 = std::chrono::steady_clock::now();
  SubRun r;
  r.code = run_scenario(run, sub);
  r.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ifstream in(dir / "summary.json");
  std::ostringstream os;
  os << in.rdbuf();
  r.text = os.str();
  return r;
}

// A top-level number of a summary.json (its figures have unique names).
double number(const SubRun& r, const std::string& key) {
  std::smatch m;
  const std::regex re("\"" + key + "\"\\s*:\\s*([-+0-9.eE]+)");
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
  return t;
}

}  // namespace

int run_dem_compare(const Config& c, const RunOptions& o) {
  if (!c.packing) throw InputError("experiment.type = \"dem-compare\" needs a [packing] (a random packing: on a regular lattice nu = 1/3 forces ks = 0)");
  if (c.model != "lsm") throw InputError("dem-compare: leave model as \"lsm\" (the DEM is made and calibrated by the experiment)");
  if (!std::isfinite(c.bond_eps_c)) throw InputError("dem-compare: needs [bond] eps_c (the fracture runs break bonds)");
  fs::create_directories(o.out_dir);
  if (fs::exists(o.out_dir / "summary.json") && !o.overwrite)
    throw InputError(fmt::format("output folder '{}' has a run; pass --overwrite to replace it", o.out_dir.string()));
  fs::remove(o.out_dir / "summary.json");

  Config lsm_fracture = c;
  lsm_fracture.experiment = "fracture";
  const Config lsm_elastic = as_elastic(lsm_fracture);
  // (a) The lattice solid model's moduli on the scenario's packing.
  const SubRun lsm_el = run_into(lsm_elastic, o.out_dir / "lsm" / "elastic", o);
  if (lsm_el.code != exit_ok) return lsm_el.code;
  const double E = number(lsm_el, "youngs_modulus"), nu = number(lsm_el, "poisson_ratio");

  // (b) The DEM on a coarser packing, calibrated to them.
  Config dem_fracture = lsm_fracture;
  dem_fracture.model = "dem";
  dem_fracture.dem.on = true;
  dem_fracture.packing->radius[0] *= dem_compare_radius_scale;
  dem_fracture.packing->radius[1] *= dem_compare_radius_scale;
  const auto work = fs::temp_directory_path() / fmt::format("lsm-dem-compare-{}", ::getpid());
  const CalibrationResult cal = calibrate_dem(as_elastic(dem_fracture), {.youngs_modulus = E, .poisson_ratio = nu, .tensile_strength = {}}, work);
  fs::remove_all(work);
  dem_fracture.dem.kn = cal.kn;
  dem_fracture.dem.ks = cal.ks;
  // A parallel bond breaks in tension at the lattice bonds' strain eps_c: F_n / w = kn eps_c (w ~ r0).
  dem_fracture.dem.tensile = dem_fracture.dem.shear = cal.kn * c.bond_eps_c;
  const SubRun dem_el = run_into(as_elastic(dem_fracture), o.out_dir / "dem" / "elastic", o);
  if (dem_el.code != exit_ok) return dem_el.code;

  // (c) The fracture experiment with both.
  const SubRun lsm_fr = run_into(lsm_fracture, o.out_dir / "lsm" / "fracture", o);
  if (lsm_fr.code != exit_ok) return lsm_fr.code;
  const SubRun dem_fr = run_into(dem_fracture, o.out_dir / "dem" / "fracture", o);
  if (dem_fr.code != exit_ok) return dem_fr.code;

  // (d) The side-by-side table.
  toml::table t;
  t.insert("experiment", "dem-compare");
  t.insert("lsm", model_row(lsm_el, lsm_fr));
  t.insert("dem", model_row(dem_el, dem_fr));
  toml::table calib;
  calib.insert("target_youngs_modulus", E);
  calib.insert("target_poisson_ratio", nu);
  calib.insert("kn", cal.kn);
  calib.insert("ks", cal.ks);
  calib.insert("ks_over_kn", cal.ks / cal.kn);
  calib.insert("bond_tensile", dem_fracture.dem.tensile);
  calib.insert("youngs_modulus", cal.youngs_modulus);
  calib.insert("poisson_ratio", cal.poisson_ratio);
  calib.insert("runs", cal.runs);
  calib.insert("radius_scale", dem_compare_radius_scale);
  t.insert("calibration", std::move(calib));
  {
    std::ofstream out(o.out_dir / "summary.json");
    out << toml::json_formatter{t} << "\n";
  }
  const toml::table& l = *t["lsm"].as_table();
  const toml::table& d = *t["dem"].as_table();
  fmt::print("lsm: dem-compare: DEM kn {:.6g}, ks {:.6g} (ks/kn {:.4f}), calibrated in {} runs\n", cal.kn, cal.ks,
             cal.ks / cal.kn, cal.runs);
  fmt::print("| figure | lsm | dem |\n|---|---|---|\n");
  for (const char* key : {"particles", "youngs_modulus", "poisson_ratio", "peak_stress", "strain_at_peak",
                          "stress_final", "broken_bonds", "wall_seconds_per_unit_time"})
    fmt::print("| {} | {:.5g} | {:.5g} |\n", key, l[key].value<double>().value_or(0.0), d[key].value<double>().value_or(0.0));
  return exit_ok;
}

}  // namespace lsm
