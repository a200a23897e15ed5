#pragma once
// The Cundall-Strack DEM's loops (MODEL.md section 7): parallel bonds (shear and bending on top of
// the BondList's normal spring), contacts and wall contacts with incremental shear springs, and the
// rotation of the discs in the stepper's half-step velocity Verlet. Called from stepper/forces.cpp
// and stepper/simulation.cpp only when model.dem.params.on.
#include <array>
#include <cstdint>
#include <vector>

#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"

namespace lsm {

struct EnergyBook;  // (stepper/forces.hpp)

struct DemPass {
  // Where the shear and bending energy of bonds and the contacts' normal and shear springs are
  // booked (null: not summed): per sum block of each item's first particle, for the items whose
  // first particle the book takes, as the plain model's potential is (potential_blocks), so
  // ranks that each book their own particles' items add up the serial bits.
  const EnergyBook* book = nullptr;
  double fracture = 0;    // stored energy of the bonds that broke
  double heat = 0;        // slip of the shear springs in this pass (dem_heat_total)
  std::int64_t broken = 0;
  // The heat per sum block of particles (a pair's goes to its first particle's block, a wall
  // contact's to its particle's; pairs, then walls, in list order): so ranks that each evaluate
  // the pairs of their own particles add it up with the serial bits.
  std::vector<double> heat_blocks;
};

// One rank's part of a distributed pass (parallel/mpi_step.cpp): the bonds and pairs that touch
// its own particles [lo, hi) (ascending indices into the model's lists), evaluated in list order,
// so each own particle's forces and torque are summed as in the serial pass; heat booked for the
// own particles alone; bonds that fail listed in `breaks` (each rank that evaluates them), not
// retired (dem_retire_bond, by every rank alike); each own wall contact's force on its particle
// written to candidate_forces (two doubles per candidate, the walls' lists one after the other).
struct DemShare {
  const std::vector<std::size_t>* bonds = nullptr;
  const std::vector<std::size_t>* pairs = nullptr;
  Index lo = 0, hi = 0;
  std::vector<std::size_t>* breaks = nullptr;
  double* candidate_forces = nullptr;
};

// Turns the model into the DEM: bonds get kn and their rest direction, shear and bending state;
// contacts use kn; the friction solver is left off (the shear springs carry friction). Call
// before any strain of the cell is applied (bonds rest as made).
void dem_setup(Model& m);

// Zeroes the torques, then adds the bonds' shear and bending forces and torques; breaks the bonds
// past their strength (removed from BondList and DemBonds, their pair added to `pairs`), booking
// their stored energy less the work they would have done in the half kick `half_step`.
// With a share: its bonds alone, and no retirement (the breaks listed).
void dem_bond_forces(Model& m, PairList& pairs, bool breaking, double half_step, DemPass& out,
                     const DemShare* share = nullptr);
// A failing bond's stored energy less the work it would have done in the half kick (its ends'
// velocities and spins current), and its retirement: its pair joins `pairs`, the bond and its
// DEM part leave their lists (swap-remove: retire in descending order).
double dem_break_fracture(const Model& m, std::size_t bond, double half_step);
void dem_retire_bond(Model& m, PairList& pairs, std::size_t bond);
// Contacts between touching unbonded pairs and with walls: normal spring, shear spring advanced by
// dt_advance times the contact's tangential velocity (0: forces from the stored springs, no
// change, as energy probes need). Sets the walls' forces in `walls` (with a share, the caller
// sums the candidates' forces over the ranks). out.heat_blocks must hold a zero per sum block
// of particles first (dem_heat_blocks).
void dem_contact_forces(Model& m, PairList& pairs, double dt_advance, DemPass& out,
                        const DemShare* share = nullptr);
void dem_wall_forces(Model& m, std::vector<WallCandidates>& walls, double time, double dt_advance,
                     DemPass& out, const DemShare* share = nullptr);
void dem_heat_blocks(const Model& m, DemPass& out);    // zeros, one per sum block of particles
double dem_heat_total(const std::vector<double>& heat_blocks);  // in block order

// Moments of inertia m R^2 / 2 of every disc (the store may have been filled without them).
void dem_prepare_rotation(ParticleStore& p);
// omega += h torque / I for particles moved by forces; plates' particles do not turn. Particles
// [k0, k1) (a rank's own), all by default.
void dem_kick_rotation(ParticleStore& p, double h, std::size_t k0 = 0, std::size_t k1 = SIZE_MAX);
void dem_drift_rotation(ParticleStore& p, double dt, std::size_t k0 = 0, std::size_t k1 = SIZE_MAX);
// sum I omega^2 over particles [k0, k1) (twice their rotational kinetic energy; the caller sums
// it per sum block).
double rotational_kinetic_sum(const ParticleStore& p, std::size_t k0, std::size_t k1);
// sum torque^2 / I over particles [k0, k1) moved by forces (the rotational part of the step
// correction, summed per sum block by the caller).
double rotational_force_term(const ParticleStore& p, std::size_t k0, std::size_t k1);
// The shear forces' part of the virial stress sum: (1/A) sum F_i (x) (x_j - x_i), symmetrised.
std::array<double, 3> dem_virial_sum(const Model& m, const PairList& pairs);
// omega_max^2 bound of the DEM: translation with kn e e^T + ks t t^T, rotation with the shear
// springs' arms and their coupling to translation (Gershgorin rows).
double dem_omega2_bound(const Model& m, const PairList& pairs);
// Stored energy of one bond (normal, shear, bending), for bonds broken by scripts.
double dem_bond_energy(const Model& m, std::size_t bond);

}  // namespace lsm
