#pragma once
// Calibration of the DEM's micro parameters (MODEL.md section 7) to macroscopic targets on a
// scenario's packing, by running the elastic (and tension) experiment in-process. Under mpirun
// (`mpi`: the run's RankRole) every rank runs each probe together, its step distributed, and
// reaches the same figures; each rank's probe files go into its own `work` folder.
#include <filesystem>
#include <optional>

#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm {

struct CalibrationTargets {
  double youngs_modulus = 0, poisson_ratio = 0;
  std::optional<double> tensile_strength;  // peak stress in the fracture experiment in tension
};

struct CalibrationResult {
  double kn = 0, ks = 0, bond_tensile = 0;          // the micro parameters found
  double youngs_modulus = 0, poisson_ratio = 0;     // reached by them
  double tensile_strength = 0;                      // reached (0 when not asked for)
  int runs = 0;
};

// Elastic moduli of the scenario's packing with the DEM at (kn, ks): the elastic experiment.
struct Moduli { double youngs_modulus = 0, poisson_ratio = 0; };
Moduli dem_elastic_moduli(const Config& scenario, double kn, double ks, const std::filesystem::path& work,
                          const RankRole& mpi = {});
// Peak stress of the block pulled apart (the fracture experiment at a negative strain rate).
double dem_tensile_strength(const Config& scenario, double kn, double ks, double bond_tensile,
                            const std::filesystem::path& work, const RankRole& mpi = {});

// Peak stress (its magnitude) of the scenario's fracture experiment, compression or tension as it
// sets, with the DEM at (kn, ks) and parallel bonds of tensile = shear strength bond_strength.
double dem_peak_stress(const Config& scenario, double kn, double ks, double bond_strength,
                       const std::filesystem::path& work, const RankRole& mpi = {});

// The bond strength that makes the scenario's fracture experiment peak at `target`: the peak
// scales with the strength at fixed stiffness (roughly: which bond goes first changes), so
// proportional corrections from first_guess until within `tolerance` (a fraction) or `tries` runs;
// the closest reached is kept.
struct StrengthFit {
  double bond_strength = 0, peak = 0;
  int runs = 0;
};
StrengthFit fit_bond_strength(const Config& scenario, double kn, double ks, double target, double first_guess,
                              double tolerance, int tries, const std::filesystem::path& work, bool verbose,
                              const RankRole& mpi = {});

// nu depends only on ks / kn and E scales with kn at a fixed ratio (linear elasticity), so the ratio
// is found first (secant steps on nu, bracketed), then kn = E_target / E(ratio); the bond strength
// scales the peak stress in proportion at fixed stiffness, so it takes one run and a check.
// Throws InputError when the target nu is above what ks = 0 gives (ks would have to be negative).
CalibrationResult calibrate_dem(const Config& scenario, const CalibrationTargets& targets,
                                const std::filesystem::path& work, bool verbose = true, const RankRole& mpi = {});

}  // namespace lsm
