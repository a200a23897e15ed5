#include "lsm/stepper/stability.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "lsm/dem/dem_forces.hpp"

namespace lsm {

StabilityLimit stability_limit(const Model& m, const PairList& pairs) {
  const ParticleStore& p = m.particles;
  const std::size_t n = p.size();
  std::vector<double> axx(n, 0), ayy(n, 0), axy(n, 0);
  auto add = [&](Index i, Index j, double k, double dx, double dy) {
    const double r2 = dx * dx + dy * dy;
    const double cxx = k * dx * dx / r2, cyy = k * dy * dy / r2, cxy = k * dx * dy / r2;
    axx[i] += cxx; ayy[i] += cyy; axy[i] += cxy;
    axx[j] += cxx; ayy[j] += cyy; axy[j] += cxy;
  };
  const double lx = m.box.length[0], ly = m.box.length[1];
  const BondList& b = m.bonds;
  for (std::size_t q = 0; q < b.size(); ++q)
    if (b.alive(q))
      add(b.i[q], b.j[q], b.k(q), p.x[b.j[q]] - p.x[b.i[q]] + b.image_x[q] * lx,
          p.y[b.j[q]] - p.y[b.i[q]] + b.image_y[q] * ly);
  for (std::size_t q = 0; q < pairs.size(); ++q) {
    const double dx = p.x[pairs.j[q]] - p.x[pairs.i[q]] + pairs.image_x[q] * lx;
    const double dy = p.y[pairs.j[q]] - p.y[pairs.i[q]] + pairs.image_y[q] * ly;
    if (dx * dx + dy * dy < pairs.r0[q] * pairs.r0[q]) add(pairs.i[q], pairs.j[q], m.contact_k, dx, dy);
  }
  StabilityLimit out;
  double w2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (p.motion_group[k] != free_motion) continue;
    const double tr = axx[k] + ayy[k], det = axx[k] * ayy[k] - axy[k] * axy[k];
    const double lmax = 0.5 * tr + std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
    const double v = 2.0 * lmax * (1.0 / p.mass[k]);
    if (v > w2) { w2 = v; out.stiffest = static_cast<Index>(k); }
  }
  if (m.dem.params.on) w2 = std::max(w2, dem_omega2_bound(m, pairs));  // shear springs and spin
  // Contacts that may form later (two particles closing on each other, one falling on a wall).
  double m1 = INFINITY, m2 = INFINITY;
  Index lightest = -1;
  for (std::size_t k = 0; k < n; ++k) {
    if (p.motion_group[k] != free_motion) continue;
    const double mk = p.mass[k];
    if (mk < m1) {
      m2 = m1;
      m1 = mk;
      lightest = static_cast<Index>(k);
    } else if (mk < m2) {
      m2 = mk;
    }
  }
  if (lightest >= 0) {
    double later = m.contact_k * (1.0 / m1 + (std::isfinite(m2) ? 1.0 / m2 : 0.0));
    for (const Wall& w : m.walls) later = std::max(later, w.k / m1);
    if (later > w2) {
      w2 = later;
      out.stiffest = lightest;
      out.by_contact = true;
    }
  }
  out.omega_max = std::sqrt(w2);
  out.dt_limit = w2 > 0 ? 2.0 / out.omega_max : INFINITY;
  return out;
}

}  // namespace lsm
