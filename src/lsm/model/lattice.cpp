#include "lsm/model/lattice.hpp"

#include <cmath>
#include <numbers>

namespace lsm {

void add_triangular_lattice(ParticleStore& p, const LatticeConfig& c, GlobalId first_id) {
  const double s = c.spacing, row = s * std::numbers::sqrt3 / 2.0;
  const double a = c.angle_deg * std::numbers::pi / 180.0, ca = std::cos(a), sa = std::sin(a);
  GlobalId id = first_id;
  for (int b = 0; b < c.ny; ++b)
    for (int i = 0; i < c.nx; ++i) {
      const double lx = i * s + ((b % 2) ? 0.5 * s : 0.0), ly = b * row;
      p.add_owned(id++, c.origin[0] + ca * lx - sa * ly, c.origin[1] + sa * lx + ca * ly, 0, 0,
                  c.mass, 0.5 * s);
    }
}

Box lattice_box(const LatticeConfig& c, bool periodic_x, bool periodic_y) {
  const double s = c.spacing, row = s * std::numbers::sqrt3 / 2.0;
  Box box;
  box.lo = {c.origin[0] - 0.25 * s, c.origin[1] - 0.5 * row};
  box.length = {c.nx * s, c.ny * row};
  box.periodic = {periodic_x, periodic_y};
  return box;
}

}  // namespace lsm
