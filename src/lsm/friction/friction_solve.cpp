#include "lsm/friction/friction_solve.hpp"

#include <Eigen/Sparse>
#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

namespace lsm {

void FrictionContacts::clear() {
  for (auto* v : {&tx, &ty, &normal, &mu_s, &mu_d, &other_u, &u_start, &force, &heat, &u_end}) v->clear();
  i.clear(); j.clear(); prior.clear(); next_prior.clear(); state.clear();
}

void FrictionContacts::add(Index pi, Index pj, double t_x, double t_y, double n, double ms,
                           double md, double ou, std::int8_t pr, double us, double warm) {
  i.push_back(pi); j.push_back(pj); tx.push_back(t_x); ty.push_back(t_y); normal.push_back(n);
  mu_s.push_back(ms); mu_d.push_back(md); other_u.push_back(ou); prior.push_back(pr);
  u_start.push_back(us); force.push_back(warm);
}

namespace {

constexpr double at_bound = 1.0 - 1e-12;  // relative closeness that counts as reaching a bound

struct Solver {
  FrictionContacts& c;
  double* vx;
  double* vy;
  const double* mob;
  std::vector<double> w;      // W_cc, the contact's own mobility
  std::vector<double> hold;   // bound of the holding force: mu_s N, or mu_d N once it gave way

  double rel_u(std::size_t k) const {
    const Index a = c.i[k], b = c.j[k];
    double u = vx[b] * c.tx[k] + vy[b] * c.ty[k] - c.other_u[k];
    if (a != no_particle) u -= vx[a] * c.tx[k] + vy[a] * c.ty[k];
    return u;
  }
  void apply(std::size_t k, double df) {
    const Index a = c.i[k], b = c.j[k];
    vx[b] += mob[b] * df * c.tx[k];
    vy[b] += mob[b] * df * c.ty[k];
    if (a != no_particle) {
      vx[a] -= mob[a] * df * c.tx[k];
      vy[a] -= mob[a] * df * c.ty[k];
    }
  }

  // Instant (fraction of the kick) at which a slipping contact stops under dynamic friction, given
  // u_excl, its end velocity without its own force; 1 if it keeps slipping through the kick.
  double stop_fraction(std::size_t k, double u_excl) const {
    const int s = c.prior[k];
    const double dyn = c.mu_d[k] * c.normal[k];
    const double line_end = u_excl - w[k] * dyn * s;
    if (s * line_end >= 0) return 1.0;
    const double us = c.u_start[k];
    return s * us > 0 ? us / (us - line_end) : 0.0;
  }

  // The force box of contact k given the others: [f0 - span, f0 + span].
  void box(std::size_t k, double u_excl, double& f0, double& span, double& theta) const {
    const int s = c.prior[k];
    if (s == 0) { theta = 0; f0 = 0; span = hold[k]; return; }
    theta = stop_fraction(k, u_excl);
    const double dyn = c.mu_d[k] * c.normal[k];
    f0 = -theta * dyn * s;             // dynamic friction until the stop instant
    span = (1.0 - theta) * hold[k];    // holding (or reversed slip) after it
  }

  double local_force(std::size_t k, double u_excl) const {
    double f0, span, theta;
    box(k, u_excl, f0, span, theta);
    return std::clamp(-u_excl / w[k], f0 - span, f0 + span);
  }

  // Gauss-Seidel sweeps in contact order until no velocity changes by more than the tolerance.
  bool sweeps(int count, const FrictionParams& p, FrictionStats& st) {
    for (int it = 0; it < count; ++it) {
      double change = 0;
      for (std::size_t k = 0; k < c.size(); ++k) {
        if (w[k] <= 0) continue;
        const double u_excl = rel_u(k) - w[k] * c.force[k];
        const double f = local_force(k, u_excl);
        const double df = f - c.force[k];
        if (df != 0) {
          apply(k, df);
          c.force[k] = f;
          change = std::max(change, std::abs(df) * w[k]);
        }
      }
      ++st.sweeps;
      st.residual = change;
      if (change <= p.tolerance) return true;
    }
    return false;
  }

  // Exact solve of the contacts held inside their box (u_end = 0), the others' forces fixed;
  // kept only if every contact is still a fixed point of its local rule afterwards.
  bool polish(const FrictionParams& p) {
    std::vector<std::size_t> held;
    for (std::size_t k = 0; k < c.size(); ++k) {
      if (w[k] <= 0) continue;
      double f0, span, theta;
      box(k, rel_u(k) - w[k] * c.force[k], f0, span, theta);
      if (span > 0 && std::abs(c.force[k] - f0) < at_bound * span) {
        held.push_back(k);
      }
    }
    if (held.empty() || held.size() > p.polish_max) return false;
    // W_cd = sum over shared particles of sign_c sign_d mobility (t_c . t_d).
    std::unordered_map<Index, std::vector<std::pair<int, double>>> members;  // rows and signs
    for (std::size_t r = 0; r < held.size(); ++r) {
      const std::size_t k = held[r];
      members[c.j[k]].push_back({static_cast<int>(r), 1.0});
      if (c.i[k] != no_particle) members[c.i[k]].push_back({static_cast<int>(r), -1.0});
    }
    std::vector<Eigen::Triplet<double>> trip;
    for (const auto& [q, list] : members) {
      if (mob[q] <= 0) continue;
      for (const auto& [ra, sa] : list)
        for (const auto& [rb, sb] : list) {
          const std::size_t ka = held[ra], kb = held[rb];
          trip.emplace_back(ra, rb, sa * sb * mob[q] * (c.tx[ka] * c.tx[kb] + c.ty[ka] * c.ty[kb]));
        }
    }
    const int n = static_cast<int>(held.size());
    // A tiny Tikhonov shift keeps round-off in W's null space (redundant contacts) from growing.
    double diag = 0;
    for (std::size_t k : held) diag = std::max(diag, w[k]);
    for (int r = 0; r < n; ++r) trip.emplace_back(r, r, 1e-10 * diag);
    Eigen::SparseMatrix<double> W(n, n);
    W.setFromTriplets(trip.begin(), trip.end());
    Eigen::VectorXd rhs(n);
    for (int r = 0; r < n; ++r) rhs[r] = -rel_u(held[r]);
    // Conjugate gradients: W is only semi-definite where contacts outnumber the degrees of
    // freedom (every dense packing), where a factorisation breaks down; the system of a right
    // held set is consistent and CG converges on it. A wrong held set is caught below.
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg(W);
    cg.setTolerance(1e-14);
    cg.setMaxIterations(2 * n + 20);
    const Eigen::VectorXd df = cg.solve(rhs);
    if (!df.allFinite()) return false;
    // Go only as far as the first held force that reaches its box edge (a primal active-set
    // step: the QP's objective falls along the way); the sweeps take it from there.
    double alpha = 1.0;
    for (int r = 0; r < n; ++r) {
      const std::size_t k = held[r];
      double f0, span, theta;
      box(k, rel_u(k) - w[k] * c.force[k], f0, span, theta);
      const double f = c.force[k], target = f + df[r];
      if (target > f0 + span) alpha = std::min(alpha, (f0 + span - f) / df[r]);
      if (target < f0 - span) alpha = std::min(alpha, (f0 - span - f) / df[r]);
    }
    alpha = std::max(alpha, 0.0);
    if (alpha < 1.0) {
      for (int r = 0; r < n; ++r) { apply(held[r], alpha * df[r]); c.force[held[r]] += alpha * df[r]; }
      return false;
    }
    const std::vector<double> saved(c.force);
    // Velocities are restored, not un-applied: v + df - df would keep only the leading bits of v.
    std::vector<std::pair<Index, std::array<double, 2>>> saved_v;
    for (const auto& m : members) saved_v.push_back({m.first, {vx[m.first], vy[m.first]}});
    for (int r = 0; r < n; ++r) { apply(held[r], df[r]); c.force[held[r]] += df[r]; }
    double worst = 0;
    for (std::size_t k = 0; k < c.size(); ++k) {
      if (w[k] <= 0) continue;
      const double u_excl = rel_u(k) - w[k] * c.force[k];
      worst = std::max(worst, std::abs(local_force(k, u_excl) - c.force[k]) * w[k]);
    }
    if (worst > p.tolerance) {  // a box that moved with the others (a stop instant): undo
      for (const auto& [q, v] : saved_v) { vx[q] = v[0]; vy[q] = v[1]; }
      c.force = saved;
      return false;
    }
    return true;
  }

  // Holding contacts pushed to mu_s N give way: from now on they slip with mu_d N (start, bounce).
  bool release_at_static_limit() {
    bool changed = false;
    for (std::size_t k = 0; k < c.size(); ++k) {
      if (w[k] <= 0 || c.mu_s[k] <= c.mu_d[k]) continue;
      const double stat = c.mu_s[k] * c.normal[k];
      if (hold[k] != stat || stat <= 0) continue;
      // Judged on the holding force it would need, not on its clamped force: near theta = 1 the
      // box is narrow and its edge moves by round-off between sweeps.
      double f0, span, theta;
      const double u_excl = rel_u(k) - w[k] * c.force[k];
      box(k, u_excl, f0, span, theta);
      if (span > 0 && std::abs(-u_excl / w[k] - f0) >= at_bound * span) {
        hold[k] = c.mu_d[k] * c.normal[k];
        changed = true;
      }
    }
    return changed;
  }

  void classify(double h, FrictionStats& st) {
    for (std::size_t k = 0; k < c.size(); ++k) {
      const double u = rel_u(k), f = c.force[k], dyn = c.mu_d[k] * c.normal[k];
      const int s = c.prior[k];
      c.u_end[k] = u;
      ContactState state;
      double heat = 0;
      std::int8_t next;
      if (w[k] <= 0) {  // both sides imposed: friction cannot change the motion, it only heats
        const double fd = u > 0 ? -dyn : (u < 0 ? dyn : 0.0);
        c.force[k] = fd;
        state = u == 0 ? ContactState::stick : ContactState::slip;
        heat = h * dyn * std::abs(u);
        next = static_cast<std::int8_t>(u > 0 ? 1 : (u < 0 ? -1 : 0));
      } else if (s == 0) {
        if (std::abs(f) < at_bound * hold[k] || hold[k] == 0) {
          state = ContactState::stick;  // held: no slip, no heat (a rotating contact frame is not slip)
          next = 0;
        } else {
          state = ContactState::start;
          heat = std::max(0.0, -0.5 * h * f * u);
          next = static_cast<std::int8_t>(f > 0 ? -1 : 1);
        }
      } else {
        const double u_excl = u - w[k] * f;
        const double theta = stop_fraction(k, u_excl);
        const double us = std::max(0.0, s * c.u_start[k]);
        if (theta >= at_bound) {  // stops at the very end (or not at all): a slip, not noise
          state = ContactState::slip;
          heat = 0.5 * h * dyn * (us + std::max(0.0, s * u));
          next = static_cast<std::int8_t>(s);
        } else {
          const double f0 = -theta * dyn * s, span = (1.0 - theta) * hold[k];
          heat = 0.5 * theta * h * dyn * us;  // dynamic part of the split kick
          if (std::abs(-u_excl / w[k] - f0) < at_bound * span) {
            state = ContactState::stop;  // held after the stop instant: no heat there
            next = 0;
          } else {
            state = ContactState::bounce;  // slips the other way after the stop instant
            heat += 0.5 * (1.0 - theta) * h * dyn * std::max(0.0, -s * u);
            next = static_cast<std::int8_t>(-s);
          }
        }
      }
      c.state[k] = state;
      c.heat[k] = heat;
      c.next_prior[k] = next;
      ++st.counts[static_cast<int>(state)];
    }
  }
};

}  // namespace

FrictionStats friction_solve(FrictionContacts& c, double* vx, double* vy, const double* mobility,
                             double h, const FrictionParams& params) {
  FrictionStats st;
  const std::size_t n = c.size();
  c.state.resize(n);
  c.next_prior.resize(n);
  c.heat.resize(n);
  c.u_end.resize(n);
  if (n == 0) return st;
  Solver s{c, vx, vy, mobility, std::vector<double>(n), std::vector<double>(n)};
  for (std::size_t k = 0; k < n; ++k) {
    s.w[k] = mobility[c.j[k]] + (c.i[k] != no_particle ? mobility[c.i[k]] : 0.0);
    s.hold[k] = c.mu_s[k] * c.normal[k];
    // Warm start: last kick's force, inside the widest box this kick can have.
    const double wmax = std::max(c.mu_s[k], c.mu_d[k]) * c.normal[k];
    c.force[k] = s.w[k] > 0 ? std::clamp(c.force[k], -wmax, wmax) : 0.0;
    if (c.force[k] != 0) s.apply(k, c.force[k]);
  }
  for (;;) {
    ++st.passes;
    // Sweeps find which contacts hold quickly but converge slowly on a large held cluster;
    // between batches an exact solve of the held set is tried, and kept once it is right.
    constexpr int batch = 50;
    bool ok = false;
    for (int done = 0; done < params.max_sweeps && !ok;) {
      const int count = std::min(batch, params.max_sweeps - done);
      ok = s.sweeps(count, params, st);
      done += count;
      if (!ok && params.polish_max > 0) ok = s.polish(params);
    }
    if (!ok) st.converged = false;
    if (!s.release_at_static_limit()) break;
    if (st.passes > 64) { st.converged = false; break; }
  }
  s.classify(h, st);
  return st;
}

}  // namespace lsm
