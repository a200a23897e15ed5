#pragma once
// The step distributed over MPI ranks (issue 9) with the serial run's bits, on 1, 2, 4, ... ranks.
// Every rank holds the whole model (replicated memory), but integrates only the particles it owns:
// a contiguous range of whole sum blocks of the particle order (core/threads.hpp), balanced by
// work (particles and bond ends). The lattice and the packings store particles row by row, so a
// range is a compact strip, and its boundary is short. The serial step's sums over blocks become
// each rank's partials of its blocks, gathered (one small MPI_Allgatherv), added by every rank in
// block order. The force pass evaluates the bonds and pairs that touch an owned particle, in model
// order (so each owned particle's force is summed in the serial order), after a halo exchange of
// the positions and velocities of its ghosts: the particles of other ranks in those bonds and
// pairs, known to every rank from the replicated lists, so sender and receiver agree without a
// handshake. Breaks are reported by the owner of the bond's first end with their fracture energy,
// gathered and retired in bond order on every rank; plate members' and wall candidates' forces
// are summed over the ranks (one MPI_Allreduce in which each value has one non-zero term: exact),
// so every rank moves plates and walls identically, summing in the serial order. The DEM's pass
// is split alike (dem_force_pass): the ranks sharing a contact advance its shear spring alike,
// and a full sync fetches the others' (sync_dem_history).
#include <mpi.h>

#include <array>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include "lsm/core/threads.hpp"
#include "lsm/dem/dem_forces.hpp"
#include "lsm/stepper/distribution.hpp"

namespace lsm::parallel {

// FrictionShare's messages over the communicator: point-to-point swaps with the links, and the
// collectives.
class MpiFrictionShare final : public FrictionShare {
 public:
  MpiFrictionShare(MPI_Comm comm, int rank, int ranks, std::vector<int> block_owner)
      : FrictionShare(rank, ranks, std::move(block_owner)), comm_(comm) {}
  double max(double v) override;
  void sum(double* v, int count) override;
  bool same_on_all_ranks(std::uint64_t v) override;
  double seconds = 0;  // wall clock in the messages
  std::int64_t messages = 0;
  double bytes_sent = 0;  // point-to-point

 protected:
  void swap(std::vector<Link>& links, int tag) override;
  void allgather(const void* mine, int bytes, void* all, const std::vector<int>& counts,
                 const std::vector<int>& displs, bool in_place) override;
  void or_bytes(std::uint8_t* v, int count) override;

 private:
  MPI_Comm comm_;
  std::vector<MPI_Request> requests_;
};

class DistributedStep final : public StepDistribution {
 public:
  DistributedStep(MPI_Comm comm, const Model& m);

  std::size_t first_block() const override { return block_start_[rank_]; }
  std::size_t last_block() const override { return block_start_[rank_ + 1]; }
  void gather_blocks(std::vector<double>& partials, std::size_t per_block) override;
  double max(double v) override;
  ForcePass force_pass(Model& m, NeighbourList& nl, double time, double half_step,
                       BlockFinisher* done = nullptr, bool want_energy = false) override;
  void sync_full_state(Model& m) override;
  void sync_dem_history(PairList& pairs, std::vector<WallCandidates>& walls) override;
  void sync_positions_of(Model& m, const std::vector<Index>& particles) override;
  void sync_state_of(Model& m, const std::vector<Index>& particles) override;
  void sync_positions_of_pairs(Model& m, const std::vector<Index>& particles) override;
  void sync_positions(Model& m) override;
  void kept_contacts_locally() override { ++local_kept_; }
  void note_friction_times(const std::array<double, 5>& seconds) override { friction_times_ = seconds; }
  FrictionShare* friction_share() override;
  void order_changed(const Model& m) override;

  // One line for rank 0's log (every rank must call it): the ranges, the bonds, pairs and ghosts
  // of each rank, the halo's bytes per step, and the wall clock of the pass's parts.
  std::string report() const;
  std::size_t owned() const { return k1_ - k0_; }
  std::size_t ghosts() const { return ghosts_; }

 private:
  int owner(Index k) const { return block_owner_[static_cast<std::size_t>(k) / sum_block]; }
  bool mine(Index k) const { return static_cast<std::size_t>(k) >= k0_ && static_cast<std::size_t>(k) < k1_; }
  void split(const Model& m);
  void gather_owned(std::initializer_list<std::vector<double>*> arrays);
  void select_bonds(const BondList& b);
  void refresh_bond_images(const BondList& b);
  void note_breakable(const BondList& b);
  void drop_broken_bonds(const std::vector<std::size_t>& gone, const BondList& b);
  void select_pairs(const PairList& pl, std::size_t from);
  void build_halo();
  void exchange_halo(ParticleStore& p);
  // dem: the DEM's wall contacts (their shear springs advanced by dt_advance), else the walls' pushes.
  void drivers(Model& m, NeighbourList& nl, double time, DemPass* dem = nullptr, double dt_advance = 0);
  ForcePass dem_force_pass(Model& m, NeighbourList& nl, double time, double half_step, bool want_energy);
  bool gather_breaks(bool breakable);
  void book_pass(const std::array<double, 5>& t);

  MPI_Comm comm_;
  int rank_ = 0, size_ = 1;
  std::size_t n_ = 0, k0_ = 0, k1_ = 0;   // owned particles [k0, k1)
  std::vector<std::size_t> block_start_;   // rank r: blocks [block_start[r], block_start[r + 1])
  std::vector<int> block_owner_;
  std::vector<int> counts_, displs_;       // scratch of the collectives
  // The values of `arrays` of these particles (ascending) from their owners to every rank.
  void gather_of(const std::vector<Index>& particles, std::vector<double>* const* arrays, int count);
  std::vector<double> positions_of_;       // gather_of's
  // This rank's bonds and pairs (touching an owned particle), in model order.
  BondList bonds_;
  std::vector<std::size_t> bond_of_;       // their indices in the model's list
  std::uint64_t bond_stamp_ = 0, bond_ends_stamp_ = 0;
  bool breakable_ = true;                  // some bond of the model has a finite r_cut
  PairList pairs_;
  std::vector<std::size_t> pair_of_;       // their indices in the model's list
  bool dem_ = false;                       // the DEM: its angles and spins in the halo
  bool dem_breakable_ = false;             // some parallel bond has a finite strength
  std::vector<std::size_t> dem_breaks_;    // bonds of the selection failing in this pass
  DemPass dem_pass_;
  std::vector<double> history_;            // sync_dem_history's
  std::size_t pairs_seen_ = 0;             // model pairs looked at since the last rebuild
  std::int64_t builds_seen_ = -1;
  std::int64_t orders_seen_ = 0;           // NeighbourList::pair_orders at the last selection
  bool halo_dirty_ = true;
  // The halo: per neighbour rank, the owned particles it needs and the ghosts it sends, ascending.
  struct Link {
    int rank;
    std::vector<Index> send, recv;
    std::vector<double> send_buf, recv_buf;
  };
  std::vector<Link> links_;
  std::vector<MPI_Request> requests_;
  std::size_t ghosts_ = 0;
  // Breaks: (bond index, fracture energy bits) reported here, and everyone's.
  std::vector<std::size_t> to_break_, gone_;
  std::vector<std::uint64_t> my_breaks_, all_breaks_;
  std::vector<std::pair<std::uint64_t, double>> sorted_;
  std::unique_ptr<MpiFrictionShare> friction_;  // made by the first frictional kick
  // The counters of the shares that renumberings dropped (order_changed), for report().
  struct SharedFriction {
    double seconds = 0, bytes_sent = 0, seconds_gather = 0, seconds_plan = 0;
    std::int64_t messages = 0, plans = 0, plans_replicated = 0;
    void add(const MpiFrictionShare& f) {
      seconds += f.seconds; bytes_sent += f.bytes_sent; seconds_gather += f.seconds_gather;
      seconds_plan += f.seconds_plan; messages += f.messages; plans += f.plans; plans_replicated += f.plans_replicated;
    }
  } shares_;
  std::vector<double> energy_blocks_;      // an energy sample's partials (force_pass)
  std::vector<double> driver_sum_;         // plate members' forces, then wall candidates' pushes
  double seconds_halo_ = 0, seconds_bonds_ = 0, seconds_breaks_ = 0, seconds_pairs_ = 0,
         seconds_drivers_ = 0, seconds_select_ = 0, seconds_sync_ = 0,
         seconds_subset_ = 0,  // (gather_of's)
         seconds_rebuild_sync_ = 0;
  std::int64_t passes_ = 0, chained_passes_ = 0, selects_ = 0, syncs_ = 0, migrations_ = 0;
  std::int64_t subset_syncs_ = 0;  // sync_state_of's
  std::int64_t position_syncs_ = 0, local_syncs_ = 0;  // the pairs' positions gathered; some (sync_positions_of)
  std::int64_t rebuild_syncs_ = 0;                     // every position gathered (sync_positions)
  std::int64_t local_kept_ = 0;                        // builds after sync_positions_of that kept the contacts
  std::array<double, 5> friction_times_{};             // note_friction_times: this rank's, so far
};

}  // namespace lsm::parallel
