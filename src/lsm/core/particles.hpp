#pragma once
// Particle store: structure of arrays, owned particles first, then ghosts (copies of particles owned
// elsewhere: a periodic image or, later, another MPI rank). Every particle keeps a global id for life.
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace lsm {

using Index = std::int32_t;      // local index into the store
using GlobalId = std::int64_t;   // never changes, survives migration and checkpoints

inline constexpr std::int16_t free_motion = -1;  // motion_group of a particle integrated by forces

struct ParticleStore {
  std::vector<double> x, y;       // position (unwrapped between neighbour rebuilds)
  std::vector<double> vx, vy;     // velocity at the current full or half step
  std::vector<double> fx, fy;     // conservative + external force at the current positions
  std::vector<double> mass, inv_mass, radius;
  std::vector<double> damping;    // viscosity coefficient nu of Eq. (2), per particle
  std::vector<GlobalId> gid;
  std::vector<std::int32_t> grain;           // grain id from 0, or -1: in no grain
  std::vector<std::uint32_t> tags;          // bit set of group tags
  std::vector<std::int16_t> motion_group;   // free_motion, or index of the plate
  std::vector<std::int32_t> broken_bonds;   // bonds of this particle that broke
  std::vector<double> heat;                 // frictional heat made at its contacts (half each)
  // Rotation (the DEM of MODEL.md section 7; the lattice solid model leaves it at zero): angular
  // velocity, orientation (unwrapped), torque at the current positions, moment of inertia m R^2/2.
  std::vector<double> omega, theta, torque, inertia;

  std::size_t n_owned = 0;
  std::size_t n_ghost = 0;
  std::unordered_map<GlobalId, Index> index_of;

  std::size_t size() const { return n_owned + n_ghost; }

  Index add_owned(GlobalId id, double px, double py, double pvx, double pvy, double m, double r,
                  std::uint32_t tag_bits = 0) {
    const auto i = static_cast<Index>(x.size());
    x.push_back(px); y.push_back(py); vx.push_back(pvx); vy.push_back(pvy);
    fx.push_back(0); fy.push_back(0);
    mass.push_back(m); inv_mass.push_back(1.0 / m); radius.push_back(r); damping.push_back(0);
    gid.push_back(id); grain.push_back(-1); tags.push_back(tag_bits);
    motion_group.push_back(free_motion); broken_bonds.push_back(0); heat.push_back(0);
    omega.push_back(0); theta.push_back(0); torque.push_back(0); inertia.push_back(0.5 * m * r * r);
    index_of.emplace(id, i);
    ++n_owned;
    return i;
  }
};

}  // namespace lsm
