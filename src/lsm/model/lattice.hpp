#pragma once
// Regular triangular lattice (MODEL.md section 1): rows of nx particles, spacing r0, odd rows
// shifted by r0/2, rotated by `angle_deg` about the origin; or, with a region, the sites of that
// lattice (continued in every direction) whose centres lie inside the rectangle.
#include "lsm/core/box.hpp"
#include "lsm/core/particles.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm {

// Adds the lattice's particles (radius r0/2) with global ids first_id, first_id + 1, ...
void add_triangular_lattice(ParticleStore& p, const LatticeConfig& c, GlobalId first_id);

// The periodic cell that tiles the unrotated lattice: nx r0 by ny r0 sqrt(3)/2.
Box lattice_box(const LatticeConfig& c, bool periodic_x, bool periodic_y);

}  // namespace lsm
