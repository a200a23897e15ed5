#pragma once
// Unbonded pairs that may touch, found on a cell grid with a Verlet skin. The list holds every
// unbonded pair closer than (contact range + skin); it is rebuilt only once some particle may have
// moved more than half the skin since the last build (LAMMPS' rule).
#include <cstdint>
#include <functional>
#include <unordered_map>
#include <vector>

#include "lsm/core/box.hpp"
#include "lsm/core/particles.hpp"
#include "lsm/model/bonds.hpp"
#include "lsm/model/model.hpp"

namespace lsm {

struct PairList {
  std::vector<Index> i, j;
  std::vector<std::int8_t> image_x, image_y;
  std::vector<double> r0;  // contact distance: R_i + R_j, or less for a pair whose bond broke
  // Friction memory of the pair, carried across kicks and rebuilds: slip direction before the next
  // kick (0 stuck, +1/-1) and the last kick's friction force (the warm start).
  std::vector<std::int8_t> prior;
  std::vector<double> friction;
  std::uint64_t stamp = new_stamp();  // changes with every clear and add (bonds.hpp)

  std::size_t size() const { return i.size(); }
  void clear() {
    i.clear(); j.clear(); image_x.clear(); image_y.clear(); r0.clear(); prior.clear(); friction.clear();
    stamp = new_stamp();
  }
  void add(Index a, Index b, std::int8_t ix, std::int8_t iy, double rest) {
    i.push_back(a); j.push_back(b); image_x.push_back(ix); image_y.push_back(iy); r0.push_back(rest);
    prior.push_back(0); friction.push_back(0.0);
    stamp = new_stamp();
  }
};

// Particles that may touch one wall before the next rebuild, with their friction memory.
struct WallCandidates {
  std::vector<Index> particle;
  std::vector<std::int8_t> prior;
  std::vector<double> friction;
  std::array<double, 2> force{0, 0};  // normal force of the wall on all particles, current positions
};

struct CheckpointAccess;

class NeighbourList {
 public:
  explicit NeighbourList(double skin = 0.3) : skin_(skin) {}

  // Wraps periodic positions into the box, re-derives bond images, and lists unbonded pairs.
  void build(ParticleStore& p, const Box& box, BondList& bonds, const BrokenPairs& broken,
             const std::vector<Wall>& walls = {}, double time = 0.0);

  // Every pair (bonded or not) with separation below `range`, images by nearest image; for
  // lattice generation and input checks. Positions must be inside the box for periodic axes.
  static PairList all_pairs_within(const ParticleStore& p, const Box& box, double range);
  // The same pairs handed to visit(i, j, image_x, image_y) one by one, in the same order, with no
  // list kept: the model build's searches, whose list would be its largest array (three pairs a
  // particle on a lattice, 27 bytes each).
  static void for_each_pair_within(const ParticleStore& p, const Box& box, double range,
                                   const std::function<void(Index, Index, std::int8_t, std::int8_t)>& visit);

  // The particles were renumbered (model/reorder.hpp: new_of_old[old] = new) just before a build:
  // the pairs and wall candidates point at them again, so that build finds their friction memory.
  void renumber(const std::vector<Index>& new_of_old);

  // Called once per step with the largest displacement any particle made in it (an upper bound);
  // returns true when the list must be rebuilt before the next force evaluation.
  bool note_step_displacement(double max_step_displacement);
  // Check against the positions at the last build, used when the bound says "maybe": at least
  // the largest displacement, by at most the float rounding of the kept positions.
  double max_displacement_since_build(const ParticleStore& p) const;
  // The same over the particles [k0, k1) only (a rank's share under MPI).
  double max_displacement_since_build(const ParticleStore& p, std::size_t k0, std::size_t k1) const;

  const PairList& pairs() const { return pairs_; }
  PairList& pairs() { return pairs_; }
  const std::vector<WallCandidates>& walls() const { return walls_; }
  std::vector<WallCandidates>& walls() { return walls_; }
  double skin() const { return skin_; }
  double cutoff() const { return cutoff_; }  // contact range + skin
  std::int64_t builds() const { return builds_; }
  // The contacts of broken bonds join the list at its end, in the order they broke, so the pair
  // loop reads far-apart particles; once those out of order are an eighth of the list, it is
  // merged back into order of the first particle (ties keep their order). A pure function of the
  // list, so the same for any thread count and after a resume. True when it reordered.
  bool order_pairs();
  // Whether order_pairs may move pairs (the list changed since it last looked).
  bool pairs_may_reorder() const { return pairs_.stamp != ordered_stamp_; }
  std::int64_t pair_orders() const { return orders_; }  // reorderings so far (the slots moved)
  double displacement_bound() const { return bound_; }
  void set_displacement_bound(double b) { bound_ = b; }

 private:
  friend struct CheckpointAccess;
  double skin_;
  double cutoff_ = 0;
  double bound_ = 0;
  std::int64_t builds_ = 0, orders_ = 0;
  std::uint64_t ordered_stamp_ = 0;  // the pair list's stamp when order_pairs last looked
  PairList pairs_;
  std::vector<WallCandidates> walls_;
  // Positions at the last build, rounded to float (8 bytes a particle less, a twenty-fifth of a
  // bonded lattice's state); ref_error_ bounds the rounding's distance over all particles, and
  // the exact check adds it, so a rebuild is never late (at most that much early).
  std::vector<float> x_ref_, y_ref_;  // from (ref_x0_, ref_y0_), the lowest corner at the build
  double ref_x0_ = 0, ref_y0_ = 0;
  double ref_error_ = 0;
  struct Memory { std::int8_t prior; double friction; };  // the same whichever end is i
};

}  // namespace lsm
