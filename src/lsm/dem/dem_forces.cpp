#include "lsm/dem/dem_forces.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "lsm/core/threads.hpp"
#include "lsm/dem/contact_laws.hpp"
#include "lsm/stepper/forces.hpp"

namespace lsm {
namespace {

// Geometry and forces of one parallel bond's shear and bending part (the normal part is the
// BondList's), in the total form of contact_laws.hpp.
struct BondState {
  double dx, dy, r, tx, ty;
  double s, beta;         // shear displacement and relative rotation
  double fshear;          // ks s r0 / r: F_i = fshear t, F_j = -fshear t
  double tau_i, tau_j;    // torques
  double energy;          // shear + bending
  double kb;
};

BondState bond_state(const Model& m, std::size_t q) {
  const ParticleStore& p = m.particles;
  const BondList& b = m.bonds;
  const DemBonds& d = m.dem.bonds;
  const DemParams& prm = m.dem.params;
  const Index i = b.i[q], j = b.j[q];
  BondState st;
  st.dx = p.x[j] - p.x[i] + b.image_x[q] * m.box.length[0];
  st.dy = p.y[j] - p.y[i] + b.image_y[q] * m.box.length[1];
  st.r = std::sqrt(st.dx * st.dx + st.dy * st.dy);
  const double ex = st.dx / st.r, ey = st.dy / st.r;
  st.tx = -ey;
  st.ty = ex;
  const double phi = std::atan2(d.ex0[q] * ey - d.ey0[q] * ex, d.ex0[q] * ex + d.ey0[q] * ey);
  const double ti = p.theta[i] - d.theta_i0[q], tj = p.theta[j] - d.theta_j0[q];
  const double r0 = b.r0[q];
  st.s = r0 * phi - d.arm_i[q] * ti - d.arm_j[q] * tj;
  st.beta = tj - ti;
  st.kb = bond_bending_stiffness(b.k(q), prm.bending, d.width[q]);
  const double ks = prm.ks;
  st.fshear = ks * st.s * r0 / st.r;
  st.tau_i = ks * st.s * d.arm_i[q] + st.kb * st.beta;
  st.tau_j = ks * st.s * d.arm_j[q] - st.kb * st.beta;
  st.energy = 0.5 * ks * st.s * st.s + 0.5 * st.kb * st.beta * st.beta;
  return st;
}

// What a bond or pair adds to its particles: made for every one on the threads (each independent
// of the others), then added in bond / pair order on one thread, as one loop adds them, so any
// thread count gives the same bits; on one thread made and added in one loop. The making is the
// cost (atan2, sqrt and divisions), the adding a few adds.
// A part of kind 0 adds nothing (its other fields unset).
struct Part {
  double fx, fy, ti, tj, energy, heat;
  std::uint8_t kind;
};
// The parts of a pass, as arrays: most pairs of a list do not touch, and the adding reads their
// kind alone.
struct Parts {
  std::vector<double> fx, fy, ti, tj, energy, heat;
  std::vector<std::uint8_t> kind;
};
Parts& parts() {
  static thread_local Parts s;  // (kept: a pass allocates nothing once sizes settle)
  return s;
}
// An item's energy into its first particle's block, if the book takes that particle.
inline void book_energy(const EnergyBook* book, Index i, Index j, double e) {
  if (book && static_cast<std::size_t>(i) >= book->k0 && static_cast<std::size_t>(i) < book->k1)
    book->partial[energy_slot(i, j)] += e;
}

template <class Make, class Add>
void make_then_add(std::size_t n, Make&& make, Add&& add) {
  if (threads() == 1 || n <= sum_block) {
    for (std::size_t q = 0; q < n; ++q) {
      const Part w = make(q);
      if (w.kind) add(q, w);
    }
    return;
  }
  Parts& w = parts();
  for (auto* v : {&w.fx, &w.fy, &w.ti, &w.tj, &w.energy, &w.heat}) v->resize(n);
  w.kind.resize(n);
  for_blocks(n, [&](std::size_t q0, std::size_t q1, std::size_t) {
    for (std::size_t q = q0; q < q1; ++q) {
      const Part made = make(q);
      w.kind[q] = made.kind;
      if (!made.kind) continue;
      w.fx[q] = made.fx; w.fy[q] = made.fy; w.ti[q] = made.ti; w.tj[q] = made.tj;
      w.energy[q] = made.energy; w.heat[q] = made.heat;
    }
  });
  for (std::size_t q = 0; q < n; ++q)
    if (w.kind[q]) add(q, Part{w.fx[q], w.fy[q], w.ti[q], w.tj[q], w.energy[q], w.heat[q], w.kind[q]});
}

}  // namespace

void dem_setup(Model& m) {
  DemParams& prm = m.dem.params;
  prm.on = true;
  ParticleStore& p = m.particles;
  dem_prepare_rotation(p);
  m.contact_k = prm.kn;
  m.mu_s = m.mu_d = 0.0;  // friction lives in the shear springs
  BondList& b = m.bonds;
  DemBonds& d = m.dem.bonds;
  d.clear();
  for (std::size_t q = 0; q < b.size(); ++q) {
    const Index i = b.i[q], j = b.j[q];
    const double dx = p.x[j] - p.x[i] + b.image_x[q] * m.box.length[0];
    const double dy = p.y[j] - p.y[i] + b.image_y[q] * m.box.length[1];
    const double r = std::sqrt(dx * dx + dy * dy);
    const double ri = p.radius[i], rj = p.radius[j];
    // Arms in proportion to the radii and summing to r0, so the bond conserves angular momentum.
    const double ai = b.r0[q] * ri / (ri + rj), aj = b.r0[q] * rj / (ri + rj);
    d.add(dx / r, dy / r, ai, aj, 2.0 * std::min(ri, rj), p.theta[i], p.theta[j], prm.tensile, prm.shear);
    b.set_k(q, prm.kn);
    b.r_cut[q] = INFINITY;  // the DEM's strength criterion breaks bonds, not the stretch
  }
  b.stamp = b.ends_stamp = new_stamp();  // values changed in place
}

void dem_bond_forces(Model& m, PairList& pairs, bool breaking, double half_step, DemPass& out,
                     const DemShare* share) {
  ParticleStore& p = m.particles;
  std::fill(p.torque.begin(), p.torque.end(), 0.0);
  BondList& b = m.bonds;
  DemBonds& d = m.dem.bonds;
  static thread_local std::vector<std::size_t> to_break;
  to_break.clear();
  std::vector<std::size_t>& broken = share ? *share->breaks : to_break;
  const std::size_t* only = share ? share->bonds->data() : nullptr;
  auto make = [&](std::size_t t) {
    const std::size_t q = only ? only[t] : t;
    const BondState st = bond_state(m, q);
    bool breaks = false;
    if (breaking && std::isfinite(d.tensile[q] + d.shear[q])) {
      const double fn = b.k(q) * (st.r - b.r0[q]);
      breaks = bond_failure_index(fn, m.dem.params.ks * st.s, st.kb * st.beta, d.width[q], d.tensile[q],
                                  d.shear[q]) >= 1.0;
    }
    return Part{st.fshear * st.tx, st.fshear * st.ty, st.tau_i, st.tau_j, st.energy, 0.0,
                static_cast<std::uint8_t>(breaks ? 2 : 1)};  // (2: it breaks)
  };
  auto add = [&](std::size_t t, const Part& w) {
    const std::size_t q = only ? only[t] : t;
    if (w.kind == 2) [[unlikely]] {
      broken.push_back(q);
      return;
    }
    const Index i = b.i[q], j = b.j[q];
    p.fx[i] += w.fx; p.fy[i] += w.fy;
    p.fx[j] -= w.fx; p.fy[j] -= w.fy;
    p.torque[i] += w.ti;
    p.torque[j] += w.tj;
    book_energy(out.book, i, j, w.energy);
  };
  make_then_add(only ? share->bonds->size() : b.size(), make, add);
  if (share) return;
  for (std::size_t t = to_break.size(); t-- > 0;) {  // descending: swap-remove keeps indices valid
    const std::size_t q = to_break[t];
    out.fracture += dem_break_fracture(m, q, half_step);
    dem_retire_bond(m, pairs, q);
    ++out.broken;
  }
}

double dem_break_fracture(const Model& m, std::size_t q, double half_step) {
  const ParticleStore& p = m.particles;
  const BondList& b = m.bonds;
  const BondState st = bond_state(m, q);
  const Index i = b.i[q], j = b.j[q];
  const double fn = b.k(q) * (st.r - b.r0[q]);  // tension positive; F_i = fn e
  const double dvx = p.vx[j] - p.vx[i], dvy = p.vy[j] - p.vy[i];
  // The pair goes on as a contact (note_broken_bond), whose normal spring takes over at once the
  // compression it holds against its own rest length: that part is not released. (Booked as
  // fracture too, a block broken in compression made energy: dem-compare's DEM fracture ended
  // 4.1% out of balance.)
  const double r0c = broken_pair_r0(m, q);
  const double kn = m.dem.params.kn;
  const double fc = st.r < r0c ? kn * (st.r - r0c) : 0.0;  // the contact's, signed as fn
  const double held = 0.5 * fc * (st.r - r0c);
  const double power = -(fn - fc) * (st.dx * dvx + st.dy * dvy) / st.r - st.fshear * (st.tx * dvx + st.ty * dvy) +
                       st.tau_i * p.omega[i] + st.tau_j * p.omega[j];
  return 0.5 * b.k(q) * (st.r - b.r0[q]) * (st.r - b.r0[q]) - held + st.energy + half_step * power;
}

void dem_retire_bond(Model& m, PairList& pairs, std::size_t q) {
  retire_broken_bond(m, pairs, q);
  m.dem.bonds.remove(q);
}

void dem_heat_blocks(const Model& m, DemPass& out) { out.heat_blocks.assign(block_count(m.particles.size()), 0.0); }

double dem_heat_total(const std::vector<double>& heat_blocks) {
  double s = 0;
  for (const double h : heat_blocks) s += h;
  return s;
}

void dem_contact_forces(Model& m, PairList& pl, double dt_advance, DemPass& out, const DemShare* share) {
  ParticleStore& p = m.particles;
  const std::size_t* only = share ? share->pairs->data() : nullptr;
  const Index lo = share ? share->lo : 0, hi = share ? share->hi : static_cast<Index>(p.size());
  double* heat_blocks = out.heat_blocks.data();
  const DemParams& prm = m.dem.params;
  const double lx = m.box.length[0], ly = m.box.length[1], kn = prm.kn, ks = prm.ks, mu = prm.mu;
  const bool advance = dt_advance > 0;
  // What each pair adds: nothing, heat alone (it opened), or forces, torques and energy, after
  // its heat when the springs advance.
  enum : std::uint8_t { none = 0, heat_only = 1, pushes = 2 };
  auto make = [&](std::size_t t) {
    const std::size_t q = only ? only[t] : t;
    Part w{0, 0, 0, 0, 0, 0, none};
    const Index i = pl.i[q], j = pl.j[q];
    const double dx = p.x[j] - p.x[i] + pl.image_x[q] * lx;
    const double dy = p.y[j] - p.y[i] + pl.image_y[q] * ly;
    const double r2 = dx * dx + dy * dy, r0 = pl.r0[q];
    const bool touching = r2 < r0 * r0;
    double f = pl.friction[q];  // shear force on j along t, at the last positions
    if (!touching && f == 0) return w;
    const double r = std::sqrt(r2);
    const double tx = -dy / r, ty = dx / r;
    const double ri = p.radius[i], rj = p.radius[j];
    const double ai = r * ri / (ri + rj), aj = r * rj / (ri + rj);  // arms to the contact point
    if (advance) {
      const double u = (p.vx[j] - p.vx[i]) * tx + (p.vy[j] - p.vy[i]) * ty - (ai * p.omega[i] + aj * p.omega[j]);
      const double ds = dt_advance * u;
      if (!touching) {
        // The contact opened: its spring lets go, the particles' last work on it and its energy are heat.
        w.kind = heat_only;
        w.heat = shear_spring_energy(f, ks) - 0.5 * f * ds;
        pl.friction[q] = 0.0;
        return w;
      }
      const ShearUpdate up = shear_spring_update(f, ds, ks, mu * kn * (r0 - r));
      f = up.force;
      w.kind = heat_only | pushes;
      w.heat = up.heat;
      pl.friction[q] = f;
    } else if (!touching) {
      return w;
    } else {
      w.kind = pushes;
    }
    const double fn = kn * (r0 - r);  // pushes j along e, i against it
    const double ex = dx / r, ey = dy / r;
    w.fx = fn * ex + f * tx;
    w.fy = fn * ey + f * ty;
    w.ti = ai * f;
    w.tj = aj * f;
    w.energy = 0.5 * kn * (r0 - r) * (r0 - r) + shear_spring_energy(f, ks);
    return w;
  };
  auto add = [&](std::size_t t, const Part& w) {
    const std::size_t q = only ? only[t] : t;
    const Index i = pl.i[q], j = pl.j[q];
    if ((w.kind & heat_only) && i >= lo && i < hi) heat_blocks[static_cast<std::size_t>(i) / sum_block] += w.heat;
    if (!(w.kind & pushes)) return;
    p.fx[j] += w.fx; p.fy[j] += w.fy;
    p.fx[i] -= w.fx; p.fy[i] -= w.fy;
    p.torque[i] -= w.ti;
    p.torque[j] -= w.tj;
    book_energy(out.book, i, j, w.energy);
  };
  make_then_add(only ? share->pairs->size() : pl.size(), make, add);
}

void dem_wall_forces(Model& m, std::vector<WallCandidates>& lists, double time, double dt_advance,
                     DemPass& out, const DemShare* share) {
  ParticleStore& p = m.particles;
  const DemParams& prm = m.dem.params;
  const bool advance = dt_advance > 0;
  const Index lo = share ? share->lo : 0, hi = share ? share->hi : static_cast<Index>(p.size());
  double* heat_blocks = out.heat_blocks.data();
  double* slot = share ? share->candidate_forces : nullptr;  // (advanced past every candidate)
  for (std::size_t w = 0; w < m.walls.size(); ++w) {
    const Wall& wall = m.walls[w];
    WallCandidates& c = lists[w];
    const double nx = wall.normal[0], ny = wall.normal[1];
    const auto t = wall.tangent();
    const auto vw = wall.full_velocity();
    const double ks = wall.k * prm.ks / prm.kn;  // the wall's shear spring in the contacts' ratio
    double sx = 0, sy = 0;
    for (std::size_t q = 0; q < c.particle.size(); ++q) {
      const Index i = c.particle[q];
      double* own_slot = slot ? slot + 2 * q : nullptr;
      if (i < lo || i >= hi) continue;
      double& heat = heat_blocks[static_cast<std::size_t>(i) / sum_block];
      const double d = wall.distance(p.x[i], p.y[i], time), r = p.radius[i];
      const bool touching = d < r;
      double f = c.friction[q];  // shear force on the particle along the wall's tangent
      if (!touching && f == 0) continue;
      if (advance) {
        // The contact point is d behind the centre along the normal.
        const double u = (p.vx[i] - vw[0]) * t[0] + (p.vy[i] - vw[1]) * t[1] - d * p.omega[i];
        const double ds = dt_advance * u;
        if (!touching) {
          heat += shear_spring_energy(f, ks) - 0.5 * f * ds;
          c.friction[q] = 0.0;
          continue;
        }
        const ShearUpdate up = shear_spring_update(f, ds, ks, wall.mu_d * wall.k * (r - d));
        f = up.force;
        heat += up.heat;
        c.friction[q] = f;
      } else if (!touching) {
        continue;
      }
      const double push = wall.k * (r - d);
      const double fx = push * nx + f * t[0], fy = push * ny + f * t[1];
      p.fx[i] += fx; p.fy[i] += fy;
      p.torque[i] -= d * f;
      sx += fx; sy += fy;
      if (own_slot) { own_slot[0] = fx; own_slot[1] = fy; }
      book_energy(out.book, i, 0, 0.5 * wall.k * (r - d) * (r - d) + shear_spring_energy(f, ks));
    }
    if (slot) slot += 2 * c.particle.size();
    else c.force = {sx, sy};
  }
}

void dem_prepare_rotation(ParticleStore& p) {
  const std::size_t n = p.size();
  p.omega.resize(n, 0.0);
  p.theta.resize(n, 0.0);
  p.torque.resize(n, 0.0);
  p.inertia.resize(n);
  for (std::size_t k = 0; k < n; ++k) p.inertia[k] = 0.5 * p.mass[k] * p.radius[k] * p.radius[k];
}

void dem_kick_rotation(ParticleStore& p, double h, std::size_t from, std::size_t to) {
  to = std::min(to, p.size());
  for_blocks(to - std::min(from, to), [&](std::size_t k0, std::size_t k1, std::size_t) {
    for (std::size_t k = from + k0; k < from + k1; ++k)
      p.omega[k] = p.motion_group[k] == free_motion ? p.omega[k] + h * p.torque[k] / p.inertia[k] : 0.0;
  });
}

void dem_drift_rotation(ParticleStore& p, double dt, std::size_t from, std::size_t to) {
  to = std::min(to, p.size());
  for_blocks(to - std::min(from, to), [&](std::size_t k0, std::size_t k1, std::size_t) {
    for (std::size_t k = from + k0; k < from + k1; ++k) p.theta[k] += dt * p.omega[k];
  });
}

double rotational_kinetic_sum(const ParticleStore& p, std::size_t k0, std::size_t k1) {
  double e = 0;
  for (std::size_t k = k0; k < std::min(k1, p.omega.size()); ++k) e += p.inertia[k] * p.omega[k] * p.omega[k];
  return e;
}

double rotational_force_term(const ParticleStore& p, std::size_t k0, std::size_t k1) {
  double s = 0;
  for (std::size_t k = k0; k < std::min(k1, p.torque.size()); ++k)
    if (p.motion_group[k] == free_motion) s += p.torque[k] * p.torque[k] / p.inertia[k];
  return s;
}

std::array<double, 3> dem_virial_sum(const Model& m, const PairList& pl) {
  const ParticleStore& p = m.particles;
  double sxx = 0, syy = 0, sxy = 0;
  auto add = [&](double fx, double fy, double dx, double dy) {  // F_i (x) d, symmetrised
    sxx += fx * dx; syy += fy * dy; sxy += 0.5 * (fx * dy + fy * dx);
  };
  for (std::size_t q = 0; q < m.bonds.size(); ++q) {
    const BondState st = bond_state(m, q);
    add(st.fshear * st.tx, st.fshear * st.ty, st.dx, st.dy);
  }
  const double lx = m.box.length[0], ly = m.box.length[1];
  for (std::size_t q = 0; q < pl.size(); ++q) {
    if (pl.friction[q] == 0) continue;
    const double dx = p.x[pl.j[q]] - p.x[pl.i[q]] + pl.image_x[q] * lx;
    const double dy = p.y[pl.j[q]] - p.y[pl.i[q]] + pl.image_y[q] * ly;
    const double r = std::sqrt(dx * dx + dy * dy), f = pl.friction[q];
    add(f * dy / r, -f * dx / r, dx, dy);  // F_i = -f t, t = (-dy, dx) / r
  }
  return {sxx, syy, sxy};
}

double dem_omega2_bound(const Model& m, const PairList& pl) {
  const ParticleStore& p = m.particles;
  const DemParams& prm = m.dem.params;
  const std::size_t n = p.size();
  std::vector<double> axx(n, 0), ayy(n, 0), axy(n, 0), rot(n, 0), coupling(n, 0);
  const double lx = m.box.length[0], ly = m.box.length[1];
  auto add = [&](Index i, Index j, double kn, double ks, double kb, double dx, double dy) {
    const double r2 = dx * dx + dy * dy, r = std::sqrt(r2);
    const double ri = p.radius[i], rj = p.radius[j];
    const double ai = r * ri / (ri + rj), aj = r * rj / (ri + rj);
    for (Index k : {i, j}) {
      axx[k] += (kn * dx * dx + ks * dy * dy) / r2;
      ayy[k] += (kn * dy * dy + ks * dx * dx) / r2;
      axy[k] += (kn - ks) * dx * dy / r2;
    }
    rot[i] += ks * ai * (ai + aj) + 2.0 * kb;
    rot[j] += ks * aj * (ai + aj) + 2.0 * kb;
    coupling[i] += 2.0 * ks * ai;
    coupling[j] += 2.0 * ks * aj;
  };
  const BondList& b = m.bonds;
  for (std::size_t q = 0; q < b.size(); ++q) {
    const double kb = q < m.dem.bonds.size() ? bond_bending_stiffness(b.k(q), prm.bending, m.dem.bonds.width[q]) : 0.0;
    add(b.i[q], b.j[q], b.k(q), prm.ks, kb, p.x[b.j[q]] - p.x[b.i[q]] + b.image_x[q] * lx,
        p.y[b.j[q]] - p.y[b.i[q]] + b.image_y[q] * ly);
  }
  for (std::size_t q = 0; q < pl.size(); ++q) {
    const double dx = p.x[pl.j[q]] - p.x[pl.i[q]] + pl.image_x[q] * lx;
    const double dy = p.y[pl.j[q]] - p.y[pl.i[q]] + pl.image_y[q] * ly;
    if (dx * dx + dy * dy < pl.r0[q] * pl.r0[q]) add(pl.i[q], pl.j[q], prm.kn, prm.ks, 0.0, dx, dy);
  }
  double w2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (p.motion_group[k] != free_motion) continue;
    const double tr = axx[k] + ayy[k], det = axx[k] * ayy[k] - axy[k] * axy[k];
    const double lmax = 0.5 * tr + std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
    const double im = 1.0 / p.mass[k], ii = 1.0 / p.inertia[k];
    w2 = std::max(w2, 2.0 * lmax * im + coupling[k] * std::sqrt(im * ii));
    w2 = std::max(w2, rot[k] * ii + coupling[k] * std::sqrt(im * ii));
  }
  return w2;
}

double dem_bond_energy(const Model& m, std::size_t q) {
  const BondState st = bond_state(m, q);
  return 0.5 * m.bonds.k(q) * (st.r - m.bonds.r0[q]) * (st.r - m.bonds.r0[q]) + st.energy;
}

}  // namespace lsm
