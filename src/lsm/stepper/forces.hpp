#pragma once
// The one place where the force laws are looped over bonds and pairs (stepper owns the loops).
#include <vector>

#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"

namespace lsm {

struct ForcePass {
  double potential = 0;          // bonds + repulsion at the current positions (if asked for)
  double fracture = 0;           // stored energy of the bonds that broke in this pass
  std::int64_t broken = 0;
  double heat = 0;               // DEM: slip of the shear springs in this pass
};

// Sets particles' fx, fy to bond + repulsion + wall + body forces at the current positions. Bonds longer
// than r_cut break first (MODEL.md section 3, step 3): removed, their pair added to the list.
// `breaking` false evaluates without changing topology (for energy probes). `half_step` is the
// kick that follows: a bond breaking now would have pulled through it, and the work it would have
// done there is taken off its stored energy, so that the budget stays closed across the break.
// Walls are placed where they are at `time`.
ForcePass compute_forces(Model& m, NeighbourList& nl, double time, bool want_energy,
                         bool breaking = true, double half_step = 0.0);

// Takes broken bond q out of the model: its pair is remembered (and its rest length, for the contact
// r0 rule of MODEL.md section 1), joins the contact list, and both ends count one more broken bond.
void retire_broken_bond(Model& m, PairList& pairs, std::size_t q);

}  // namespace lsm
