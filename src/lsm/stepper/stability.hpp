#pragma once
// Stability limit of the step from the actual stiffnesses and masses (MODEL.md section 3).
#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"

namespace lsm {

struct StabilityLimit {
  double omega_max = 0;   // upper bound of the highest angular frequency
  double dt_limit = 0;    // 2 / omega_max
  Index stiffest = -1;    // particle that sets the bound
  bool by_contact = false;  // set by a contact that may form (the lightest particles', a wall's)
};

// omega_max^2 <= max_i 2 lambda_max(sum_{springs of i} k e e^T) / m_i, a rigorous bound from
// (e.(x_j - x_i))^2 <= 2 (e.x_i)^2 + 2 (e.x_j)^2; exact (6 k/m) for the regular lattice.
// Counts bonds and the unbonded pairs in contact; particles with imposed motion do not move freely.
// A contact not made yet bounds it too, once made: the two lightest free particles touching,
// omega^2 = k (1/m_1 + 1/m_2) (or the lightest on an imposed particle, k / m_1), and the lightest
// on the stiffest wall, k_wall / m_1: a step above 2 / omega blows up the first such collision.
StabilityLimit stability_limit(const Model& m, const PairList& pairs);

}  // namespace lsm
