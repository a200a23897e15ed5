#pragma once
// Spatial domain decomposition for MPI runs (issue 9): a px x py grid of sub-domains over the box,
// the owner rank of a position, each sub-domain's neighbour ranks with the periodic image shift, and
// the ghost band (every point within the ghost width of a sub-domain, periodic images included).
// Pure geometry: no MPI here, so the serial build tests it.
#include <array>
#include <cstdint>
#include <vector>

#include "lsm/core/box.hpp"

namespace lsm::parallel {

struct GridShape {
  int px = 1, py = 1;  // sub-domains along x and y; rank = iy * px + ix
  int ranks() const { return px * py; }
};

// The grid for `ranks` sub-domains that minimises a sub-domain's perimeter Lx/px + Ly/py (the ghost
// band each rank receives; for a walled box this is also the total cut length), among grids whose
// sub-domains are at least min_extent wide and high. Ties: more columns. InputError if none fits.
GridShape choose_grid(int ranks, const Box& box, double min_extent = 0.0);

// A rank that receives ghosts from this sub-domain, and the image shift (in box lengths, as in Box
// and the pair lists) that a position sent there takes: x + shift_x * Lx.
struct Neighbour {
  int rank;
  std::array<std::int8_t, 2> shift;
  bool operator==(const Neighbour&) const = default;
};

// Ghost particles one rank holds per step, estimated at a uniform density, and their bytes.
struct CommVolume {
  double band_area;  // area of the ghost band inside the box
  double ghosts;     // density * band_area
  double bytes;      // ghosts * bytes_per_ghost, received (and about as much sent) per exchange
};

class Decomposition {
 public:
  // ghost_width = interaction range + skin; every sub-domain must be at least that wide and high,
  // so that ghosts come only from the 8 surrounding sub-domains (InputError otherwise).
  Decomposition(const Box& box, GridShape shape, double ghost_width);
  // The grid chosen by choose_grid for this rank count.
  Decomposition(const Box& box, int ranks, double ghost_width);

  const Box& box() const { return box_; }
  GridShape shape() const { return shape_; }
  int ranks() const { return shape_.ranks(); }
  double ghost_width() const { return width_; }

  // Sub-domain of a rank: [lo, hi) along each axis.
  std::array<double, 2> lo(int rank) const;
  std::array<double, 2> hi(int rank) const;
  // The one rank owning a position: wrapped along periodic axes; clamped to the edge sub-domains
  // along walled ones (a particle out of a walled box still has an owner).
  int owner(double x, double y) const;
  // Ranks this sub-domain sends ghosts to (and receives from: the relation is symmetric with the
  // opposite shift), each (rank, shift) once; with one sub-domain along a periodic axis the rank is
  // its own neighbour (the periodic-image ghosts of a serial run).
  const std::vector<Neighbour>& neighbours(int rank) const { return neighbours_[rank]; }
  // Where a particle of `owner_rank` at (x, y) is a ghost: every (rank, shift) whose sub-domain lies
  // within the ghost width of the shifted position (Euclidean distance to the rectangle). Appends
  // to out, which it clears first.
  void ghost_destinations(int owner_rank, double x, double y, std::vector<Neighbour>& out) const;
  // Distance from a point to a rank's sub-domain (0 inside).
  double distance_to(int rank, double x, double y) const;

  // The ghost band of a rank: strips of the ghost width along each side that has a neighbour and a
  // quarter disc at each corner that has both, so 2 w (a + b) + pi w^2 for an interior sub-domain
  // of a x b. Times the number density: ghosts per rank per step.
  CommVolume comm_volume(int rank, double density, double bytes_per_ghost) const;

 private:
  std::array<int, 2> cell_of(int rank) const { return {rank % shape_.px, rank / shape_.px}; }
  double edge(int axis, int i) const;  // lower edge of sub-domain column / row i
  int cell_along(int axis, double p) const;

  Box box_;
  GridShape shape_;
  double width_;
  std::vector<std::vector<Neighbour>> neighbours_;
};

}  // namespace lsm::parallel
