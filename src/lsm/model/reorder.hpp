#pragma once
// Particles renumbered in space (issue 8's spatial sorting, issue 9's migration). The sum blocks of the particle order (core/threads.hpp) are what threads and MPI
// ranks own, so a block whose particles have spread over the box (a sheared gouge mixes) makes
// every rank's region and halo grow and every pass read memory out of order. At a neighbour
// rebuild the stepper may renumber the particles in rows of cells again (or along a Hilbert
// curve: SortOrder), so each block, and each rank's range of blocks, is a compact strip (or patch)
// again, and a particle that moved into another rank's range now belongs to that rank. Global ids
// never change.
#include <array>
#include <cstdint>
#include <vector>

#include "lsm/model/model.hpp"

namespace lsm {

// How scattered the sum blocks are: the sum over blocks of the area of their particles' bounding
// box (each side widened by `spacing`, periodic positions wrapped into the box), over the area of
// the whole set's (the box on periodic axes). About 1 for blocks that tile the box (rows of a
// lattice, patches of the curve), up to the block count for a random order.
double order_spread(const ParticleStore& p, const Box& box, double spacing);

// The orders a renumbering can give (neighbour.sort_order), over cells `spacing` wide:
// rows: row after row of cells, each row along the box's shorter side (so the ranks' ranges are
//   strips across its longer side): the builders' order, whose neighbours one row up are a
//   regular stream in memory (the fastest on one core: the 1M lattice 11.5 ms a step sorted so,
//   19-20 along the curve);
// hilbert: along a Hilbert curve, whose stretches are compact (its halves and quarters are the
//   box's halves and quadrants): the ranks' regions a grid would give, with a shorter boundary
//   than strips once there are many ranks, but neighbours across the curve's folds far apart in memory;
// grid: tile after tile of a px x py grid over the box (tile iy * px + ix, each of equal cells),
//   rows along x within a tile: the ranks' regions are the grid's sub-domains when there are
//   px py of them (neighbour.grid), as a domain-decomposition code cuts the box.
enum class SortOrder { rows, hilbert, grid };

// The particles' order: order[new] = old (ties in a cell keep their present order). A pure
// function of the positions, so the same on every rank and for any thread count.
// grid: the tiles (px, py >= 1) of SortOrder::grid.
std::vector<Index> spatial_order(const ParticleStore& p, const Box& box, double spacing, SortOrder how,
                                 std::array<int, 2> grid = {1, 1});
inline std::vector<Index> hilbert_order(const ParticleStore& p, const Box& box, double spacing) {
  return spatial_order(p, box, spacing, SortOrder::hilbert);
}

// InputError unless order lists each of 0..n-1 once.
void check_order(const std::vector<Index>& order, std::size_t n);

// Renumbers the model's particles: particle order[k] becomes k (check_order first). Every per-particle array is
// permuted in place (numpy views stay valid), the id index, the bonds (ends renumbered, i < j
// except in the DEM, whose bonds keep their orientation, sorted by their ends; the DEM's bond
// state moves with them) and the plates' members (ascending) follow.
// Returns new_of_old, for the lists the model does not hold (the neighbour list).
std::vector<Index> renumber(Model& m, const std::vector<Index>& order);

}  // namespace lsm
