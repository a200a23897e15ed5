#include "lsm/model/lattice.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace lsm {

void add_triangular_lattice(ParticleStore& p, const LatticeConfig& c, GlobalId first_id) {
  const double s = c.spacing, row = s * std::numbers::sqrt3 / 2.0;
  const double a = c.angle_deg * std::numbers::pi / 180.0, ca = std::cos(a), sa = std::sin(a);
  GlobalId id = first_id;
  if (c.region) {  // the sites of the lattice through origin that lie inside the rectangle
    const auto& r = *c.region;
    double bmin = INFINITY, bmax = -INFINITY, imin = INFINITY, imax = -INFINITY;
    for (const double cx : {r[0], r[2]})
      for (const double cy : {r[1], r[3]}) {  // the corners in the lattice's own frame
        const double dx = cx - c.origin[0], dy = cy - c.origin[1];
        const double lx = ca * dx + sa * dy, ly = -sa * dx + ca * dy;
        bmin = std::min(bmin, ly / row); bmax = std::max(bmax, ly / row);
        imin = std::min(imin, lx / s); imax = std::max(imax, lx / s);
      }
    for (long b = static_cast<long>(std::floor(bmin)) - 1; b <= static_cast<long>(std::ceil(bmax)) + 1; ++b)
      for (long i = static_cast<long>(std::floor(imin)) - 1; i <= static_cast<long>(std::ceil(imax)) + 1; ++i) {
        const double lx = i * s + ((b % 2 != 0) ? 0.5 * s : 0.0), ly = b * row;
        const double x = c.origin[0] + ca * lx - sa * ly, y = c.origin[1] + sa * lx + ca * ly;
        if (x >= r[0] && x <= r[2] && y >= r[1] && y <= r[3]) p.add_owned(id++, x, y, 0, 0, c.mass, 0.5 * s);
      }
    return;
  }
  p.reserve(p.size() + static_cast<std::size_t>(c.nx) * static_cast<std::size_t>(c.ny));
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
