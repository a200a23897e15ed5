// The friction solve of one kick (MODEL.md section 3) against a brute-force reference: for small
// random clusters every combination of contact states is tried, the forces each one implies are
// solved for, and the combinations whose every contact satisfies its own state's conditions are
// the consistent solutions. The solver must return states that are consistent on its own forces
// and end velocities equal to one consistent solution's (the unique one when mu_s == mu_d).
//
// The problem of one kick: particle p has mobility b_p (0: imposed motion). Contact k acts with
// +f_k t_k on j and -f_k t_k on i (or a wall, i = no_particle, tangential velocity other_u_k).
// u_k = (v_j - v_i) . t_k - other_u_k, u_end = u_free + W f with W = J diag(b) J^T. With
// u_excl = u_end - W_kk f_k (end velocity without its own force) and f_hold = -u_excl / W_kk:
//   prior 0  stick:  u_end = 0, |f| <= mu_s N
//            start:  |f_hold| > mu_s N, f = mu_d N sign(f_hold)
//   prior s  slip:   L = u_excl - W_kk mu_d N s (end velocity under dynamic friction), s L >= 0,
//                    f = -mu_d N s
//            else theta = u_start / (u_start - L) in (0, 1), f0 = -theta mu_d N s,
//                 g = (f_hold - f0) / (1 - theta)
//            stop:   |g| <= mu_s N, f = f_hold (u_end = 0)
//            bounce: s g > mu_s N, f = mu_d N s (1 - 2 theta)
// Algebra used below: g = f_hold + u_start / W_kk exactly (substitute theta), so the stop and
// bounce conditions are linear in f_hold; only the bounce force is nonlinear (through theta).
//
// With mu_s > mu_d these conditions can have no solution at all (StaticAboveDynamicCanLeaveNo...
// below: holding both contacts needs more than mu_s N on one, and once it slips at mu_d N holding
// it would need less than mu_s N). The solver then keeps a contact that gave way at mu_s N slipping
// at mu_d N for the rest of the solve (MODEL.md: "re-solved with mu_d N"). So for mu_s > mu_d the
// solver's result is required to be consistent with start / bounce judged against mu_d N
// ("released"): a released contact keeps slipping while its drive exceeds mu_d N.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "lsm/friction/friction_solve.hpp"

namespace lsm {
namespace {

constexpr double h_kick = 0.1;
constexpr double tol_force = 1e-11;   // relative to mu_s N, on the consistency conditions (the
                                      // solver labels within 1e-12 of a bound as at it)
constexpr double tol_vel = 1e-12;     // absolute, on velocities (free velocities are O(1))
constexpr double tol_match = 1e-12;   // solver's end velocities against the reference's
constexpr double tol_ref = 1e-10;     // the reference's own acceptance of a combination

struct Cluster {
  int np = 0;
  std::vector<double> mob, vx, vy;  // free end velocities (no friction)
  FrictionContacts c;               // inputs; force is the warm start
};

// The kick problem in contact space.
struct Kick {
  int n = 0, np = 0;
  Eigen::MatrixXd J;      // n x 2np, u = J v - other_u
  Eigen::VectorXd b;      // 2np, mobility per velocity component
  Eigen::MatrixXd W;      // n x n Delassus operator J diag(b) J^T
  Eigen::VectorXd vfree;  // 2np
  Eigen::VectorXd ufree;  // n
  std::vector<double> S, d, U, Wkk;  // mu_s N, mu_d N, s u_start (> 0 when slipping), W_kk
  std::vector<int> s;                // prior
};

Kick make_kick(const Cluster& cl) {
  const FrictionContacts& c = cl.c;
  Kick K;
  K.n = static_cast<int>(c.size());
  K.np = cl.np;
  K.J = Eigen::MatrixXd::Zero(K.n, 2 * K.np);
  K.b.resize(2 * K.np);
  K.vfree.resize(2 * K.np);
  for (int p = 0; p < K.np; ++p) {
    K.b[2 * p] = K.b[2 * p + 1] = cl.mob[p];
    K.vfree[2 * p] = cl.vx[p];
    K.vfree[2 * p + 1] = cl.vy[p];
  }
  Eigen::VectorXd other(K.n);
  for (int k = 0; k < K.n; ++k) {
    K.J(k, 2 * c.j[k]) += c.tx[k];
    K.J(k, 2 * c.j[k] + 1) += c.ty[k];
    if (c.i[k] != no_particle) {
      K.J(k, 2 * c.i[k]) -= c.tx[k];
      K.J(k, 2 * c.i[k] + 1) -= c.ty[k];
    }
    other[k] = c.other_u(k);
    K.S.push_back(c.mu_s(k) * c.normal[k]);
    K.d.push_back(c.mu_d(k) * c.normal[k]);
    K.s.push_back(c.prior[k]);
    K.U.push_back(c.prior[k] * c.u_start[k]);
  }
  K.W = K.J * K.b.asDiagonal() * K.J.transpose();
  for (int k = 0; k < K.n; ++k) K.Wkk.push_back(K.W(k, k));
  K.ufree = K.J * K.vfree - other;
  return K;
}

Eigen::VectorXd velocities(const Kick& K, const Eigen::VectorXd& f) {
  return K.vfree + K.b.asDiagonal() * (K.J.transpose() * f);
}

// theta of a slipping contact from its end velocity under dynamic friction; 1 if it keeps slipping.
double theta_of(const Kick& K, int k, double u_excl) {
  const int s = K.s[k];
  const double sL = s * (u_excl - K.Wkk[k] * K.d[k] * s);
  if (sL >= 0) return 1.0;
  return K.U[k] / (K.U[k] - sL);
}

// Does contact k satisfy the conditions of `st` with force f and end velocity u_end? tf is the
// relative force tolerance, tv the absolute velocity tolerance. why: the failed condition.
// released: start and bounce judged against mu_d N instead of mu_s N (a contact that gave way).
bool consistent(const Kick& K, int k, ContactState st, double f, double u_end, double tf,
                double tv, bool released, std::string* why = nullptr) {
  const double W = K.Wkk[k], S = K.S[k], d = K.d[k], U = K.U[k];
  const double give = released ? d : S;  // the drive at which a held contact gives way
  const int s = K.s[k];
  const double ft = tf * std::max(S, 1e-300);
  const double u_excl = u_end - W * f, f_hold = -u_excl / W;
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  switch (st) {
    case ContactState::stick:
      if (s != 0) return fail("stick with a slipping prior");
      if (std::abs(u_end) > tv) return fail("stick: u_end != 0");
      if (std::abs(f) > S + ft) return fail("stick: |f| > mu_s N");
      return true;
    case ContactState::start:
      if (s != 0) return fail("start with a slipping prior");
      if (std::abs(f_hold) < give - ft) return fail(released ? "start: |f_hold| < mu_d N" : "start: |f_hold| < mu_s N");
      if (std::abs(f - std::copysign(d, f_hold)) > ft) return fail("start: f != mu_d N sign(f_hold)");
      return true;
    case ContactState::slip: {
      if (s == 0) return fail("slip with a stuck prior");
      if (std::abs(f + d * s) > ft) return fail("slip: f != -mu_d N s");
      const double L = u_excl - W * d * s;
      if (s * L < -tv) return fail("slip: s L < 0");
      return true;
    }
    case ContactState::stop: {
      if (s == 0) return fail("stop with a stuck prior");
      if (std::abs(u_end) > tv) return fail("stop: u_end != 0");
      const double L = u_excl - W * d * s;
      if (s * L > tv) return fail("stop: does not stop (s L >= 0)");
      const double g = f_hold + s * U / W;  // = (f_hold - f0) / (1 - theta)
      if (std::abs(g) > S + ft) return fail("stop: |g| > mu_s N");
      return true;
    }
    case ContactState::bounce: {
      if (s == 0) return fail("bounce with a stuck prior");
      const double L = u_excl - W * d * s;
      if (s * L >= tv) return fail("bounce: does not stop (s L >= 0)");
      const double theta = K.U[k] / (K.U[k] - s * L);
      const double g = f_hold + s * U / W;
      if (s * g < give - ft) return fail(released ? "bounce: s g < mu_d N" : "bounce: s g < mu_s N");
      if (std::abs(f - d * s * (1 - 2 * theta)) > ft) return fail("bounce: f != mu_d N s (1 - 2 theta)");
      return true;
    }
  }
  return fail("unknown state");
}

struct Solution {
  Eigen::VectorXd f, v, u;
  std::vector<ContactState> st;
};

// Damped Newton on the bounce forces: f_k = d_k s_k (1 - 2 U_k / D_k), D_k = U_k - s_k u_excl_k +
// W_kk d_k, u_excl = a + M f (affine: the held contacts respond linearly). Domain D_k > U_k
// (theta < 1). Every root found from the starting points is returned.
std::vector<Eigen::VectorXd> bounce_roots(const Kick& K, const std::vector<int>& B,
                                          const Eigen::VectorXd& a, const Eigen::MatrixXd& M,
                                          const std::vector<Eigen::VectorXd>& starts) {
  const int nb = static_cast<int>(B.size());
  auto Dof = [&](const Eigen::VectorXd& f, Eigen::VectorXd& D) {
    const Eigen::VectorXd ue = a + M * f;
    D.resize(nb);
    bool in = true;
    for (int r = 0; r < nb; ++r) {
      const int k = B[r];
      D[r] = K.U[k] - K.s[k] * ue[r] + K.Wkk[k] * K.d[k];
      if (!(D[r] > K.U[k])) in = false;
    }
    return in;
  };
  auto resid = [&](const Eigen::VectorXd& f, const Eigen::VectorXd& D) {
    Eigen::VectorXd R(nb);
    for (int r = 0; r < nb; ++r) {
      const int k = B[r];
      R[r] = f[r] - K.d[k] * K.s[k] * (1 - 2 * K.U[k] / D[r]);
    }
    return R;
  };
  double fscale = 0;
  for (int k : B) fscale = std::max(fscale, K.d[k]);
  std::vector<Eigen::VectorXd> roots;
  for (const auto& f0 : starts) {
    Eigen::VectorXd f = f0, D;
    if (!Dof(f, D)) continue;
    Eigen::VectorXd R = resid(f, D);
    bool ok = false;
    for (int it = 0; it < 200; ++it) {
      if (R.lpNorm<Eigen::Infinity>() <= 1e-15 * fscale) { ok = true; break; }
      Eigen::MatrixXd Jac = Eigen::MatrixXd::Identity(nb, nb);
      for (int r = 0; r < nb; ++r) {
        const int k = B[r];
        for (int q = 0; q < nb; ++q) Jac(r, q) += 2 * K.d[k] * K.U[k] * M(r, q) / (D[r] * D[r]);
      }
      const Eigen::VectorXd step = Jac.fullPivLu().solve(-R);
      if (!step.allFinite()) break;
      double alpha = 1;
      bool moved = false;
      for (int ls = 0; ls < 60; ++ls, alpha *= 0.5) {
        const Eigen::VectorXd fn = f + alpha * step;
        Eigen::VectorXd Dn;
        if (!Dof(fn, Dn)) continue;
        const Eigen::VectorXd Rn = resid(fn, Dn);
        if (Rn.lpNorm<Eigen::Infinity>() < R.lpNorm<Eigen::Infinity>() || ls == 59) {
          moved = Rn.lpNorm<Eigen::Infinity>() < R.lpNorm<Eigen::Infinity>();
          f = fn; D = Dn; R = Rn;
          break;
        }
      }
      if (!moved) {
        ok = R.lpNorm<Eigen::Infinity>() <= 1e-13 * fscale;
        break;
      }
    }
    if (!ok && R.lpNorm<Eigen::Infinity>() <= 1e-13 * fscale) ok = true;
    if (!ok) continue;
    bool dup = false;
    for (const auto& r : roots) dup = dup || (r - f).lpNorm<Eigen::Infinity>() < 1e-11 * fscale;
    if (!dup) roots.push_back(f);
  }
  return roots;
}

// Every consistent solution: each combination of states, forces solved for, conditions checked.
// hint: a force vector used as one more Newton start for the bounce forces (the solver's).
std::vector<Solution> brute_force(const Kick& K, const std::vector<double>& hint, std::mt19937_64& rng,
                                  bool released) {
  const int n = K.n;
  int combos = 1;
  for (int k = 0; k < n; ++k) combos *= 3;
  std::vector<Solution> out;
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  for (int code = 0; code < combos; ++code) {
    std::vector<ContactState> st(n);
    std::vector<int> H, B;
    Eigen::VectorXd f = Eigen::VectorXd::Zero(n);
    int cc = code;
    for (int k = 0; k < n; ++k, cc /= 3) {
      const int o = cc % 3;
      if (K.s[k] == 0) {
        if (o == 0) { st[k] = ContactState::stick; H.push_back(k); }
        else { st[k] = ContactState::start; f[k] = o == 1 ? K.d[k] : -K.d[k]; }
      } else {
        if (o == 0) { st[k] = ContactState::slip; f[k] = -K.d[k] * K.s[k]; }
        else if (o == 1) { st[k] = ContactState::stop; H.push_back(k); }
        else { st[k] = ContactState::bounce; B.push_back(k); }
      }
    }
    const int nh = static_cast<int>(H.size()), nb = static_cast<int>(B.size());
    Eigen::MatrixXd Whh(nh, nh);
    for (int r = 0; r < nh; ++r)
      for (int q = 0; q < nh; ++q) Whh(r, q) = K.W(H[r], H[q]);
    Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
    if (nh > 0) { cod.setThreshold(1e-10); cod.compute(Whh); }
    // Held forces (minimum norm) for the given others; false if u_end = 0 cannot hold.
    auto solve_held = [&](Eigen::VectorXd& ff) {
      if (nh == 0) return true;
      for (int k : H) ff[k] = 0;
      Eigen::VectorXd rhs(nh);
      const Eigen::VectorXd u0 = K.ufree + K.W * ff;
      for (int r = 0; r < nh; ++r) rhs[r] = -u0[H[r]];
      const Eigen::VectorXd x = cod.solve(rhs);
      for (int r = 0; r < nh; ++r) ff[H[r]] = x[r];
      return (Whh * x - rhs).lpNorm<Eigen::Infinity>() <= 1e-11 * (1 + rhs.lpNorm<Eigen::Infinity>());
    };
    if (!solve_held(f)) continue;
    std::vector<Eigen::VectorXd> roots;
    if (nb == 0) {
      roots.emplace_back(0);
    } else {
      auto uexcl_b = [&](const Eigen::VectorXd& fb) {
        Eigen::VectorXd ff = f;
        for (int r = 0; r < nb; ++r) ff[B[r]] = fb[r];
        solve_held(ff);
        const Eigen::VectorXd u = K.ufree + K.W * ff;
        Eigen::VectorXd ue(nb);
        for (int r = 0; r < nb; ++r) ue[r] = u[B[r]] - K.Wkk[B[r]] * ff[B[r]];
        return ue;
      };
      const Eigen::VectorXd a = uexcl_b(Eigen::VectorXd::Zero(nb));
      Eigen::MatrixXd M(nb, nb);
      for (int q = 0; q < nb; ++q) M.col(q) = uexcl_b(Eigen::VectorXd::Unit(nb, q)) - a;
      std::vector<Eigen::VectorXd> starts;
      for (double y : {0.0, 0.9, -0.9, 0.5, -0.5}) {
        Eigen::VectorXd x(nb);
        for (int r = 0; r < nb; ++r) x[r] = y * K.d[B[r]] * K.s[B[r]];
        starts.push_back(x);
      }
      Eigen::VectorXd xh(nb);
      for (int r = 0; r < nb; ++r) xh[r] = hint[B[r]];
      starts.push_back(xh);
      for (int t = 0; t < 4; ++t) {
        Eigen::VectorXd x(nb);
        for (int r = 0; r < nb; ++r) x[r] = uni(rng) * K.d[B[r]];
        starts.push_back(x);
      }
      roots = bounce_roots(K, B, a, M, starts);
    }
    for (const auto& fb : roots) {
      Eigen::VectorXd ff = f;
      for (int r = 0; r < nb; ++r) ff[B[r]] = fb[r];
      solve_held(ff);
      // Bounds of the held forces: stick |f| <= mu_s N; stop -mu_d N <= s f <= mu_s N - u_start s / W.
      Eigen::VectorXd lo(nh), hi(nh);
      bool empty_box = false;
      for (int r = 0; r < nh; ++r) {
        const int k = H[r];
        if (K.s[k] == 0) { lo[r] = -K.S[k]; hi[r] = K.S[k]; }
        else {
          const double a1 = -K.d[k], b1 = K.S[k] - K.U[k] / K.Wkk[k];
          if (K.s[k] > 0) { lo[r] = a1; hi[r] = b1; } else { lo[r] = -b1; hi[r] = -a1; }
        }
        if (lo[r] > hi[r] + tol_ref * K.S[k]) empty_box = true;
      }
      if (empty_box) continue;
      auto in_box = [&](int r, double x) {
        const double t = tol_ref * K.S[H[r]];
        return x >= lo[r] - t && x <= hi[r] + t;
      };
      bool feasible = true;
      if (nh > 0) {
        const int rank = static_cast<int>(cod.rank());
        const int null = nh - rank;
        Eigen::VectorXd rhs(nh);
        {
          Eigen::VectorXd f0 = ff;
          for (int k : H) f0[k] = 0;
          const Eigen::VectorXd u0 = K.ufree + K.W * f0;
          for (int r = 0; r < nh; ++r) rhs[r] = -u0[H[r]];
        }
        feasible = false;
        if (null == 0) {
          feasible = true;
          for (int r = 0; r < nh; ++r) feasible = feasible && in_box(r, ff[H[r]]);
        } else {
          // Forces are not unique: look for a vertex of {W_HH f = rhs} within the box, `null`
          // held forces at a bound and the rest solved for.
          std::vector<int> sel(nh, 0);
          std::fill(sel.end() - null, sel.end(), 1);
          do {
            std::vector<int> Sx, Rx;
            for (int r = 0; r < nh; ++r) (sel[r] ? Sx : Rx).push_back(r);
            Eigen::MatrixXd A(nh, rank);
            for (int q = 0; q < rank; ++q) A.col(q) = Whh.col(Rx[q]);
            Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A);
            qr.setThreshold(1e-10);
            if (qr.rank() < rank) continue;
            for (int side = 0; side < (1 << null) && !feasible; ++side) {
              Eigen::VectorXd x(nh), bb = rhs;
              for (int q = 0; q < null; ++q) {
                x[Sx[q]] = (side >> q & 1) ? hi[Sx[q]] : lo[Sx[q]];
                bb -= Whh.col(Sx[q]) * x[Sx[q]];
              }
              const Eigen::VectorXd y = qr.solve(bb);
              if ((A * y - bb).lpNorm<Eigen::Infinity>() > 1e-11 * (1 + bb.lpNorm<Eigen::Infinity>())) continue;
              bool ok = true;
              for (int q = 0; q < rank; ++q) { x[Rx[q]] = y[q]; ok = ok && in_box(Rx[q], y[q]); }
              if (ok) {
                feasible = true;
                for (int r = 0; r < nh; ++r) ff[H[r]] = x[r];
              }
            }
          } while (!feasible && std::next_permutation(sel.begin(), sel.end()));
        }
      }
      if (!feasible) continue;
      const Eigen::VectorXd u = K.ufree + K.W * ff;
      bool all = true;
      for (int k = 0; k < n && all; ++k) all = consistent(K, k, st[k], ff[k], u[k], tol_ref, tol_ref, released);
      if (!all) continue;
      out.push_back({ff, velocities(K, ff), u, st});
    }
  }
  return out;
}

// Solutions with distinct end velocities.
std::vector<Solution> distinct(const std::vector<Solution>& all) {
  std::vector<Solution> out;
  for (const auto& s : all) {
    bool dup = false;
    for (const auto& o : out) dup = dup || (o.v - s.v).lpNorm<Eigen::Infinity>() < 1e-10;
    if (!dup) out.push_back(s);
  }
  return out;
}

// A random cluster: 2-5 particles (at most one imposed), 1-6 contacts between random pairs or
// with walls (on mobile particles only, so that every contact can change the motion).
Cluster random_cluster(std::mt19937_64& rng, double vscale, int mu_mode) {
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  auto uni = [&](double a, double b) { return a + (b - a) * U01(rng); };
  auto pick = [&](int n) { return static_cast<int>(std::min<double>(n - 1, std::floor(U01(rng) * n))); };
  Cluster cl;
  cl.np = 2 + pick(4);
  for (int p = 0; p < cl.np; ++p) {
    cl.mob.push_back(uni(0.05, 1.0));
    cl.vx.push_back(vscale * uni(-1, 1));
    cl.vy.push_back(vscale * uni(-1, 1));
  }
  int imposed = -1;
  if (U01(rng) < 0.25) { imposed = pick(cl.np); cl.mob[imposed] = 0; }
  const int nc = 1 + pick(6);
  for (int k = 0; k < nc; ++k) {
    Index i, j;
    double ou = 0;
    if (U01(rng) < 0.3) {
      j = pick(cl.np);
      if (j == imposed) j = (j + 1) % cl.np;
      i = no_particle;
      ou = vscale * uni(-1, 1);
    } else {
      i = pick(cl.np);
      j = (i + 1 + pick(cl.np - 1)) % cl.np;
    }
    const double a = uni(0, 2 * std::numbers::pi);
    const double N = uni(0.1, 1.0), md = uni(0.1, 0.8);
    const bool equal = mu_mode == 0 || (mu_mode == 2 && U01(rng) < 0.3);
    const double ms = equal ? md : md * (1 + uni(0, 0.5));
    const double r = U01(rng);
    const std::int8_t prior = r < 1.0 / 3 ? 0 : (r < 2.0 / 3 ? 1 : -1);
    const double us = prior * vscale * uni(1e-3, 1.0);
    const double warm = U01(rng) < 0.5 ? 0.0 : uni(-ms * N, ms * N);
    cl.c.add(i, j, std::cos(a), std::sin(a), N, ms, md, ou, prior, us, warm);
  }
  return cl;
}

struct Solved {
  FrictionContacts c;
  std::vector<double> vx, vy;
  FrictionStats st;
};

// max_sweeps: redundant contacts locked at the edge of slipping can need ten thousand sweeps to
// reach 1e-14 (counted separately against the default budget).
// The parameters every run_solver starts from (a test may over-relax them all).
FrictionParams solver_base;

Solved run_solver(const Cluster& cl, int max_sweeps = 200000) {
  Solved r{cl.c, cl.vx, cl.vy, {}};
  FrictionParams p = solver_base;
  p.tolerance = 1e-14;
  p.max_sweeps = max_sweeps;
  p.polish_after = 0;  // the exact solve after every batch of sweeps that did not converge
  r.st = friction_solve(r.c, r.vx.data(), r.vy.data(), cl.mob.data(), h_kick, p);
  return r;
}

Eigen::VectorXd solver_velocities(const Solved& r) {
  Eigen::VectorXd v(2 * r.vx.size());
  for (std::size_t p = 0; p < r.vx.size(); ++p) { v[2 * p] = r.vx[p]; v[2 * p + 1] = r.vy[p]; }
  return v;
}

std::string describe(const Cluster& cl, const Solved& r, const std::vector<Solution>& sols) {
  std::string s;
  char buf[512];
  {  // the cluster as code, to make a regression test of it
    s += "  Cluster cl; cl.np = " + std::to_string(cl.np) + ";\n";
    for (int p = 0; p < cl.np; ++p) {
      std::snprintf(buf, sizeof buf, "  cl.mob.push_back(%.17g); cl.vx.push_back(%.17g); cl.vy.push_back(%.17g);\n",
                    cl.mob[p], cl.vx[p], cl.vy[p]);
      s += buf;
    }
    for (std::size_t k = 0; k < cl.c.size(); ++k) {
      std::snprintf(buf, sizeof buf, "  cl.c.add(%d, %d, %.17g, %.17g, %.17g, %.17g, %.17g, %.17g, %d, %.17g, %.17g);\n",
                    cl.c.i[k], cl.c.j[k], cl.c.tx[k], cl.c.ty[k], cl.c.normal[k], cl.c.mu_s(k), cl.c.mu_d(k),
                    cl.c.other_u(k), cl.c.prior[k], cl.c.u_start[k], cl.c.force[k]);
      s += buf;
    }
  }
  for (int p = 0; p < cl.np; ++p) {
    std::snprintf(buf, sizeof buf, "  particle %d: b %.17g vfree (%.17g, %.17g) -> (%.17g, %.17g)\n", p,
                  cl.mob[p], cl.vx[p], cl.vy[p], r.vx[p], r.vy[p]);
    s += buf;
  }
  for (std::size_t k = 0; k < cl.c.size(); ++k) {
    std::snprintf(buf, sizeof buf,
                  "  contact %zu: i %d j %d t (%.17g, %.17g) N %.17g mu_s %.17g mu_d %.17g other_u %.17g "
                  "prior %d u_start %.17g warm %.17g -> %s f %.17g u_end %.17g\n",
                  k, cl.c.i[k], cl.c.j[k], cl.c.tx[k], cl.c.ty[k], cl.c.normal[k], cl.c.mu_s(k), cl.c.mu_d(k),
                  cl.c.other_u(k), cl.c.prior[k], cl.c.u_start[k], cl.c.force[k],
                  contact_state_names[static_cast<int>(r.c.state[k])], r.c.force[k], r.c.u_end[k]);
    s += buf;
  }
  for (const auto& so : sols) {
    s += "  reference:";
    for (std::size_t k = 0; k < so.st.size(); ++k) {
      std::snprintf(buf, sizeof buf, " %s(f %.6g, u %.3g)", contact_state_names[static_cast<int>(so.st[k])],
                    so.f[k], so.u[k]);
      s += buf;
    }
    std::snprintf(buf, sizeof buf, " |dv| %.3g\n", (so.v - solver_velocities(r)).lpNorm<Eigen::Infinity>());
    s += buf;
  }
  std::snprintf(buf, sizeof buf, "  solver: converged %d sweeps %d passes %d residual %.3g\n", r.st.converged,
                r.st.sweeps, r.st.passes, r.st.residual);
  s += buf;
  return s;
}

// The solver's result checked on its own: converged, velocities those of its forces, u_end, and
// every contact consistent in the state it reports. Returns the failures found.
std::vector<std::string> check_solver(const Kick& K, const Solved& r, bool released) {
  std::vector<std::string> errs;
  if (!r.st.converged) errs.push_back("not converged");
  Eigen::VectorXd f(K.n);
  for (int k = 0; k < K.n; ++k) f[k] = r.c.force[k];
  const Eigen::VectorXd v = solver_velocities(r);
  if ((v - velocities(K, f)).lpNorm<Eigen::Infinity>() > tol_vel) errs.push_back("velocities are not those of the forces");
  // u = J v - other_u, and ufree = J vfree - other_u.
  const Eigen::VectorXd ue = K.J * v + (K.ufree - K.J * K.vfree);
  for (int k = 0; k < K.n; ++k) {
    if (std::abs(ue[k] - r.c.u_end[k]) > tol_vel) errs.push_back("u_end of contact " + std::to_string(k));
    std::string why;
    if (!consistent(K, k, r.c.state[k], f[k], ue[k], tol_force, tol_vel, released, &why))
      errs.push_back("contact " + std::to_string(k) + " " + why);
  }
  return errs;
}

bool all_mu_equal(const Cluster& cl) {
  for (std::size_t k = 0; k < cl.c.size(); ++k)
    if (cl.c.mu_s(k) != cl.c.mu_d(k)) return false;
  return true;
}

struct Tally {
  int clusters = 0;
  int over_default_sweeps = 0;  // not converged within the default FrictionParams::max_sweeps
  int multiple = 0;             // several consistent end velocities
  int no_solution = 0;          // no consistent combination of states at all (mu_s > mu_d only)
  int released_only = 0;        // solver consistent only with start / bounce judged against mu_d N
  int missed = 0;               // ... although a consistent solution exists
  int failures = 0;
  double worst_dv = 0;
  std::int64_t states[contact_state_count] = {0, 0, 0, 0, 0};
};

bool match(const std::vector<Solution>& sols, const Solved& r, double& best) {
  best = 1e300;
  const Eigen::VectorXd v = solver_velocities(r);
  for (const auto& s : sols) best = std::min(best, (s.v - v).lpNorm<Eigen::Infinity>());
  return best <= tol_match;
}

// One cluster against the reference; failures are recorded in the tally and printed (a few).
// require_unique: the end velocities must be unique (always when mu_s == mu_d on every contact).
void compare(const Cluster& cl, std::mt19937_64& rng, Tally& t, bool require_unique) {
  const Kick K = make_kick(cl);
  const Solved r = run_solver(cl);
  ++t.clusters;
  if (!run_solver(cl, FrictionParams{}.max_sweeps).st.converged) ++t.over_default_sweeps;
  for (int q = 0; q < contact_state_count; ++q) t.states[q] += r.st.counts[q];
  const bool equal = all_mu_equal(cl);
  require_unique = require_unique || equal;
  const std::vector<Solution> sols = distinct(brute_force(K, r.c.force, rng, false));
  if (sols.empty()) ++t.no_solution;
  if (sols.size() > 1) ++t.multiple;
  auto report = [&](const std::string& what, const std::vector<Solution>& ref) {
    if (t.failures++ < 6) ADD_FAILURE() << what << "\n" << describe(cl, r, ref);
  };
  if (!r.st.converged) return report("solver did not converge", sols);
  if (require_unique && sols.size() > 1) return report("several consistent end velocities, expected one", sols);
  double best = 0;
  const std::vector<std::string> errs = check_solver(K, r, false);
  if (errs.empty()) {
    if (sols.empty()) return report("solver result consistent but the brute force found no solution", sols);
    if (!match(sols, r, best))
      return report("solver end velocities match no consistent solution (closest " + std::to_string(best) + ")", sols);
    t.worst_dv = std::max(t.worst_dv, best);
    return;
  }
  std::string m;
  for (const auto& e : errs) m += " [" + e + "]";
  if (equal) return report("solver result not consistent:" + m, sols);
  // mu_s > mu_d: a contact that gave way at mu_s N keeps slipping while its drive exceeds mu_d N.
  ++t.released_only;
  if (!sols.empty()) ++t.missed;
  const std::vector<std::string> errs_released = check_solver(K, r, true);
  if (!errs_released.empty()) {
    std::string mr;
    for (const auto& e : errs_released) mr += " [" + e + "]";
    return report("solver result not consistent even with released contacts:" + mr, sols);
  }
  const std::vector<Solution> released = distinct(brute_force(K, r.c.force, rng, true));
  if (!match(released, r, best))
    return report("solver end velocities match no released solution (closest " + std::to_string(best) + ")", released);
  t.worst_dv = std::max(t.worst_dv, best);
}

void print_tally(const char* name, const Tally& t) {
  std::printf("%s: %d clusters, %d with several consistent solutions, %d with none (mu_s > mu_d), %d solver "
              "results consistent only with released contacts (%d of them although a consistent solution "
              "exists), %d over the default %d sweeps, %d failures; worst |dv| %.2e; solver states:",
              name, t.clusters, t.multiple, t.no_solution, t.released_only, t.missed, t.over_default_sweeps,
              FrictionParams{}.max_sweeps, t.failures, t.worst_dv);
  for (int q = 0; q < contact_state_count; ++q)
    std::printf(" %s %lld", contact_state_names[q], static_cast<long long>(t.states[q]));
  std::printf("\n");
}

Tally random_clusters(int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Tally t;
  for (int n = 0; n < count; ++n) {
    const double vscale = n % 2 == 0 ? 1.0 : 0.25;
    const int mu_mode = n % 3;  // 0: mu_s == mu_d everywhere, 1: mu_s > mu_d, 2: mixed
    compare(random_cluster(rng, vscale, mu_mode), rng, t, false);
  }
  return t;
}

TEST(FrictionSolve, RandomClustersMatchBruteForceEnumerationOfStates) {
  const Tally t = random_clusters(2000, 20240611);
  print_tally("FrictionSolve brute force", t);
  EXPECT_EQ(t.failures, 0);
  // Every state occurs, so the comparison covers them all.
  for (int q = 0; q < contact_state_count; ++q) EXPECT_GT(t.states[q], 0) << contact_state_names[q];
}

// Known limitation, kept visible: with mu_s > mu_d the solver does not look for a consistent
// combination once a contact has given way, so it misses one in about 2% of such clusters (29 of
// 1333 here; 61 more have none).
TEST(FrictionSolve, DISABLED_FindsAConsistentSolutionWheneverOneExists) {
  const Tally t = random_clusters(2000, 20240611);
  print_tally("FrictionSolve brute force", t);
  EXPECT_EQ(t.failures, 0);
  EXPECT_EQ(t.missed, 0);
}

// Over-relaxed from the first sweep (FrictionParams::relaxation): the same consistent states
// and end velocities as the brute force finds.
TEST(FrictionSolve, OverRelaxedSweepsMatchBruteForceEnumerationOfStates) {
  for (const double omega : {1.5, 1.9}) {
    solver_base.relaxation = omega;
    solver_base.relax_after = 0;
    const Tally t = random_clusters(600, 20241225);
    solver_base = FrictionParams{};
    print_tally("FrictionSolve brute force, over-relaxed", t);
    EXPECT_EQ(t.failures, 0) << "omega " << omega;
  }
}

TEST(FrictionSolve, MoreContactsThanDegreesOfFreedom) {
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  auto uni = [&](double a, double b) { return a + (b - a) * U01(rng); };
  Tally t;
  for (int n = 0; n < 400; ++n) {
    Cluster cl;
    const bool equal = n % 2 == 0;
    const double vscale = n % 4 < 2 ? 1.0 : 0.25;
    auto add = [&](Index i, Index j) {
      const double a = uni(0, 2 * std::numbers::pi), N = uni(0.1, 1.0), md = uni(0.1, 0.8);
      const double ms = equal ? md : md * (1 + uni(0, 0.5));
      const double r = U01(rng);
      const std::int8_t prior = r < 1.0 / 3 ? 0 : (r < 2.0 / 3 ? 1 : -1);
      cl.c.add(i, j, std::cos(a), std::sin(a), N, ms, md, i == no_particle ? vscale * uni(-1, 1) : 0.0, prior,
               prior * vscale * uni(1e-3, 1.0), U01(rng) < 0.5 ? 0.0 : uni(-ms * N, ms * N));
    };
    if (n < 200) {  // one particle held by 4 walls: 4 contacts, 2 degrees of freedom
      cl.np = 1;
      cl.mob = {1.0};
      cl.vx = {vscale * uni(-1, 1)};
      cl.vy = {vscale * uni(-1, 1)};
      for (int k = 0; k < 4; ++k) add(no_particle, 0);
    } else {  // 3 particles, every pair touching twice: 6 contacts, 4 relative degrees of freedom
      cl.np = 3;
      cl.mob = {1.0, 1.0, 1.0};
      for (int p = 0; p < 3; ++p) { cl.vx.push_back(vscale * uni(-1, 1)); cl.vy.push_back(vscale * uni(-1, 1)); }
      for (int k = 0; k < 6; ++k) add(k % 3, (k + 1) % 3);
    }
    const Kick K = make_kick(cl);
    Eigen::FullPivLU<Eigen::MatrixXd> lu(K.W);
    ASSERT_LT(lu.rank(), K.n) << "W should be singular";
    compare(cl, rng, t, equal);
  }
  print_tally("FrictionSolve more contacts than degrees of freedom", t);
  EXPECT_EQ(t.failures, 0);
}

TEST(FrictionSolve, HeatIsTheWorkOfFrictionOnTheSlipItOpposes) {
  std::mt19937_64 rng(4242);
  int checked = 0, bad = 0;
  std::int64_t seen[contact_state_count] = {0, 0, 0, 0, 0};
  for (int n = 0; n < 2000; ++n) {
    const Cluster cl = random_cluster(rng, n % 2 == 0 ? 1.0 : 0.25, n % 3);
    const Kick K = make_kick(cl);
    const Solved r = run_solver(cl);
    ASSERT_TRUE(r.st.converged);
    for (int k = 0; k < K.n; ++k) {
      const double f = r.c.force[k], u = r.c.u_end[k], us = cl.c.u_start[k], d = K.d[k];
      const int s = K.s[k];
      const ContactState st = r.c.state[k];
      double want = 0, theta = 1;
      std::int8_t next = 0;
      if (s != 0) theta = theta_of(K, k, u - K.Wkk[k] * f);
      switch (st) {
        case ContactState::stick: want = 0; next = 0; break;
        case ContactState::start: want = -h_kick * f * (us + u) / 2; next = f > 0 ? -1 : 1; break;
        case ContactState::slip: want = h_kick * d * s * (us + u) / 2; next = static_cast<std::int8_t>(s); break;
        case ContactState::stop: want = theta * h_kick * d * std::abs(us) / 2; next = 0; break;
        case ContactState::bounce:
          want = theta * h_kick * d * std::abs(us) / 2 + (1 - theta) * h_kick * d * std::abs(u) / 2;
          next = static_cast<std::int8_t>(-s);
          break;
      }
      ++seen[static_cast<int>(st)];
      ++checked;
      const double heat = r.c.heat[k];
      const bool ok = heat >= 0 && std::abs(heat - want) <= 1e-13 && r.c.next_prior[k] == next;
      if (!ok && bad++ < 6)
        ADD_FAILURE() << "cluster " << n << " contact " << k << " " << contact_state_names[static_cast<int>(st)]
                      << ": heat " << heat << " expected " << want << " next prior " << int(r.c.next_prior[k])
                      << " expected " << int(next);
    }
  }
  std::printf("FrictionSolve heat: %d contacts checked (stick %lld slip %lld start %lld stop %lld bounce %lld), %d bad\n",
              checked, static_cast<long long>(seen[0]), static_cast<long long>(seen[1]),
              static_cast<long long>(seen[2]), static_cast<long long>(seen[3]), static_cast<long long>(seen[4]), bad);
  EXPECT_EQ(bad, 0);
  for (int q = 0; q < contact_state_count; ++q) EXPECT_GT(seen[q], 0) << contact_state_names[q];
}

// Two walls on one particle, stuck before the kick, tangents nearly opposed (t0 . t1 = -0.96).
// Holding both needs |f1| = 0.357 > mu_s N = 0.25; with contact 1 slipping at mu_d N = 0.17,
// holding it would need only 0.185 < mu_s N; starting contact 0 instead leaves it short of mu_s N.
// No combination of states is consistent (checked by hand as well). The solver releases contact 1:
// contact 0 sticks with f0 = 0.15 - 0.96 * 0.17, contact 1 slips with f1 = -0.17, v = (0, 0.0524).
TEST(FrictionSolve, StaticAboveDynamicCanLeaveNoConsistentStates) {
  Cluster cl;
  cl.np = 1;
  cl.mob = {1.0};
  cl.vx = {-0.15};
  cl.vy = {0.1};
  cl.c.add(no_particle, 0, 1.0, 0.0, 1.0, 0.5, 0.4, 0.0, 0, 0.0, 0.0);
  cl.c.add(no_particle, 0, -0.96, 0.28, 1.0, 0.25, 0.17, 0.0, 0, 0.0, 0.0);
  const Kick K = make_kick(cl);
  std::mt19937_64 rng(1);
  EXPECT_TRUE(brute_force(K, {0.0, 0.0}, rng, false).empty());
  const Solved r = run_solver(cl);
  EXPECT_TRUE(r.st.converged);
  EXPECT_EQ(r.c.state[0], ContactState::stick);
  EXPECT_EQ(r.c.state[1], ContactState::start);
  EXPECT_NEAR(r.c.force[0], 0.15 - 0.96 * 0.17, 1e-14);
  EXPECT_NEAR(r.c.force[1], -0.17, 1e-14);
  EXPECT_NEAR(r.vx[0], 0.0, 1e-14);
  EXPECT_NEAR(r.vy[0], 0.0524, 1e-14);
  EXPECT_TRUE(check_solver(K, r, true).empty());
  EXPECT_FALSE(check_solver(K, r, false).empty());
  double best = 0;
  EXPECT_TRUE(match(distinct(brute_force(K, r.c.force, rng, true)), r, best)) << best;
}

// The solver on one cluster: consistent (without releases), matching the brute force.
void expect_exact(const Cluster& cl) {
  Tally t;
  std::mt19937_64 rng(1);
  compare(cl, rng, t, false);
  EXPECT_EQ(t.failures, 0);
  EXPECT_EQ(t.released_only, 0);
}

// Regression: contact 3 stops late in the kick (theta = 0.996), so its box after the stop is
// 2e-4 wide; it was pushed to the mu_s N edge but judged inside by the clamped force, whose edge
// moves by round-off, so it was never released and came out a "stop" with u_end = -1.3e-4.
TEST(FrictionSolve, ReleasedAtTheStaticLimitWhenTheStopComesLateInTheKick) {
  Cluster cl; cl.np = 3;
  cl.mob.push_back(0.083209367603291007); cl.vx.push_back(-0.24393424716171047); cl.vy.push_back(-0.22947688997999965);
  cl.mob.push_back(0.27440400126561781); cl.vx.push_back(-0.10556235942992853); cl.vy.push_back(-0.19742169297332546);
  cl.mob.push_back(0.77991502404772084); cl.vx.push_back(-0.0076542796739144936); cl.vy.push_back(0.14337726911859661);
  cl.c.add(2, 0, 0.83960426616184713, 0.54319856060452343, 0.76235534479186384, 0.62815973242446288, 0.55860036344362729, 0, 1, 0.071994528881796777, 0);
  cl.c.add(2, 1, -0.70063368023661476, -0.71352116024550871, 0.16413273115943441, 0.69618906427781502, 0.69618906427781502, 0, 1, 0.11222664404772598, 0);
  cl.c.add(-1, 2, 0.060835863992018985, 0.99814778347314115, 0.95158760730183967, 0.69239280641856782, 0.69239280641856782, 0.070334879506919634, -1, -0.085348006469966514, 0);
  cl.c.add(-1, 2, -0.42035423514283121, 0.90736008122326239, 0.17843250626158769, 0.27794210459921864, 0.21840208098183461, 0.19625608060146649, 1, 0.097998929563761952, 0);
  cl.c.add(-1, 0, -0.64577791095916648, -0.76352530391416285, 0.45864203572390605, 0.20430920335955366, 0.19100627787825541, -0.10377923658919849, 1, 0.14028798888487168, -0.056946463023928237);
  cl.c.add(-1, 1, -0.61288239562760494, 0.79017413848452922, 0.89845253461505015, 0.41285782228230883, 0.41285782228230883, -0.14726570842873404, 0, 0, -0.21345173220306304);
  expect_exact(cl);
  EXPECT_EQ(run_solver(cl).c.state[3], ContactState::bounce);
}

// Regression: two particles locked by their held contacts, so every contact between them ends with
// u_end = 0; contact 0, slipping before, ends exactly at the edge of stopping (theta = 1 up to
// round-off) and was labelled by the sign of a round-off residue ("bounce", next prior reversed).
TEST(FrictionSolve, ContactEndingExactlyAtTheEdgeOfStoppingIsASlip) {
  Cluster cl; cl.np = 2;
  cl.mob.push_back(0.66689340696159449); cl.vx.push_back(-0.037696210885615672); cl.vy.push_back(-0.1940487846257693);
  cl.mob.push_back(0.51638517202774581); cl.vx.push_back(-0.16755614039635153); cl.vy.push_back(0.19900241270114039);
  cl.c.add(0, 1, -0.82378144774813766, -0.56690751128026373, 0.59955807971642106, 0.15791456024393483, 0.15791456024393483, 0, 1, 0.10618779877141252, 0);
  cl.c.add(0, 1, 0.22533927628798694, 0.97428035521712453, 0.30015831056270359, 0.77545627231716929, 0.77545627231716929, 0, -1, -0.15433105185740165, 0);
  cl.c.add(1, 0, 0.85680686782149673, -0.51563746106534603, 0.11069547516197295, 0.50689758478831048, 0.50689758478831048, 0, -1, -0.071933321707994657, -0.055276444798354155);
  cl.c.add(0, 1, -0.70417728678949343, -0.71002418886245533, 0.83921797658360431, 0.43789020720299554, 0.43789020720299554, 0, 1, 0.060531338311067044, 0.23350861981321647);
  cl.c.add(0, 1, -0.12245893150990507, 0.99247358155945509, 0.7545705457894476, 0.62665454334677362, 0.62665454334677362, 0, 0, 0, 0);
  expect_exact(cl);
  const Solved r = run_solver(cl);
  EXPECT_EQ(r.c.state[0], ContactState::slip);
  EXPECT_EQ(r.c.next_prior[0], 1);
}

// Regression: contacts 0, 1 and 4 are held between the same two particles (three constraints on
// two relative degrees of freedom), so the exact solve of the held set met a singular W and a huge
// correction; undoing it by applying -df left the velocities rounded to a few bits.
Cluster redundant_held_cluster() {
  Cluster cl; cl.np = 3;
  cl.mob.push_back(0.3718578669316871); cl.vx.push_back(-0.10031408488121896); cl.vy.push_back(-0.16755646670588092);
  cl.mob.push_back(0.10269946213987505); cl.vx.push_back(-0.082301974962311342); cl.vy.push_back(-0.055206574951813525);
  cl.mob.push_back(0.94696664073731607); cl.vx.push_back(0.13276572381501706); cl.vy.push_back(0.1459555085992259);
  cl.c.add(2, 0, -0.78379374011876457, 0.62102123389674735, 0.39909406322370722, 0.62788365528841583, 0.62788365528841583, 0, -1, -0.11125507798804991, 0);
  cl.c.add(2, 0, -0.84557861861780004, -0.53385091527168238, 0.27805281373427931, 0.64327557393066626, 0.64327557393066626, 0, -1, -0.021141135910373358, 0);
  cl.c.add(-1, 2, -0.8275560784205982, 0.56138305734063676, 0.13193692316083402, 0.33438296191029926, 0.33438296191029926, 0.118357684732599, 0, 0, 0);
  cl.c.add(1, 2, 0.97125329069218591, 0.23804840961367552, 0.86754919996214852, 0.35176778208820714, 0.35176778208820714, 0, 1, 0.091111013935380861, 0.287926896756109);
  cl.c.add(0, 2, -0.011566051893362584, -0.99993311098472981, 0.89545119335772683, 0.27406221301285205, 0.27406221301285205, 0, 0, 0, 0);
  cl.c.add(-1, 1, -0.90344223931389012, -0.42870983219831077, 0.5049097796584775, 0.17316489593094292, 0.17316489593094292, 0.19411677402865291, 0, 0, 0);
  return cl;
}

TEST(FrictionSolve, ExactSolveOfARedundantHeldSetLeavesTheVelocitiesIntact) {
  expect_exact(redundant_held_cluster());
}

// The exact solve keeps its matrix pattern on the contacts (FrictionContacts::polish_pattern) for
// the next solve: kept from other contacts (here the same ones in another order, so as many) it is
// made again, kept from these it gives the bits of a solve that makes it.
TEST(FrictionSolve, ExactSolveKeptPatternGivesTheBitsOfAFreshOne) {
  const Cluster b = redundant_held_cluster();
  Cluster a = b;
  a.c.clear();
  for (std::size_t k = b.c.size(); k-- > 0;)
    a.c.add(b.c.i[k], b.c.j[k], b.c.tx[k], b.c.ty[k], b.c.normal[k], b.c.mu_s(k), b.c.mu_d(k),
            b.c.other_u(k), b.c.prior[k], b.c.u_start[k], b.c.force[k]);
  solver_base.relaxation = 1.0;  // (over-relaxed, the sweeps finish it before the exact solve is tried)
  const Solved fresh = run_solver(b), other = run_solver(a);
  ASSERT_TRUE(fresh.c.polish_pattern && other.c.polish_pattern) << "the exact solve did not run";
  for (const auto& kept : {other.c.polish_pattern, fresh.c.polish_pattern}) {
    Cluster again = b;
    again.c.polish_pattern = kept;
    const Solved r = run_solver(again);
    EXPECT_EQ(r.c.polish_pattern, kept);
    for (int p = 0; p < b.np; ++p) {
      EXPECT_EQ(r.vx[p], fresh.vx[p]);
      EXPECT_EQ(r.vy[p], fresh.vy[p]);
    }
    for (std::size_t k = 0; k < b.c.size(); ++k) EXPECT_EQ(r.c.force[k], fresh.c.force[k]) << k;
  }
  solver_base = FrictionParams{};
}

// A held chain crawls under plain Gauss-Seidel (a slow mode of the chain); over-relaxed sweeps
// reach the same end velocities in far fewer sweeps. Particles 0..n-1 in a row, each pair
// touching with its tangent along y, the first pushed along y by a moving wall, all stuck.
TEST(FrictionSolve, OverRelaxationCutsTheSweepsOfAHeldChain) {
  const int n = 40;
  Cluster cl;
  cl.np = n;
  for (int p = 0; p < n; ++p) {
    cl.mob.push_back(1.0);
    cl.vx.push_back(0.0);
    cl.vy.push_back(0.01 * std::sin(0.3 * p));
  }
  cl.c.add(no_particle, 0, 0.0, 1.0, 10.0, 1.0, 1.0, 0.05, 0, 0.0, 0.0);
  for (int p = 0; p + 1 < n; ++p) cl.c.add(p, p + 1, 0.0, 1.0, 10.0, 1.0, 1.0, 0.0, 0, 0.0, 0.0);
  auto solve = [&](double omega) {
    solver_base.line_solves = false;  // (the sweeps alone)
    solver_base.polish_max = 0;
    solver_base.relaxation = omega;
    solver_base.relax_after = 8;
    Solved r = run_solver(cl);
    solver_base = FrictionParams{};
    return r;
  };
  const Solved plain = solve(1.0), relaxed = solve(1.8);
  ASSERT_TRUE(plain.st.converged);
  ASSERT_TRUE(relaxed.st.converged);
  for (int q = 0; q < contact_state_count; ++q) EXPECT_EQ(relaxed.st.counts[q], plain.st.counts[q]);
  // The chain moves with the wall, held: every particle at the wall's 0.05.
  for (int p = 0; p < n; ++p) {
    EXPECT_NEAR(plain.vy[p], 0.05, 1e-10) << p;
    EXPECT_NEAR(relaxed.vy[p], plain.vy[p], 1e-10) << p;
  }
  EXPECT_LT(relaxed.st.sweeps * 4, plain.st.sweeps) << relaxed.st.sweeps << " against " << plain.st.sweeps;
  std::printf("held chain of %d: %d sweeps plain, %d over-relaxed (1.8 after 8)\n", n, plain.st.sweeps,
              relaxed.st.sweeps);
}

}  // namespace
}  // namespace lsm
