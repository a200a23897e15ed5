#pragma once
// The one place where the force laws are looped over bonds and pairs (stepper owns the loops).
#include <vector>

#include "lsm/core/threads.hpp"
#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"

namespace lsm {

struct ForcePass {
  double potential = 0;          // bonds + repulsion + walls at the end positions (if asked for)
  double fracture = 0;           // stored energy of the bonds that broke in this pass
  std::int64_t broken = 0;
  double heat = 0;               // DEM: slip of the shear springs in this pass
};

// Sets particles' fx, fy to bond + repulsion + wall + body forces at the current positions. Bonds longer
// than r_cut break first (MODEL.md section 3, step 3): marked dead, their pair added to the list.
// `breaking` false evaluates without changing topology (for energy probes). `half_step` is the
// kick that follows: a bond breaking now would have pulled through it, and the work it would have
// done there is taken off its stored energy, so that the budget stays closed across the break.
// Walls are placed where they are at `time`.
// `reset_done`: the caller already set fx, fy to what body_forces would (zeros without gravity).
ForcePass compute_forces(Model& m, NeighbourList& nl, double time, bool want_energy,
                         bool breaking = true, double half_step = 0.0, bool reset_done = false);

// The phases of compute_forces, in its order, for a pass split over MPI ranks
// (parallel/mpi_forces.cpp), which runs the bond and pair phases on a rank's share of the lists.
// fx, fy = the body force (gravity on particles that move by forces, none on imposed motion).
void body_forces(Model& m);
void body_forces(Model& m, std::size_t k0, std::size_t k1);  // particles [k0, k1) only
// Fracture energy booked for breaking the model's bond q: its stored energy less the work it would
// have done over the next half kick (see compute_forces).
double broken_bond_fracture(const Model& m, std::size_t q, double half_step);
// Adds the forces of `bonds` (the model's, or a sub-list in the model's order) to both ends, in list
// order per particle for any thread count. Bonds longer than r_cut are listed in to_break
// (indices into `bonds`, ascending) and left out when `breaking`. With `book`, the energy of each
// bond that holds is booked there (EnergyBook, below).
struct EnergyBook;
void bond_forces(Model& m, const BondList& bonds, std::vector<std::size_t>& to_break, bool breaking,
                 const EnergyBook* book = nullptr);
// Receives, during bond_forces_finishing, each sum block of particles (threads.hpp) whose forces are
// complete: the pass reads and writes none of its particles again, so the block can be kicked and
// moved on at once, while it is in cache. Blocks may come on any thread, several at a time.
struct BlockFinisher {
  virtual void finish(std::size_t block) = 0;
 protected:
  ~BlockFinisher() = default;
};
// Whether bond_forces_finishing can run: every bond has i < j and the list is sorted by i (so a
// particle below the next bond's i has all its forces), none can break (every r_cut infinite),
// no slot is dead. Kept by the list's ends_stamp.
bool bonds_finish_in_order(const Model& m);
// The forces of `bonds` (the model's, or an MPI rank's sub-list in its order) as bond_forces (the
// same bits), handing each block of particles to `done` once no bond left touches it, every
// block exactly once.
void bond_forces_finishing(Model& m, const BondList& bonds, BlockFinisher& done);
// Retires the model's bonds to_break (ascending indices), booking their fracture energy (less the
// work of the next half kick, see compute_forces) and count into out.
void retire_broken_bonds(Model& m, PairList& pairs, const std::vector<std::size_t>& to_break,
                         double half_step, ForcePass& out);
// Adds the repulsion of the touching pairs of `pairs` (in list order per particle).
void pair_forces(Model& m, const PairList& pairs);
// Adds the walls' push to their candidates, sets each wall's total force.
void wall_forces(Model& m, std::vector<WallCandidates>& lists, double time);

// The potential energy (compute_forces' want_energy), summed so that MPI ranks give the serial
// bits: each bond that holds, touching pair and wall contact is booked to the sum block
// (threads.hpp) of its first particle (bond and pair i, the wall's candidate), to one of four
// partials there (energy_slot: by its second particle j modulo 4, four chains of additions
// instead of one), added in list order (bonds, then pairs, then walls); the blocks are added in
// block order. A rank books the items of the particles it owns from its own sub-lists (they hold
// every item touching them, in the model's order), so its blocks' partials are the serial ones.
struct EnergyBook {
  double* partial;     // four per particle block
  std::size_t k0, k1;  // the particles whose items are booked: [k0, k1)
};
inline std::size_t energy_slot(Index i, Index j) {
  return 4 * (static_cast<std::size_t>(i) / sum_block) + static_cast<std::size_t>(j & 3);
}
// The touching pairs' and the walls' (either null: none; the DEM's have their energy from its
// pass), walls placed at `time`.
void potential_blocks(const Model& m, const PairList* pairs, const std::vector<WallCandidates>* walls,
                      double time, const EnergyBook& book);
double potential_total(const std::vector<double>& partial);  // every block's four, in block order

// Takes broken bond q out of the model: its pair is remembered (and its rest length, for the contact
// r0 rule of MODEL.md section 1), joins the contact list, and both ends count one more broken bond.
// Swap-removes it (the DEM, whose DemBonds mirror that swap); note_broken_bond does all but the
// removal, for the force pass, which marks a step's breaks dead in place (BondList::kill).
void retire_broken_bond(Model& m, PairList& pairs, std::size_t q);
void note_broken_bond(Model& m, PairList& pairs, std::size_t q);
// The rest length of the contact that bond q's pair becomes when it breaks: R_i + R_j, or the
// bond's r0 when shorter (a pair bonded closer than its radii does not spring apart once broken).
double broken_pair_r0(const Model& m, std::size_t q);

}  // namespace lsm
