#pragma once
// The step's force pass split over MPI ranks by sub-domain (issue 9), giving the serial pass's bits.
// Replicated data: every rank holds the whole model and integrates every particle (so the kicks,
// the plates, the energy accounts and the adaptive step are the serial code, bit for bit, with no
// global sums to make exact); the force pass, the cost of a step, is split. A rank owns the
// particles in its sub-domain (Decomposition::owner at each neighbour rebuild) and evaluates the
// bonds and pairs that touch them, in the model's list order, so the force on an owned particle is
// summed in the serial order; a bond with ends on two ranks is evaluated by both. The breaks are
// reported by the owner of the bond's first end, gathered, and retired in bond order on every rank;
// then every rank receives the owned forces of the others (one MPI_Allgatherv) and adds the walls.
#include <mpi.h>

#include <cstdint>
#include <string>
#include <vector>

#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"
#include "lsm/parallel/decomposition.hpp"
#include "lsm/stepper/forces.hpp"

namespace lsm::parallel {

class SplitForces {
 public:
  // ghost_width: the sub-domains' minimum extent (interaction range + skin), as in the plan.
  SplitForces(MPI_Comm comm, const Box& box, double ghost_width);

  // compute_forces(m, nl, time, false, true, half_step), split over the ranks.
  ForcePass operator()(Model& m, NeighbourList& nl, double time, double half_step);

  const Decomposition& decomposition() const { return decomp_; }
  // One line for rank 0's log (every rank must call it): the grid, the particles, bonds and pairs
  // each rank owns or evaluates, and the bytes of the force exchange per step and rank.
  std::string report(std::size_t particles) const;
  std::size_t owned() const { return owned_.size(); }
  std::size_t bonds() const { return bonds_.size(); }   // evaluated here (shared ones included)
  std::size_t pairs() const { return pairs_.size(); }
  // Bytes this rank sends and receives per step in the force exchange.
  double bytes_sent() const { return 16.0 * static_cast<double>(owned_.size()) * (size_ - 1); }
  double bytes_received(std::size_t particles) const { return 16.0 * static_cast<double>(particles - owned_.size()); }

 private:
  void assign_owners(const ParticleStore& p);
  void select_bonds(const BondList& b);
  void select_pairs(const PairList& pl);

  MPI_Comm comm_;
  int rank_ = 0, size_ = 1;
  Decomposition decomp_;
  std::int64_t builds_seen_ = -1;
  std::uint64_t bond_stamp_ = 0, pair_stamp_ = 0;
  std::vector<std::int32_t> owner_;   // rank owning each particle
  std::vector<Index> owned_;          // this rank's particles, ascending
  std::vector<Index> by_rank_;        // every particle, grouped by owner rank, ascending within
  std::vector<int> counts_, displs_;  // doubles per rank in the force exchange, and offsets
  BondList bonds_;                    // bonds touching an owned particle, in model order
  std::vector<std::size_t> bond_of_;  // their indices in the model's list
  PairList pairs_;                    // pairs touching an owned particle, in list order
  std::vector<std::size_t> to_break_, all_breaks_;
  std::vector<std::uint64_t> my_breaks_, breaks_in_;
  std::vector<int> break_counts_, break_displs_;
  std::vector<double> send_, recv_;
  double seconds_compute_ = 0, seconds_breaks_ = 0, seconds_exchange_ = 0;  // wall clock, this rank
  double seconds_select_ = 0;
  std::int64_t passes_ = 0, selects_ = 0;
};

}  // namespace lsm::parallel
