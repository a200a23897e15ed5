#pragma once
// Particle snapshots for ParaView: VTK XML unstructured grids (.vtu, raw binary appended data) and
// the .pvd collection that lists them with their times. Observers only: they read the simulation.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "lsm/stepper/simulation.hpp"

namespace lsm {

// Area that a particle's stress is averaged over: the Voronoi cell of a particle in a dense
// triangular packing of its own diameter, sqrt(3)/2 (2R)^2 = 2 sqrt(3) R^2 (sqrt(3)/2 r0^2 in the
// lattice, R = r0/2). The cells of a periodic lattice tile its box, so there the mean of the
// particle stresses is the cell average of Simulation::virial_stress(false).
double particle_stress_area(double radius);

// Per-particle virial stress (per unit thickness) in the current configuration, of the bond and
// repulsion forces: sigma_i = (1/A_i) sum over i's bonds and touching pairs of 1/2 s d (x) d,
// where the force on i is s d with d = x_j - x_i (tension positive, the sign of virial_stress()).
// Friction, wall and kinetic terms are not included (virial_stress(false) has none either).
// Indexed like the particle store; `xx`, `yy`, `xy`.
struct ParticleStress {
  std::vector<double> xx, yy, xy;
};
ParticleStress particle_stress(const Simulation& sim);

// Writes one snapshot of the owned particles to `path` atomically (temporary file, rename).
// Points (Float64, z = 0), one VTK_VERTEX per particle and one VTK_LINE per intact bond; a bond
// across a periodic boundary (non-zero image) is not drawn, as its two ends are a box apart.
// PointData: velocity (3), radius, grain (Int32), tags (UInt32), broken_bonds (Int32),
// stress (3: xx, yy, xy, as particle_stress), heat, id (Int64, the global id).
// FieldData: TimeValue, step, periodic_bonds_not_drawn.
// Returns the number of bonds drawn.
std::size_t write_vtu(const std::filesystem::path& path, const Simulation& sim);

// A time series of snapshots: out_dir/snapshots/particles_<step>.vtu, listed in
// out_dir/particles.pvd, which is rewritten atomically after every snapshot so it is always valid.
class SnapshotSeries {
 public:
  struct Entry {
    std::int64_t step;
    double time;
    std::string file;  // relative to out_dir
  };
  // Starts the series at first_step: the entries of an existing particles.pvd up to it are kept
  // (a resumed run goes on with them; one at the checkpoint's step was written before it),
  // snapshot files after it are removed (written after the checkpoint by a run killed later);
  // a new series (first_step 0) removes every snapshot file (an earlier run's).
  explicit SnapshotSeries(std::filesystem::path out_dir, std::int64_t first_step = 0);
  void write(const Simulation& sim);
  const std::vector<Entry>& entries() const { return entries_; }
  std::filesystem::path pvd_path() const { return out_dir_ / "particles.pvd"; }

 private:
  std::filesystem::path out_dir_;
  std::vector<Entry> entries_;
};

// The text of a .pvd collection of `entries` (file names relative to the .pvd).
std::string pvd_text(const std::vector<SnapshotSeries::Entry>& entries);

}  // namespace lsm
