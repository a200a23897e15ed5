#pragma once
// Small builders shared by the physics tests: scenarios made in code, not from TOML.
#include <cmath>
#include <numbers>

#include "lsm/run/runner.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm::test {

inline Config periodic_lattice(int nx, int ny) {
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = nx;
  c.lattice->ny = ny;
  c.boundary_x = Boundary::periodic;
  c.boundary_y = Boundary::periodic;
  return c;
}

inline constexpr double lattice_E = 2.0 / std::numbers::sqrt3;     // 2k/sqrt(3)
inline constexpr double lattice_nu = 1.0 / 3.0;
inline const double wave_p = std::sqrt(9.0 / 8.0);                  // r0 sqrt(9k/8m)
inline const double wave_s = std::sqrt(3.0 / 8.0);                  // r0 sqrt(3k/8m)

}  // namespace lsm::test
