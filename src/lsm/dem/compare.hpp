#pragma once
// The dem-compare experiment (issue 7, MODEL.md section 7): the lattice solid model and the DEM
// calibrated to the moduli it measures, run side by side on the elastic, fracture and gouge experiments.
#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm {

// The DEM's packing is the scenario's [packing] with radii this many times larger (fewer discs).
inline constexpr double dem_compare_radius_scale = 2.0;
// Steps of each elastic run (the plates reach elastic.strain at the last one).
inline constexpr std::int64_t dem_compare_elastic_steps = 2500;
// The DEM's bond strength is calibrated until its fracture peak is within this fraction of the
// lattice solid model's.
inline constexpr double dem_compare_peak_tolerance = 0.03;
// The gouge experiment's blocks and layer: rows of the lattice (its height), shear displacement.
inline constexpr int dem_compare_gouge_rows = 20;
inline constexpr double dem_compare_gouge_displacement = 8.0;

// Runs into o.out_dir: {lsm,dem}/{elastic,fracture,gouge} (each a full run
// folder for `lsm plot`) and summary.json with the side-by-side table. Returns an exit code.
int run_dem_compare(const Config& c, const RunOptions& o);

}  // namespace lsm
