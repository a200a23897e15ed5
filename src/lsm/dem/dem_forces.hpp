#pragma once
// The Cundall-Strack DEM's loops (MODEL.md section 7): parallel bonds (shear and bending on top of
// the BondList's normal spring), contacts and wall contacts with incremental shear springs, and the
// rotation of the discs in the stepper's half-step velocity Verlet. Called from stepper/forces.cpp
// and stepper/simulation.cpp only when model.dem.params.on.
#include <array>
#include <cstdint>

#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"

namespace lsm {

struct DemPass {
  double potential = 0;   // shear and bending energy of bonds, contacts' normal and shear springs
  double fracture = 0;    // stored energy of the bonds that broke
  double heat = 0;        // slip of the shear springs in this pass
  std::int64_t broken = 0;
};

// Turns the model into the DEM: bonds get kn and their rest direction, shear and bending state;
// contacts use kn; the friction solver is left off (the shear springs carry friction). Call
// before any strain of the cell is applied (bonds rest as made).
void dem_setup(Model& m);

// Zeroes the torques, then adds the bonds' shear and bending forces and torques; breaks the bonds
// past their strength (removed from BondList and DemBonds, their pair added to `pairs`), booking
// their stored energy less the work they would have done in the half kick `half_step`.
void dem_bond_forces(Model& m, PairList& pairs, bool breaking, double half_step, DemPass& out);
// Contacts between touching unbonded pairs and with walls: normal spring, shear spring advanced by
// dt_advance times the contact's tangential velocity (0: forces from the stored springs, no
// change, as energy probes need). Sets the walls' forces in `walls`.
void dem_contact_forces(Model& m, PairList& pairs, double dt_advance, DemPass& out);
void dem_wall_forces(Model& m, std::vector<WallCandidates>& walls, double time, double dt_advance,
                     DemPass& out);

// Moments of inertia m R^2 / 2 of every disc (the store may have been filled without them).
void dem_prepare_rotation(ParticleStore& p);
// omega += h torque / I for particles moved by forces; plates' particles do not turn.
void dem_kick_rotation(ParticleStore& p, double h);
void dem_drift_rotation(ParticleStore& p, double dt);
double rotational_kinetic_energy(const ParticleStore& p);
// sum torque^2 / I over particles moved by forces (the rotational part of the step correction).
double rotational_force_term(const ParticleStore& p);
// The shear forces' part of the virial stress sum: (1/A) sum F_i (x) (x_j - x_i), symmetrised.
std::array<double, 3> dem_virial_sum(const Model& m, const PairList& pairs);
// omega_max^2 bound of the DEM: translation with kn e e^T + ks t t^T, rotation with the shear
// springs' arms and their coupling to translation (Gershgorin rows).
double dem_omega2_bound(const Model& m, const PairList& pairs);
// Stored energy of one bond (normal, shear, bending), for bonds broken by scripts.
double dem_bond_energy(const Model& m, std::size_t bond);

}  // namespace lsm
