#pragma once
// A step distributed over MPI ranks (issue 9; parallel/mpi_step.cpp implements it). Every rank
// holds the whole model, but between full-state syncs only its owned particles are current: a
// contiguous range of whole sum blocks (core/threads.hpp), so that every sum the serial step does
// over blocks is each rank's partials of its blocks, gathered, added by everyone in block order:
// the serial bits. The stepper calls these at the same points on every rank.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "lsm/friction/friction_share.hpp"
#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"
#include "lsm/stepper/forces.hpp"

namespace lsm {

class StepDistribution {
 public:
  virtual ~StepDistribution() = default;
  // This rank's sum blocks [first, last) (of the particle order).
  virtual std::size_t first_block() const = 0;
  virtual std::size_t last_block() const = 0;
  // partials: per_block doubles for each of the model's blocks, this rank's filled in; fills the
  // other ranks' (one MPI_Allgatherv).
  virtual void gather_blocks(std::vector<double>& partials, std::size_t per_block) = 0;
  virtual double max(double v) = 0;  // over the ranks
  // compute_forces(m, nl, time, false, true, half_step) for the owned particles, with every rank
  // holding the same topology, plate member forces and wall forces after it.
  // With `done` (a chained step: bonds_finish_in_order, no pairs, walls or plates), the bond pass
  // hands over the blocks of particles as they complete (bond_forces_finishing), this rank's and
  // others' alike: the finisher keeps its own.
  // want_energy (not with `done`): also the potential energy, booked per block of owned particles
  // and summed over the ranks with the serial pass's bits (potential_blocks; the DEM's items by
  // DemPass::book).
  virtual ForcePass force_pass(Model& m, NeighbourList& nl, double time, double half_step,
                               BlockFinisher* done = nullptr, bool want_energy = false) = 0;
  // Every rank's owned positions, velocities and forces to every rank (the DEM's angles, spins
  // and torques too).
  virtual void sync_full_state(Model& m) = 0;
  // After distributed DEM passes (each rank advanced the shear springs of its own particles'
  // pairs and wall contacts): every pair's spring from the owner of its first particle, every
  // wall contact's from its particle's owner.
  virtual void sync_dem_history(PairList& pairs, std::vector<WallCandidates>& walls) = 0;
  // The positions of these particles (ascending) from their owners to every rank (before a
  // contact build of a shared friction kick that may keep the contacts).
  virtual void sync_positions_of(Model& m, const std::vector<Index>& particles) {
    (void)particles;
    sync_full_state(m);
  }
  // The positions, velocities and forces of these particles (ascending) from their owners to
  // every rank (before a series sample that reads a few particles: a fault's bands, the plates'
  // members).
  virtual void sync_state_of(Model& m, const std::vector<Index>& particles) {
    (void)particles;
    sync_full_state(m);
  }
  // Every rank's owned positions to every rank (before a neighbour rebuild, which reads them alone).
  virtual void sync_positions(Model& m) { sync_full_state(m); }
  // The positions of these particles (ascending: the pair list's and the walls' candidates) from
  // their owners to every rank, before a full contact build of a shared friction kick.
  virtual void sync_positions_of_pairs(Model& m, const std::vector<Index>& particles) {
    (void)particles;
    sync_full_state(m);
  }
  virtual void kept_contacts_locally() {}  // a contact build after sync_positions_of kept the contacts
  // The particles were renumbered (model/reorder.hpp, on every rank alike, the state whole): the
  // ranks' blocks, bonds, pairs and halo are chosen again; a particle now in another rank's range
  // has migrated there.
  virtual void order_changed(const Model& m) = 0;
  // This rank's wall time so far in the frictional kicks' parts (the contact builds, first passes,
  // sweeps with line passes and exact solves, classifications, write-backs), for the report: a
  // rank the others wait for shows as the one with more time outside the messages.
  virtual void note_friction_times(const std::array<double, 5>& seconds) { (void)seconds; }
  // The ranks' share of the friction solve (null: every rank runs the whole frictional kick).
  virtual FrictionShare* friction_share() { return nullptr; }
};

}  // namespace lsm
