#include "lsm/stepper/forces.hpp"

#include <cmath>

#include "lsm/physics/interactions.hpp"

namespace lsm {
namespace {

template <bool Energy>
double bond_loop(Model& m, std::vector<std::size_t>& to_break, bool breaking) {
  ParticleStore& p = m.particles;
  const BondList& b = m.bonds;
  const double lx = m.box.length[0], ly = m.box.length[1];
  double* fx = p.fx.data();
  double* fy = p.fy.data();
  const double* x = p.x.data();
  const double* y = p.y.data();
  double u = 0;
  const std::size_t nb = b.size();
  for (std::size_t q = 0; q < nb; ++q) {
    const Index i = b.i[q], j = b.j[q];
    const double dx = x[j] - x[i] + b.image_x[q] * lx;
    const double dy = y[j] - y[i] + b.image_y[q] * ly;
    const double r = std::sqrt(dx * dx + dy * dy);
    if (r > b.r_cut[q] && breaking) [[unlikely]] {
      to_break.push_back(q);
      continue;
    }
    const double s = bond_force_factor(b.k[q], b.r0[q], r);
    fx[i] += s * dx; fy[i] += s * dy;
    fx[j] -= s * dx; fy[j] -= s * dy;
    if constexpr (Energy) u += bond_energy(b.k[q], b.r0[q], r);
  }
  return u;
}

template <bool Energy>
double pair_loop(Model& m, const PairList& pl) {
  ParticleStore& p = m.particles;
  const double lx = m.box.length[0], ly = m.box.length[1], k = m.contact_k;
  double* fx = p.fx.data();
  double* fy = p.fy.data();
  const double* x = p.x.data();
  const double* y = p.y.data();
  double u = 0;
  const std::size_t np = pl.size();
  for (std::size_t q = 0; q < np; ++q) {
    const Index i = pl.i[q], j = pl.j[q];
    const double dx = x[j] - x[i] + pl.image_x[q] * lx;
    const double dy = y[j] - y[i] + pl.image_y[q] * ly;
    const double r2 = dx * dx + dy * dy;
    const double r0 = pl.r0[q];
    if (r2 >= r0 * r0) continue;
    const double r = std::sqrt(r2);
    const double s = repulsion_force_factor(k, r0, r);
    fx[i] += s * dx; fy[i] += s * dy;
    fx[j] -= s * dx; fy[j] -= s * dy;
    if constexpr (Energy) u += repulsion_energy(k, r0, r);
  }
  return u;
}

}  // namespace

ForcePass compute_forces(Model& m, PairList& pairs, bool want_energy, bool breaking,
                         double half_step) {
  ParticleStore& p = m.particles;
  const std::size_t n = p.size();
  const double gx = m.gravity[0], gy = m.gravity[1];
  // Body force on particles integrated by forces; an imposed motion absorbs it.
  for (std::size_t k = 0; k < n; ++k) {
    const double w = p.motion_group[k] == free_motion ? p.mass[k] : 0.0;
    p.fx[k] = w * gx;
    p.fy[k] = w * gy;
  }
  ForcePass out;
  static thread_local std::vector<std::size_t> to_break;
  to_break.clear();
  out.potential = want_energy ? bond_loop<true>(m, to_break, breaking)
                              : bond_loop<false>(m, to_break, breaking);
  for (std::size_t t = to_break.size(); t-- > 0;) {  // descending: swap-remove keeps indices valid
    const std::size_t q = to_break[t];
    BondList& b = m.bonds;
    const Index i = b.i[q], j = b.j[q];
    const double dx = p.x[j] - p.x[i] + b.image_x[q] * m.box.length[0];
    const double dy = p.y[j] - p.y[i] + b.image_y[q] * m.box.length[1];
    const double r = std::sqrt(dx * dx + dy * dy);
    const double s = bond_force_factor(b.k[q], b.r0[q], r);
    const double opening = dx * (p.vx[j] - p.vx[i]) + dy * (p.vy[j] - p.vy[i]);
    out.fracture += bond_energy(b.k[q], b.r0[q], r) - half_step * s * opening;
    const double r0_contact = std::min(p.radius[i] + p.radius[j], b.r0[q]);
    m.broken.emplace(pair_key(p.gid[i], p.gid[j]), b.r0[q]);
    pairs.add(i, j, b.image_x[q], b.image_y[q], r0_contact);
    ++p.broken_bonds[i];
    ++p.broken_bonds[j];
    b.remove(q);
    ++out.broken;
  }
  out.potential += want_energy ? pair_loop<true>(m, pairs) : pair_loop<false>(m, pairs);
  return out;
}

}  // namespace lsm
