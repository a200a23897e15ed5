#pragma once
// The dem-compare experiment (issue 7, MODEL.md section 7): the lattice solid model and the DEM
// calibrated to the moduli it measures, run side by side on the elastic and fracture experiments.
#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm {

// The DEM's packing is the scenario's [packing] with radii this many times larger (fewer discs).
inline constexpr double dem_compare_radius_scale = 2.0;
// Steps of each elastic run (the plates reach elastic.strain at the last one).
inline constexpr std::int64_t dem_compare_elastic_steps = 2500;

// Runs into o.out_dir: lsm/elastic, lsm/fracture, dem/elastic, dem/fracture (each a full run
// folder for `lsm plot`) and summary.json with the side-by-side table. Returns an exit code.
int run_dem_compare(const Config& c, const RunOptions& o);

}  // namespace lsm
