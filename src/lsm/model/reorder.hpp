#pragma once
// Particles renumbered along a space-filling curve (issue 8's spatial sorting, issue 9's
// migration). The sum blocks of the particle order (core/threads.hpp) are what threads and MPI
// ranks own, so a block whose particles have spread over the box (a sheared gouge mixes) makes
// every rank's region and halo grow and every pass read memory out of order. At a neighbour
// rebuild the stepper may renumber the particles along a Hilbert curve: contiguous ranges of the
// curve are compact regions (its halves and quarters are the box's halves and quadrants), so each
// block, and each rank's range of blocks, is a compact patch again, and a particle that moved into
// another rank's patch now belongs to that rank. Global ids never change.
#include <cstdint>
#include <vector>

#include "lsm/model/model.hpp"

namespace lsm {

// How scattered the sum blocks are: the sum over blocks of the area of their particles' bounding
// box (each side widened by `spacing`, periodic positions wrapped into the box), over the area of
// the whole set's (the box on periodic axes). About 1 for blocks that tile the box (rows of a
// lattice, patches of the curve), up to the block count for a random order.
double order_spread(const ParticleStore& p, const Box& box, double spacing);

// The particles' order along a Hilbert curve through cells `spacing` wide: order[new] = old
// (ties in a cell keep their present order). A pure function of the positions, so the same on
// every rank and for any thread count.
std::vector<Index> hilbert_order(const ParticleStore& p, const Box& box, double spacing);

// InputError unless order lists each of 0..n-1 once.
void check_order(const std::vector<Index>& order, std::size_t n);

// Renumbers the model's particles: particle order[k] becomes k (check_order first). Every per-particle array is
// permuted in place (numpy views stay valid), the id index, the bonds (ends renumbered, i < j
// except in the DEM, whose bonds keep their orientation, sorted by their ends; the DEM's bond
// state moves with them) and the plates' members (ascending) follow.
// Returns new_of_old, for the lists the model does not hold (the neighbour list).
std::vector<Index> renumber(Model& m, const std::vector<Index>& order);

}  // namespace lsm
