#pragma once
// The random lattice (MODEL.md section 1): a dense random packing of polydisperse discs filling a
// rectangle, periodic or walled along each axis. Discs are drawn until their area reaches the
// target solid fraction, dropped at random positions, and pushed apart by minimising the soft
// overlap energy sum 1/2 (R_i + R_j - r)^2 (and the same against the walls) with FIRE on a cell
// grid, until no overlap exceeds the tolerance. Deterministic from the seed; O(N) per iteration.
#include <array>
#include <cstdint>
#include <vector>

#include "lsm/core/box.hpp"

namespace lsm {

enum class RadiusDistribution { uniform, log_uniform };

struct PackingSpec {
  std::array<double, 4> region{0, 0, 20, 20};   // xmin, ymin, xmax, ymax
  std::array<bool, 2> periodic{false, false};   // else flat walls at the region's edges
  double radius_min = 0.4, radius_max = 0.6;
  RadiusDistribution distribution = RadiusDistribution::uniform;
  double solid_fraction = 0.84;                 // disc area over region area, before relaxation
  double overlap = 0.01;                        // largest (R_i + R_j - r) / (R_i + R_j) accepted
  std::int64_t max_iterations = 20000;
  std::uint64_t seed = 1;
};

struct Packing {
  std::vector<double> x, y, radius;  // sorted along rows of cells, so neighbours sit close in memory
  double solid_fraction = 0;         // sum of pi R^2 over the region's area (after any shrink)
  double max_overlap = 0;            // largest relative overlap left, pairs and walls
  double shrink = 1;                 // radii scale applied when the relaxation stalled above the tolerance
  std::int64_t iterations = 0;
};

// Throws InputError (naming packing.*) when the region cannot hold one disc.
Packing random_packing(const PackingSpec& spec);

}  // namespace lsm
