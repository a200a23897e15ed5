#pragma once
// The friction solve shared by MPI ranks (issue 9) with the serial solve's bits. The sweeps'
// order (ContactSchedule) has phases whose units share no particle: the tiles' inner contacts,
// then the seams' three phases. Each tile and each seam group is solved by one rank; after each
// phase a rank sends the velocities (and revisit tallies) of the particles it changed to the
// ranks that need them: those solving or accounting another contact of the particle, and its
// owner (the rank integrating it). Every rank holds the whole contact list (built from the
// replicated state), so sender and receiver derive the same lists with no handshake. The plan
// and the packing are here; the messages are the few primitives an implementation gives
// (parallel/mpi_step.cpp), called a few times a sweep, never per contact.
#include <algorithm>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "lsm/core/particles.hpp"

namespace lsm {

struct BodyHot;
struct FrictionContacts;
struct ContactSchedule;

class FrictionShare {
 public:
  // block_owner: the rank integrating each sum block of particles (contiguous per rank).
  FrictionShare(int rank, int ranks, std::vector<int> block_owner);
  virtual ~FrictionShare() = default;
  int rank() const { return rank_; }
  int ranks() const { return ranks_; }

  // Who solves which contact and what each phase sends where, for the schedule's contacts (kept
  // while the schedule's version is the one planned for: false then, the mode kept too). At most
  // replicate_at_most contacts are solved whole by every rank (replicated()): no message inside the solve, the
  // bodies of its particles exchanged once before the kick; the few contacts of a fault or a
  // fracture cost less so than the messages of a shared sweep. The serial bits either way.
  bool plan(const ContactSchedule& S, const Index* i, const Index* j, std::size_t particles,
            std::size_t replicate_at_most = 0);
  // Replicated, the solve runs without the share (the serial solve on every rank, its bodies
  // over over_particles): the phases' messages, whole and send_results are not called.
  bool replicated() const { return replicated_; }
  // A sum of what this rank solved (or accounted) over the ranks, in place: every rank solved it
  // all in a replicated solve, so nothing to add.
  void sum_solved(double* v, int count) {
    if (!replicated_) sum(v, count);
  }
  // f(q0, q1) over the particles whose bodies this rank keeps current: its owned range, then each
  // other particle of its contacts (and of its tiles' contacts) alone.
  template <class F>
  void over_particles(std::size_t particles, F&& f) const {
    f(std::min(particles, owned_first()), std::min(particles, owned_last()));
    for (Index p : needed_) f(static_cast<std::size_t>(p), static_cast<std::size_t>(p) + 1);
  }
  const std::vector<Index>& needed() const { return needed_; }
  // The needed particles' values of the `count` per-particle arrays from their owners (after a
  // sync of the positions alone, before a shared kick).
  void exchange_needed(double* const* arrays, int count);

  // This rank's contacts of tile t: ranges[q] = [first, second) for q in range_start[t] ..
  // range_start[t + 1] (its inner contacts and its groups' seam contacts there), ascending.
  std::vector<std::int32_t> range_start;
  std::vector<std::pair<std::int32_t, std::int32_t>> ranges;
  std::vector<std::uint8_t> tile_mine, group_mine;  // per tile, per seam group
  // The contacts of the tiles not its own that touch an owned particle, ascending, those of tile t
  // at heat_start[t] .. heat_start[t + 1] (its own tiles' contacts add their heat as they are
  // accounted: the particles' heat in contact order, tile by tile).
  std::vector<std::int32_t> heat_contacts, heat_start;
  bool owns(Index p) const { return p >= first_ && p < last_; }
  bool owns_tile(std::size_t t) const { return tile_mine[t] != 0; }
  std::size_t owned_first() const { return static_cast<std::size_t>(first_); }
  std::size_t owned_last() const { return static_cast<std::size_t>(last_); }

  // After phase ph (0: the tiles' inner contacts; 1, 2, 3: the seams' phases) of a sweep or the
  // warm start: the velocities and tallies of the particles this rank changed, to those needing them.
  void after_phase(int ph, BodyHot* body);
  // Every contact's working copy, mu_d N, u_start and force, and every particle's body, made
  // current on every rank (before a line pass or an exact solve, which then run on all alike),
  // and the tangents (c.tx, c.ty) from the working copies (after a refill of the contacts each
  // rank's own are current: Simulation::refill_contacts); lines marked moved by any rank's sweeps
  // are marked on all (dirty: per line, or null).
  void whole(FrictionContacts& c, BodyHot* body, std::size_t particles, std::uint8_t* dirty, std::size_t lines);
  // After the solve: the heat and force of this rank's contacts to the ranks that account them
  // (the owner of their tile sums its contact blocks; the owners of their particles add the heat).
  void send_results(FrictionContacts& c);
  // Every contact's outputs and memory (prior, u_start, force, state, next_prior, heat, u_end)
  // from the rank that solved it, and per particle (from its owner) the heat and, when kept, the
  // carry: the replicated state a checkpoint, an output or the next contact build reads.
  void gather_results(FrictionContacts& c, double* particle_heat, std::size_t particles);
  // After a contact build: the memory (force, next_prior) of this rank's contacts whose force is
  // NaN here (their pair was solved by another rank when last a contact, which alone then kept its
  // memory: FrictionShare's convention), from a rank that holds it.
  void fetch_memory(FrictionContacts& c);
  int owner(std::size_t k) const { return owner_[k]; }
  // Memory by keys: this rank's requests `want`; have(key, force, prior) answers another rank's
  // request when this rank holds it; take(key, force, prior) receives every answer (a collective).
  void exchange_memory(const std::vector<std::int64_t>& want,
                       const std::function<bool(std::int64_t, double&, std::int8_t&)>& have,
                       const std::function<void(std::int64_t, double, std::int8_t)>& take);

  double seconds_plan = 0, seconds_gather = 0;  // wall clock in plan() and the gathers' packing
  std::int64_t plans = 0, plans_replicated = 0;

  virtual double max(double v) = 0;           // over the ranks
  virtual void sum(double* v, int count) = 0;  // in place, over the ranks (exact: one term non-zero, or integers)
  // True when every rank passes the same value (one small collective).
  virtual bool same_on_all_ranks(std::uint64_t v) = 0;

 protected:
  struct Link {
    int rank = 0;
    std::vector<Index> send[4], recv[4];          // particles, per phase
    std::vector<std::int32_t> res_send, res_recv;  // contacts (send_results)
    std::vector<Index> need_send, need_recv;       // owned particles it needs; its particles needed here
    std::vector<double> send_buf, recv_buf;
  };
  // Each link's send_buf to its rank and its recv_buf (sized by the caller) from it; tag tells the use.
  virtual void swap(std::vector<Link>& links, int tag) = 0;
  // Allgatherv of bytes: this rank's `mine` bytes (in_place: its part of all already), into all at
  // displs[r] (counts[r] bytes from rank r). Every rank passes the same in_place.
  virtual void allgather(const void* mine, int bytes, void* all, const std::vector<int>& counts,
                         const std::vector<int>& displs, bool in_place) = 0;
  virtual void or_bytes(std::uint8_t* v, int count) = 0;

 private:
  template <class Pack, class Unpack>
  void gather_contacts(std::size_t n, std::size_t bytes, Pack&& pack, Unpack&& unpack);
  void gather_particles(void* data, std::size_t bytes, std::size_t particles);
  void plan_replicated(const ContactSchedule& S, const Index* ci, const Index* cj, std::size_t np);
  void list_needed(std::size_t np);

  int rank_, ranks_;
  std::vector<int> block_owner_;
  Index first_ = 0, last_ = 0;  // owned particles
  std::uint64_t version_ = 0;
  bool planned_ = false;
  bool replicated_ = false;
  std::size_t n_ = 0;
  std::vector<std::int16_t> owner_;  // per contact: the rank solving it
  std::vector<std::uint64_t> mask_;  // per particle: the ranks needing its body
  std::vector<Index> needed_;        // the particles this rank needs and does not own, ascending
  std::vector<std::size_t> own_count_;  // contacts solved by each rank
  std::vector<Link> links_;          // one per other rank
  std::vector<int> counts_, displs_;
  std::vector<unsigned char> mine_, all_;
};

}  // namespace lsm
