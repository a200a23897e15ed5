#include "lsm/friction/friction_solve.hpp"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#if defined(_OPENMP)
#include <omp.h>
#endif

#include "lsm/core/clock.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/friction/friction_share.hpp"

namespace lsm {

void FrictionContacts::clear() {
  for (auto* v : {&tx, &ty, &normal, &u_start, &force, &heat, &u_end}) v->clear();
  i.clear(); j.clear(); kind.clear(); prior.clear(); next_prior.clear(); state.clear();
  drop_lines();
}

void FrictionContacts::resize(std::size_t n) {
  for (auto* v : {&tx, &ty, &normal, &u_start, &force, &heat, &u_end}) v->resize(n);
  i.resize(n); j.resize(n); kind.resize(n); prior.resize(n); next_prior.resize(n); state.resize(n);
  drop_lines();
}

std::uint16_t FrictionContacts::kind_of(double ms, double md, double ou) {
  for (std::size_t q = kinds.size(); q-- > 0;)  // (bitwise: the same values are the same kind)
    if (std::bit_cast<std::uint64_t>(kinds[q].mu_s) == std::bit_cast<std::uint64_t>(ms) &&
        std::bit_cast<std::uint64_t>(kinds[q].mu_d) == std::bit_cast<std::uint64_t>(md) &&
        std::bit_cast<std::uint64_t>(kinds[q].other_u) == std::bit_cast<std::uint64_t>(ou))
      return static_cast<std::uint16_t>(q);
  if (kinds.size() > std::numeric_limits<std::uint16_t>::max())
    throw std::length_error("friction contacts: more than 65,536 kinds of friction law");
  kinds.push_back({ms, md, ou});
  return static_cast<std::uint16_t>(kinds.size() - 1);
}

void FrictionContacts::add(Index pi, Index pj, double t_x, double t_y, double n, double ms,
                           double md, double ou, std::int8_t pr, double us, double warm) {
  const std::uint16_t kd = kind_of(ms, md, ou);
  i.push_back(pi); j.push_back(pj); tx.push_back(t_x); ty.push_back(t_y); normal.push_back(n);
  kind.push_back(kd); prior.push_back(pr);
  u_start.push_back(us); force.push_back(warm);
  drop_lines();
}

namespace {

double since(double t0) { return wall_seconds() - t0; }

// Inside a parallel region: seam(k) over the schedule's seam contacts, phase by phase, each
// phase's groups at once and each group in order (ContactSchedule).
// A seam's group lies scattered through its tiles' contacts: its fields are fetched `ahead`
// visits early (fetch(k)), which the hardware's stride prefetch does not do for it.
template <class Seam, class Fetch>
void in_seams(const ContactSchedule& S, Seam&& seam, Fetch&& fetch) {
  const std::int32_t* order = S.seam_order.data();
  const std::int32_t* start = S.group_start.data();
  constexpr std::int32_t ahead = 8;
  for (int ph = 0; ph < 3; ++ph) {
    const std::int32_t g0 = S.phase_start[ph], g1 = S.phase_start[ph + 1];
#pragma omp for schedule(dynamic, 1)
    for (std::int32_t g = g0; g < g1; ++g) {
      const std::int32_t e = start[g + 1];
      for (std::int32_t q = start[g]; q < e; ++q) {
        if (q + ahead < e) fetch(order[q + ahead]);
        seam(order[q]);
      }
    }
  }
}

constexpr double at_bound = 1.0 - 1e-12;  // relative closeness that counts as reaching a bound

// The velocity change of a contact's friction impulse df: +df t on j, -df t on i (none on a wall),
// and its size added to each particle's tally (BodyHot::moved). Walls false: a pair's, not asked.
template <bool Walls = true>
inline void kick_along_tangent(BodyHot* __restrict body, const ContactHot& h, double df) {
  BodyHot& B = body[h.b];
  const double size = std::abs(df);
  B.vx += B.mob * df * h.tx;
  B.vy += B.mob * df * h.ty;
  B.moved += B.mob * size;
  if (!Walls || h.a != no_particle) {
    BodyHot& A = body[h.a];
    A.vx -= A.mob * df * h.tx;
    A.vy -= A.mob * df * h.ty;
    A.moved += A.mob * size;
  }
}

// W_kk, the contact's own mobility: its particles' mobilities (t is a unit vector), read from the
// bodies a visit loads anyway rather than kept on the contact (ContactHot).
template <bool Walls = true>
inline double own_w(const BodyHot* __restrict body, const ContactHot& h) {
  return body[h.b].mob + (!Walls || h.a != no_particle ? body[h.a].mob : 0.0);
}
inline double inverse_w(double wk) { return wk > 0 ? 1.0 / wk : 0.0; }

// A contact is visited again by a sweep after the pass's first only when its particles' velocities
// changed by more than this fraction of the tolerance since its last visit: its residual (the
// velocity change a visit would make) is at most that change (the local rule is 1-Lipschitz in u).
constexpr double revisit_above = 0.5;

// A pass's first sweep is followed by a line pass only when it changed some velocity by more than
// this many tolerances (Solver::sweeps). bench_friction's sheared packing: quasi-static kicks
// change by 1-10 tolerances in their first sweep, kicks from rest by far more; 10 to 10^6 here
// give the same sweeps on both (1.74 a solve sheared, 56 from rest).
constexpr double lines_after_first_above = 100.0;
// After a later sweep, a line pass only above this many tolerances (the sweeps finish smaller
// changes). bench_friction 256 x 256 sheared from a kept state 16.9 -> 14.5 ms a step;
// bench_suite's packing, 20 steps after rest, 17.2 -> 14.3 ms (2.49 sweeps a solve); from rest
// 460 -> 401 ms (69 sweeps a solve instead of 56, as many unconverged). 3 gave 14.5, 14.9, 425.
constexpr double lines_after_later_above = 10.0;

// The free set the exact solve takes on after FrictionParams::polish_after sweeps of a pass that
// still converges (Solver::sweeps' caller; in proportion after more).
constexpr std::size_t polish_free_per_sweeps = 8192;

}  // namespace

// W's sparsity pattern over the contacts (two contacts that share a particle), kept on the
// contacts across solves: a function of i and j alone, so a solve that finds it kept gives the
// bits of one that makes it (a resumed run), and the two kicks that share contacts, or steps whose
// contacts did not change, make it once. (Each solve orders its free contacts afresh at its first
// factorisation: Solver::newton_step.)
struct PolishPattern {
  std::vector<Index> i, j;
  Eigen::SparseMatrix<double> w;

  bool matches(const FrictionContacts& c) const { return c.i == i && c.j == j; }
  void make(const FrictionContacts& c) {
    i = c.i;
    j = c.j;
    const std::size_t n = c.size();
    Index np = 0;
    for (std::size_t k = 0; k < n; ++k) np = std::max({np, c.i[k] + 1, c.j[k] + 1});
    // Each particle's contacts, ascending (counting sort).
    std::vector<int> start(static_cast<std::size_t>(np) + 1, 0), list;
    for (std::size_t k = 0; k < n; ++k) {
      ++start[static_cast<std::size_t>(c.j[k]) + 1];
      if (c.i[k] != no_particle) ++start[static_cast<std::size_t>(c.i[k]) + 1];
    }
    for (std::size_t q = 0; q < static_cast<std::size_t>(np); ++q) start[q + 1] += start[q];
    list.resize(static_cast<std::size_t>(start.back()));
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < n; ++k) {
      list[static_cast<std::size_t>(fill[static_cast<std::size_t>(c.j[k])]++)] = static_cast<int>(k);
      if (c.i[k] != no_particle)
        list[static_cast<std::size_t>(fill[static_cast<std::size_t>(c.i[k])]++)] = static_cast<int>(k);
    }
    // Column k: the union of its particles' lists (both hold k), merged in order.
    std::vector<int> outer(n + 1, 0), inner;
    inner.reserve(2 * list.size());
    for (std::size_t k = 0; k < n; ++k) {
      const auto qj = static_cast<std::size_t>(c.j[k]);
      const int* p1 = list.data() + start[qj];
      const int* e1 = list.data() + start[qj + 1];
      const int *p2 = e1, *e2 = e1;
      if (c.i[k] != no_particle) {
        const auto qi = static_cast<std::size_t>(c.i[k]);
        p2 = list.data() + start[qi];
        e2 = list.data() + start[qi + 1];
      }
      while (p1 < e1 || p2 < e2) {
        int r;
        if (p2 >= e2 || (p1 < e1 && *p1 < *p2)) r = *p1++;
        else if (p1 >= e1 || *p2 < *p1) r = *p2++;
        else { r = *p1++; ++p2; }
        if (inner.size() == static_cast<std::size_t>(outer[k]) || inner.back() != r) inner.push_back(r);
      }
      outer[k + 1] = static_cast<int>(inner.size());
    }
    const auto size = static_cast<Eigen::Index>(n);
    w.resize(size, size);
    w.resizeNonZeros(static_cast<Eigen::Index>(inner.size()));
    std::copy(outer.begin(), outer.end(), w.outerIndexPtr());
    std::copy(inner.begin(), inner.end(), w.innerIndexPtr());
    std::fill(w.valuePtr(), w.valuePtr() + inner.size(), 1.0);
  }
};

namespace {

struct Solver {
  FrictionContacts& c;
  ContactHot* hot;            // the contacts' working copy (FrictionContacts::scratch_hot)
  BodyHot* body;              // the particles' velocities and mobility during the solve
  double* force;              // c.force
  const double* dyn;          // mu_d N (c.scratch_dyn)
  const double* ust;          // u_start (c.u_start)
  std::uint32_t line_turn = 0;  // line passes of this solve: where a ring is opened, turning
  bool full_next = true;        // the next sweep visits every contact (a pass's first)
  int pass_sweeps = 0;          // sweeps of the pass so far
  FrictionShare* share = nullptr;  // the ranks sharing the solve (null: this one alone, or each rank all of it)
  std::size_t particles = 0;

  explicit Solver(FrictionContacts& contacts, FrictionShare* ranks = nullptr, std::size_t np = 0)
      : c(contacts), hot(contacts.scratch_hot.data()),
        body(contacts.scratch_body.data()), force(contacts.force.data()),
        dyn(contacts.scratch_dyn.data()), ust(contacts.u_start.data()), share(ranks), particles(np) {}

  // Before a line pass or an exact solve under ranks: every contact and body current everywhere
  // (both then run on every rank alike, as in the serial solve).
  void make_whole(bool with_dirty) {
    if (!share) return;
    const bool d = with_dirty && c.lines_built && c.scratch_dirty.size() == c.lines.count();
    share->whole(c, body, particles, d ? c.scratch_dirty.data() : nullptr, d ? c.scratch_dirty.size() : 0);
  }

  // W_kk, the contact's own mobility.
  double w(std::size_t k) const { return own_w(body, hot[k]); }
  double rel_u(std::size_t k) const {
    const ContactHot& h = hot[k];
    const BodyHot& B = body[h.b];
    double u = B.vx * h.tx + B.vy * h.ty;  // (- 0 for a pair: the same bits)
    if (h.a != no_particle) u -= body[h.a].vx * h.tx + body[h.a].vy * h.ty;
    else u -= c.other_u(k);
    return u;
  }
  void apply(std::size_t k, double df) { kick_along_tangent(body, hot[k], df); }

  // Instant (fraction of the kick) at which a slipping contact stops under dynamic friction, given
  // u_excl, its end velocity without its own force; 1 if it keeps slipping through the kick.
  static double stop_fraction(int s, double d, double us, double wk, double u_excl) {
    const double line_end = u_excl - wk * d * s;
    if (s * line_end >= 0) return 1.0;
    return s * us > 0 ? us / (us - line_end) : 0.0;
  }

  // The force box of a contact given the others: [f0 - span, f0 + span] (d = mu_d N, us its
  // u_start).
  static void box_of(const ContactHot& h, double wk, double d, double us, double u_excl, double& f0,
                     double& span, double& theta) {
    const int s = h.prior;
    if (s == 0) { theta = 0; f0 = 0; span = h.hold; return; }
    theta = stop_fraction(s, d, us, wk, u_excl);
    f0 = -theta * d * s;                 // dynamic friction until the stop instant
    span = (1.0 - theta) * h.hold;       // holding (or reversed slip) after it
  }
  void box(std::size_t k, double u_excl, double& f0, double& span, double& theta) const {
    box_of(hot[k], w(k), dyn[k], ust[k], u_excl, f0, span, theta);
  }

  // The local rule: the force that brings the contact's end velocity to zero, clamped to its box.
  static double local_force_of(const ContactHot& h, double wk, double d, double us, double u_excl) {
    double f0, span, theta;
    box_of(h, wk, d, us, u_excl, f0, span, theta);
    return std::clamp(-u_excl * inverse_w(wk), f0 - span, f0 + span);
  }
  double local_force(std::size_t k, double u_excl) const {
    return local_force_of(hot[k], w(k), dyn[k], ust[k], u_excl);
  }

  // One contact's visit of a sweep: skipped after the pass's first sweep (full false) when its
  // particles moved by at most `revisit` since its last visit; else its local rule, applied.
  // Returns the velocity change it made. Restrict pointers of its own: captured by reference into
  // the threads' outlined code, the compiler would reload every array after each store.
  // Walls false: the contact is known to be a pair's (i a particle), and no visit asks.
  template <bool Walls = true>
  static double visit(std::size_t k, bool full, double revisit, double omega, const ContactHot* __restrict hc,
                      BodyHot* __restrict bd, double* __restrict fc, const Index* __restrict ci,
                      const Index* __restrict cj, double* __restrict seen, const double* __restrict dn,
                      const double* __restrict us, const std::uint16_t* __restrict kd,
                      const FrictionKind* __restrict kt,
                      const std::int32_t* __restrict line_of,
                      std::uint8_t* dirty) {
    const auto pair = [](Index a) { return !Walls || a != no_particle; };
    if (!full) {
      const Index a = ci[k];
      const double now = bd[cj[k]].moved + (pair(a) ? bd[a].moved : 0.0);
      if (now - seen[k] <= revisit) return 0.0;
    }
    const ContactHot& h = hc[k];
    const Index a = h.a;
    const double wk = own_w<Walls>(bd, h);
    if (wk <= 0) return 0.0;
    const double inv_w = 1.0 / wk;  // (off the chain of velocity updates: the mobilities are fixed)
    BodyHot& B = bd[h.b];
    double u = B.vx * h.tx + B.vy * h.ty;  // (- 0 for a pair: the same bits)
    if (pair(a)) u -= bd[a].vx * h.tx + bd[a].vy * h.ty;
    else u -= kt[kd[k]].other_u;
    const double fk = fc[k];
    double f;
    if (omega == 1.0) {
      if (h.prior == 0) f = std::clamp(fk - u * inv_w, -h.hold, h.hold);
      else f = local_force_of(h, wk, dn[k], us[k], u - wk * fk);
    } else {  // over-relaxed: omega times the step to the local rule, clamped to the same box
      double f0 = 0, span = h.hold, theta;
      if (h.prior != 0) box_of(h, wk, dn[k], us[k], u - wk * fk, f0, span, theta);
      f = std::clamp(fk - omega * u * inv_w, f0 - span, f0 + span);
    }
    const double df = f - fk;
    double change = 0;
    if (df != 0) {
      kick_along_tangent<Walls>(bd, h, df);
      fc[k] = f;
      change = std::abs(df) * wk;
      // (a line's contacts may lie in two tiles: the same byte may be stored by two threads)
      if (line_of && line_of[k] >= 0)
        std::atomic_ref<std::uint8_t>(dirty[line_of[k]]).store(1, std::memory_order_relaxed);
    }
    // Over-relaxed, the visit leaves a residual of at most (omega - 1) x its change (the box's
    // projection is non-expansive): counted as if its particles had moved by that much already.
    seen[k] = B.moved + (pair(a) ? bd[a].moved : 0.0) - (omega - 1.0) * change;
    return change;
  }

  // A sweep's visits of tile t's inner contacts, in order; the largest change.
  static double inner_tile(const ContactSchedule& S, std::size_t t, bool full, double revisit, double omega,
                           const ContactHot* __restrict hc, BodyHot* __restrict bd, double* __restrict fc,
                           const Index* __restrict ci, const Index* __restrict cj,
                           double* __restrict seen, const double* __restrict dn,
                           const double* __restrict us, const std::uint16_t* __restrict kd,
                      const FrictionKind* __restrict kt,
                           const std::int32_t* __restrict line_of, std::uint8_t* dirty) {
    double change = 0;
    const std::uint8_t* __restrict seam = S.seam.data();
    const std::size_t k1 = std::min(S.n, (t + 1) * S.tile);
    if (S.tile_walls[t]) {
      for (std::size_t k = t * S.tile; k < k1; ++k)
        if (!seam[k])
          change = std::max(change, visit<true>(k, full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty));
    } else {
      for (std::size_t k = t * S.tile; k < k1; ++k)
        if (!seam[k])
          change = std::max(change, visit<false>(k, full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty));
    }
    return change;
  }

  // One sweep's share of the calling thread (inside a parallel region, or alone): the tiles'
  // inner contacts, then the seams. The pointers are its own parameters: read through the
  // region's shared variables, the compiler would reload them after every store.
  static double sweep(const ContactSchedule& S, bool full, double revisit, double omega,
                      const ContactHot* __restrict hc, BodyHot* __restrict bd, double* __restrict fc,
                      const Index* __restrict ci, const Index* __restrict cj,
                      double* __restrict seen, const double* __restrict dn,
                      const double* __restrict us, const std::uint16_t* __restrict kd,
                      const FrictionKind* __restrict kt,
                      const std::int32_t* __restrict line_of,
                      std::uint8_t* dirty) {
    double change = 0;
    const std::size_t tiles = S.tiles();
#pragma omp for schedule(static)
    for (std::size_t t = 0; t < tiles; ++t)
      change = std::max(change, inner_tile(S, t, full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty));
    in_seams(
        S,
        [&](std::int32_t k) {
          change = std::max(change, visit(static_cast<std::size_t>(k), full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty));
        },
        [&](std::int32_t k) {
          __builtin_prefetch(hc + k);
          __builtin_prefetch(fc + k);
          __builtin_prefetch(seen + k);
          __builtin_prefetch(bd + cj[k]);
          if (ci[k] != no_particle) __builtin_prefetch(bd + ci[k]);
        });
    return change;
  }

  // One sweep of this rank's tiles and seam groups, on the calling thread, with each phase's
  // changed bodies sent on after it (FrictionShare); returns the largest change over the ranks.
  static double sweep_shared(const ContactSchedule& S, FrictionShare& R, bool full, double revisit, double omega,
                             const ContactHot* __restrict hc, BodyHot* __restrict bd, double* __restrict fc,
                             const Index* __restrict ci, const Index* __restrict cj,
                             double* __restrict seen, const double* __restrict dn,
                             const double* __restrict us, const std::uint16_t* __restrict kd,
                      const FrictionKind* __restrict kt,
                             const std::int32_t* __restrict line_of,
                             std::uint8_t* dirty) {
    double change = 0;
    for (std::size_t t = 0; t < S.tiles(); ++t)
      if (R.owns_tile(t))
        change = std::max(change, inner_tile(S, t, full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty));
    R.after_phase(0, bd);
    const std::int32_t* order = S.seam_order.data();
    const std::int32_t* start = S.group_start.data();
    for (int ph = 0; ph < 3; ++ph) {
      for (std::int32_t g = S.phase_start[ph]; g < S.phase_start[ph + 1]; ++g) {
        if (!R.group_mine[static_cast<std::size_t>(g)]) continue;
        for (std::int32_t q = start[g]; q < start[g + 1]; ++q)
          change = std::max(change, visit(static_cast<std::size_t>(order[q]), full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty));
      }
      R.after_phase(ph + 1, bd);
    }
    return R.max(change);
  }

  // Gauss-Seidel sweeps in the schedule's order (the tiles' inner contacts, then the seams between
  // tiles: ContactSchedule), on the threads, until no velocity changes by more than the
  // tolerance. A contact's fields are one cache line (ContactHot), its particles' half a line
  // each (BodyHot). After a pass's first sweep a contact whose particles' velocities changed by at
  // most revisit_above x tolerance since its last visit is passed over (read from its ends and the
  // particles' tallies alone): its visit could change no velocity by more than that, and in a
  // quasi-static kick after the first sweep only a few contacts in a thousand are not at rest.
  bool sweeps(int count, const FrictionParams& p, FrictionStats& st) {
    const ContactHot* hc = hot;
    BodyHot* bd = body;
    double* fc = force;
    const Index* ci = c.i.data();
    const Index* cj = c.j.data();
    double* seen = c.scratch_seen.data();
    const double revisit = revisit_above * p.tolerance;
    // Lines whose contacts moved get the next line pass but the first (a slow mode moves by little
    // per sweep, so any change counts; lines already at rest are skipped). The sweeps mark them
    // from the batch after the one of the solve's first line pass on: a solve's later line passes
    // in that batch are skipped (marked lines there cost more sweeps than they save:
    // bench_friction sheared 16.1 -> 17.5 ms a step, bench_suite's packing 16.1 -> 26 ms).
    const bool mark = p.line_solves && line_turn > 0;
    const std::int32_t* line_of = mark ? c.lines.line_of.data() : nullptr;
    std::uint8_t* dirty = mark ? c.scratch_dirty.data() : nullptr;
    const ContactSchedule& S = c.schedule;
    const std::size_t tiles = S.tiles();
    const double* dn = dyn;
    const double* us = ust;
    const std::uint16_t* kd = c.kind.data();
    const FrictionKind* kt = c.kinds.data();
    [[maybe_unused]] const int nt = threads();
    for (int it = 0; it < count; ++it) {
      double change = 0;
      const bool full = full_next;
      full_next = false;
      if (full) pass_sweeps = 0;
      // A pass still sweeping after relax_after sweeps is crawling through a large held cluster,
      // where over-relaxation cuts the sweeps (bench/gouge_consolidation.toml 185 -> 143 a solve at
      // 1.5; examples/fracture.toml at 128 x 128 33 -> 22); earlier it would only overshoot the
      // few sweeps a quasi-static kick takes (examples/default.toml 2.83 -> 3.29 a solve from the 5th).
      const double omega = pass_sweeps++ >= p.relax_after ? p.relaxation : 1.0;
      if (share) {
        change = sweep_shared(S, *share, full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty);
      } else if (nt > 1 && tiles > 1) {  // (no region of one thread: for_blocks)
#pragma omp parallel num_threads(nt) reduction(max : change)
        change = sweep(S, full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty);
      } else {
        change = sweep(S, full, revisit, omega, hc, bd, fc, ci, cj, seen, dn, us, kd, kt, line_of, dirty);
      }
      ++st.sweeps;
      st.residual = change;
      if (change <= p.tolerance) return true;
      // Small changes are left to the next sweep (of the few contacts that moved), not to a line
      // pass, which visits every line: lines_after_first_above, lines_after_later_above.
      if (p.line_solves && change > (full ? lines_after_first_above : lines_after_later_above) * p.tolerance) {
        if (line_turn > 0 && !mark) {
          ++line_turn;  // no line is marked in this batch (above); the turn moves on all the same
        } else {
          const auto t0 = wall_seconds();
          line_pass(st);
          st.seconds_lines += since(t0);
        }
      }
    }
    return false;
  }

  // A contact the line solves may move: held before the kick, strictly inside its bound (its
  // local rule is then u = 0, a linear equation).
  bool line_free(std::int32_t k) const {
    return hot[k].prior == 0 && std::abs(force[k]) < at_bound * hot[k].hold && w(k) > 0;
  }

  // Line Gauss-Seidel: along every line that the last sweep moved, each run of free contacts is
  // solved exactly for u = 0 with the other contacts' forces fixed (a tridiagonal system, the
  // run's particles being shared by consecutive contacts only). The step is cut where a contact
  // meets its bound, which then splits the run, and the parts are solved again. Each step
  // minimises Phi over its run, so, like the sweeps, it only lowers Phi; the sweeps after it
  // judge convergence.
  void line_pass(FrictionStats& st) {
    ContactLines& L = c.lines;
    make_whole(line_turn > 0);
    if (!c.lines_built) {  // first line pass on this set of contacts
      const double t0 = wall_seconds();
      L.build(c.size(), c.i.data(), c.j.data(), c.tx.data(), c.ty.data());
      st.seconds_line_build += since(t0);
      c.lines_built = true;
    }
    const int nt = threads();
    const std::size_t room = L.longest * static_cast<std::size_t>(nt);  // a line's worth a thread
    if (c.scratch_segment.size() < room) {
      c.scratch_segment.resize(room);
      c.scratch_couple.resize(room);
      c.scratch_c.resize(room);
      c.scratch_d.resize(room);
    }
    if (line_turn == 0) c.scratch_dirty.assign(L.count(), 1);  // the solve's first pass: every line
    const std::uint32_t turn = line_turn++;
    // Group by group (a group's lines share no particle: ContactLines), each group's lines on the
    // threads; one thread takes the same order.
    auto groups = [&] {
      int me = 0;
#if defined(_OPENMP)
      me = omp_get_thread_num();  // (0 outside a region)
#endif
      const std::size_t at = L.longest * static_cast<std::size_t>(me);
      LineScratch scratch{c.scratch_segment.data() + at, c.scratch_couple.data() + at,
                          c.scratch_c.data() + at, c.scratch_d.data() + at};
      for (std::size_t g = 0; g < L.groups(); ++g) {
        const std::int32_t b = L.group_start[g], e = L.group_start[g + 1];
        if (g < L.parallel_groups) {
#pragma omp for schedule(dynamic, 4)
          for (std::int32_t q = b; q < e; ++q) solve_line(L.group_lines[q], turn, scratch);
        } else {
#pragma omp single
          for (std::int32_t q = b; q < e; ++q) solve_line(L.group_lines[q], turn, scratch);
        }
      }
    };
    if (nt > 1 && L.count() > 1) {  // (no region of one thread: for_blocks)
#pragma omp parallel num_threads(nt)
      groups();
    } else {
      groups();
    }
  }

  struct LineScratch {
    std::int32_t* seg;
    double *cp, *cc, *dd;
  };

  // One line of a line pass, when the last sweep moved it.
  void solve_line(std::int32_t line, std::uint32_t turn, const LineScratch& scratch) {
    const ContactLines& L = c.lines;
    std::uint8_t* dirty = c.scratch_dirty.data();
    const auto l = static_cast<std::size_t>(line);
    if (!dirty[l]) return;
    dirty[l] = 0;
    std::int32_t* seg = scratch.seg;
    double* cp = scratch.cp;
    const std::int32_t* order = L.order.data();
    const auto total = static_cast<std::int32_t>(L.order.size());
    constexpr std::int32_t ahead = 32;  // (8: 7.5 ms of line passes a step on bench_friction, 32: 6.5-6.7)
    {
      const std::int32_t b = L.start[l], e = L.start[l + 1], m = e - b;
      const bool ring = L.closed[l];
      // Runs of free contacts, in line order from position z (a ring is scanned from a contact
      // that is not free, or opened at a turning position when all are).
      std::int32_t z = 0;
      bool all_free = ring;
      if (ring)
        for (std::int32_t q = 0; q < m && all_free; ++q)
          if (!line_free(order[b + q])) { z = q; all_free = false; }
      if (all_free) z = static_cast<std::int32_t>(turn % static_cast<std::uint32_t>(m));
      std::int32_t len = 0;
      auto flush = [&] {
        if (len >= 2) solve_run(seg, cp, scratch.cc, scratch.dd, len);
        len = 0;
      };
      const std::int32_t first = ring ? 1 : 0;  // a ring's scan starts after z, which ends it
      std::int32_t pos = z + first >= m ? z + first - m : z + first;  // (z + s) mod m
      for (std::int32_t s = first; s < m; ++s, pos = pos + 1 == m ? 0 : pos + 1) {
        const std::int32_t q = b + pos;
        // The lines visit the contacts out of their order: fetch ahead, the contact two
        // distances ahead and the particles of the one a distance ahead (whose ends have come).
        if (q + 2 * ahead < total) {
          __builtin_prefetch(hot + order[q + 2 * ahead]);
          __builtin_prefetch(force + order[q + 2 * ahead]);
          const ContactHot& hn = hot[order[q + ahead]];
          __builtin_prefetch(body + hn.b);
          if (hn.a != no_particle) __builtin_prefetch(body + hn.a);
        }
        const std::int32_t k = order[q];
        if (!line_free(k)) { flush(); continue; }
        seg[len] = k;
        // W to the next contact of the line, through their shared particle (unused for the last)
        if (s + 1 < m || ring) {
          const std::int32_t d = order[b + (pos + 1 == m ? 0 : pos + 1)];
          const Index p = L.through[q];
          const ContactHot &hk = hot[k], &hd = hot[d];
          const double sk = hk.b == p ? 1.0 : -1.0, sd = hd.b == p ? 1.0 : -1.0;
          cp[len] = sk * sd * body[p].mob * (hk.tx * hd.tx + hk.ty * hd.ty);
        }
        ++len;
      }
      flush();
    }
  }

  // Exact solve of W_RR df = -u_R on a run (Thomas algorithm), cut at the first bound; a contact
  // stopped on its bound splits the run and the parts are solved again (a few times at most).
  void solve_run(std::int32_t* seg, double* cp, double* cc, double* dd, std::int32_t len,
                 int depth = 0) {
    double prev_c = 0, prev_d = 0;
    for (std::int32_t t = 0; t < len; ++t) {
      const std::int32_t k = seg[t];
      const double lower = t > 0 ? cp[t - 1] : 0.0;
      const double denom = w(static_cast<std::size_t>(k)) - lower * prev_c;
      if (!(denom > 0)) return;  // not positive definite by round-off: leave it to the sweeps
      prev_c = t + 1 < len ? cp[t] / denom : 0.0;
      prev_d = (-rel_u(static_cast<std::size_t>(k)) - lower * prev_d) / denom;
      cc[t] = prev_c;
      dd[t] = prev_d;
    }
    for (std::int32_t t = len - 1; t-- > 0;) dd[t] -= cc[t] * dd[t + 1];
    double alpha = 1.0;
    std::int32_t block = -1;
    for (std::int32_t t = 0; t < len; ++t) {
      const std::int32_t k = seg[t];
      const double f = force[k], nf = f + dd[t], H = hot[k].hold;
      if (nf > H && dd[t] > 0 && (H - f) < alpha * dd[t]) { alpha = (H - f) / dd[t]; block = t; }
      if (nf < -H && dd[t] < 0 && (-H - f) > alpha * dd[t]) { alpha = (-H - f) / dd[t]; block = t; }
    }
    if (!std::isfinite(alpha)) return;
    for (std::int32_t t = 0; t < len; ++t) {
      const std::int32_t k = seg[t];
      double step = alpha * dd[t];
      if (t == block) step = (dd[t] > 0 ? hot[k].hold : -hot[k].hold) - force[k];
      if (step != 0) {
        apply(static_cast<std::size_t>(k), step);
        force[k] += step;
      }
    }
    if (block < 0 || depth >= 3) return;
    if (block >= 2) solve_run(seg, cp, cc, dd, block, depth + 1);
    if (len - block - 1 >= 2)
      solve_run(seg + block + 1, cp + block + 1, cc, dd, len - block - 1, depth + 1);
  }

  // The exact solve. With the holding bounds fixed (one pass), the local rule of every contact is
  // the exact minimiser along f_k of the convex function
  //     Phi(f) = 1/2 f.W f + f.u_free + sum_k phi_k(f_k),
  // so the sweeps are coordinate descent on Phi. In x = s f (s the prior slip direction, 1 for a
  // contact stuck before), with H = hold and d = mu_d N:
  //   stuck before:  phi = 0 on [-H, H] (infinite outside);
  //   slipping before, U = s u_start > 0: the stop condition |g| <= H, g = f_hold + s U / W_kk,
  //     is linear in the holding force, so phi = 0 on [-d, c] with c = H - U / W_kk (held after
  //     the stop instant); on (c, H) the contact bounces, with
  //       phi'(x) = (x + d) (U / (H - x) - W_kk) = -s u_end,  phi''(x) = U (H + d) / (H - x)^2 - W_kk,
  //     C1 at c and unbounded at H (the line of tau moves with the others, so the box of the
  //     sweeps moves, but these bounds do not); x = -d is the slip;
  //   slipping before, U <= 0 (at rest at the start): phi = 0 on [-d, H].
  // Why the sweeps stall in dense packings: the tangents of a near-regular lattice make the held
  // set W_SS nearly singular (eigenvalues down to 1e-11 of the largest, besides its null space), so
  // modes that the held contacts only barely block need force changes of the size of the bounds
  // against a velocity residual of 1e-8, and coordinate descent moves along them by about the
  // residual per sweep. The fix is a primal active-set Newton method on Phi: contacts on a bound
  // stay there, the others take a Newton step (regularised by a tiny shift, W being singular), cut
  // at the first bound it meets, whose contact then joins the bound set; once the free contacts
  // are converged, bound contacts whose velocity pulls them off their bound are freed, and it
  // repeats. Along a nearly blocked mode the step is huge and is cut where the first contact
  // gives way, which is what the solution does.
  struct Limits {
    double lo, hi;  // bounds of x
    double c;       // start of the curved (bounce) part, when open
    bool open;      // hi is an asymptote of the curved part, not a bound
  };
  Limits limits(std::size_t k) const {
    const ContactHot& h = hot[k];
    const double H = h.hold;
    if (h.prior == 0) return {-H, H, H, false};
    const double d = dyn[k], U = h.prior * ust[k], wk = w(k);
    // A curved part narrower than the round-off of the forces is a bound.
    if (U > 0 && U / wk > 1e-15 * (H + d)) return {-d, H, H - U / wk, true};
    return {-d, H, H, false};
  }
  static int dir(std::int8_t prior) { return prior == 0 ? 1 : prior; }
  // phi'(x) and phi''(x): zero but on the curved part.
  void curve(std::size_t k, const Limits& l, double x, double& d1, double& d2) const {
    d1 = d2 = 0;
    if (!l.open || x <= l.c) return;
    const ContactHot& h = hot[k];
    const double d = dyn[k], U = h.prior * ust[k], H = h.hold, wk = w(k);
    const double r = U / (H - x);
    d1 = (x + d) * (r - wk);
    d2 = r * (H + d) / (H - x) - wk;
  }

  // W over all contacts of the kick, its values made on the first exact solve of a kick, in the
  // pattern kept on the contacts (PolishPattern). Rows of contacts that are not free become
  // identity rows when it is factorised.
  PolishPattern* pat = nullptr;
  std::vector<double> wbase;  // the values of W in the pattern's storage order

  // W_cd = sum over shared particles of sign_c sign_d mobility (t_c . t_d); a particle that
  // does not move (mobility 0) adds zeros.
  void build_matrix() {
    if (!c.polish_pattern) c.polish_pattern = std::make_shared<PolishPattern>();
    pat = c.polish_pattern.get();
    if (!pat->matches(c)) pat->make(c);
    const std::size_t n = c.size();
    const int* outer = pat->w.outerIndexPtr();
    const int* inner = pat->w.innerIndexPtr();
    wbase.resize(static_cast<std::size_t>(pat->w.nonZeros()));
    for (std::size_t a = 0; a < n; ++a) {
      const Index ia = c.i[a], ja = c.j[a];
      for (int e = outer[a]; e < outer[a + 1]; ++e) {
        const auto k = static_cast<std::size_t>(inner[e]);
        const Index ik = c.i[k], jk = c.j[k];
        const double dot = c.tx[a] * c.tx[k] + c.ty[a] * c.ty[k];
        // The particles they share (two when they join the same pair), the lower index first.
        Index q1 = ja == jk || ja == ik ? ja : no_particle;
        Index q2 = ia != no_particle && (ia == jk || ia == ik) ? ia : no_particle;
        if (q1 == no_particle || (q2 != no_particle && q2 < q1)) std::swap(q1, q2);
        auto term = [&](Index q) {
          const double sa = q == ja ? 1.0 : -1.0, sk = q == jk ? 1.0 : -1.0;
          return sa * sk * body[q].mob * dot;
        };
        double v = term(q1);
        if (q2 != no_particle) v += term(q2);
        wbase[static_cast<std::size_t>(e)] = v;
      }
    }
  }

  // The Newton step: (W_FF + phi''_F + eps) df_F = rhs_F on the free set F, df = 0 off it.
  // A factorisation K0 = P^T L D L^T P of that matrix for an earlier free set V (P: K0's rows in a
  // fill-reducing order, perm) is kept (through
  // the passes of the kick too), and the step for the present set comes from it by a Schur
  // complement, as in active-set QP solvers: contacts of V no longer free or whose curvature
  // changed are held at df = 0 by multipliers (set R), free contacts that K0 does not represent
  // are extra unknowns (set A):  K0 x + E_R m + B y = b0,  E_R^T x = 0,  B^T x + C y = b_A,  with
  // B = W_{V,A}, C = W_AA + phi''_A + eps. With G = [E_R B] and lambda = [m y]:
  //   (G^T K0^-1 G - diag(0, C)) lambda = G^T K0^-1 b0 - [0 b_A],  x = K0^-1 (b0 - G lambda),
  // and g^T K0^-1 h = (L^-1 P g)^T D^-1 (L^-1 P h): each column of G needs only L^-1 P g, which is
  // sparse (the elimination tree's paths from g's rows), made once while K0 is kept (a Member),
  // so a step costs one solve with K0 whatever the size of R and A. K0 is refactorised when R and
  // A grow large. Curved contacts, whose curvature changes every step, are kept out of K0 when
  // they are few.
  static constexpr std::size_t max_schur = 64;
  static constexpr std::size_t max_members = 4 * max_schur;
  std::vector<std::int8_t> in_k0;         // row of V
  std::vector<double> d2_k0;              // its curvature in K0
  bool have_k0 = false, refactor = false, used_schur = false;
  bool refactored = false;  // the last step's K0 was made for it
  double eps_k0 = 0;
  struct Member {
    bool extra;                // of A (G's column B_k), else of R (e_k)
    int k;
    std::vector<int> idx;      // L^-1 P g: rows (in K0's order) and values
    std::vector<double> val;
  };
  std::vector<Member> members;
  std::vector<int> member_r, member_a;    // per contact: its Member of R / of A, or -1
  Eigen::MatrixXd gram;                   // g_p^T K0^-1 g_q between Members
  // K0 (V's rows and columns alone), with Eigen::Index indices: then the factorisation in the
  // given order reads it in place (with int, Eigen copies it twice to order it naturally)
  Eigen::SparseMatrix<double, Eigen::ColMajor, Eigen::Index> k0;
  // its factorisation, in the order of K0's rows
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double, Eigen::ColMajor, Eigen::Index>, Eigen::Upper,
                        Eigen::NaturalOrdering<Eigen::Index>> ldlt;
  std::vector<std::int32_t> k0_order, order_next;  // V's contacts in K0's row order
  std::vector<Eigen::Index> col_r;  // a column of K0 while it is made
  std::vector<double> col_v;
  std::size_t order_drift = 0;  // contacts that joined or left V since it was ordered afresh
  double fresh_fill = 0;        // L's entries a row then
  std::size_t k0_size = 0;
  std::vector<int> parent, perm;          // L's elimination tree; K0's row of each contact (-1
                                          // off V)
  std::vector<int> tag, reach, R, A;
  std::vector<double> dense, inv_d;
  int stamp = 0;
  Eigen::VectorXd t, lambda, sr, df;  // df: the Newton step
  Eigen::MatrixXd S;
  std::vector<int> gi, slot, pos;  // pos: per contact, its place in A, else -1 (kept so)
  std::vector<double> gv;
  std::vector<Limits> lim;  // polish's: each contact's limits

  // y = L^-1 P g for g with rows `rows`, values `vals` (L unit lower, columns' rows ascending):
  // the rows reachable from g's through the elimination tree, in ascending order (topological).
  void sparse_forward(const std::vector<int>& rows, const std::vector<double>& vals, Member& out) {
    out.idx.clear();
    out.val.clear();
    if (k0_size == 0) return;  // (K0 empty: every free contact curved and in the Schur set; no L)
    const auto& L = ldlt.matrixL().nestedExpression();
    const Eigen::Index* Lp = L.outerIndexPtr();
    const Eigen::Index* Li = L.innerIndexPtr();
    const double* Lx = L.valuePtr();
    ++stamp;
    reach.clear();
    for (std::size_t q = 0; q < rows.size(); ++q) {
      for (int r = perm[rows[q]]; r >= 0 && tag[r] != stamp; r = parent[r]) {
        tag[r] = stamp;
        reach.push_back(r);
      }
      dense[perm[rows[q]]] += vals[q];
    }
    std::sort(reach.begin(), reach.end());
    for (int r : reach) {
      const double x = dense[r];
      if (x != 0)
        for (int e = Lp[r]; e < Lp[r + 1]; ++e) dense[Li[e]] -= Lx[e] * x;
    }
    out.idx = reach;
    out.val.resize(reach.size());
    for (std::size_t q = 0; q < reach.size(); ++q) {
      out.val[q] = dense[reach[q]];
      dense[reach[q]] = 0;
    }
  }

  // The Member of contact k in R (extra false) or A, made with its products with the others.
  int member_of(bool extra, int k) {
    int& slot = extra ? member_a[k] : member_r[k];
    if (slot >= 0) return slot;
    gi.clear();
    gv.clear();
    if (extra) {
      for (int e = pat->w.outerIndexPtr()[k]; e < pat->w.outerIndexPtr()[k + 1]; ++e) {
        const int q = pat->w.innerIndexPtr()[e];
        if (in_k0[q]) { gi.push_back(q); gv.push_back(wbase[e]); }
      }
    } else {
      gi.push_back(k);
      gv.push_back(1.0);
    }
    const auto p = static_cast<int>(members.size());
    members.push_back({extra, k, {}, {}});
    Member& m = members.back();
    sparse_forward(gi, gv, m);
    for (std::size_t q = 0; q < m.idx.size(); ++q) dense[m.idx[q]] = m.val[q] * inv_d[m.idx[q]];
    for (int o = 0; o <= p; ++o) {
      const Member& other = members[o];
      double sum = 0;
      for (std::size_t q = 0; q < other.idx.size(); ++q) sum += dense[other.idx[q]] * other.val[q];
      gram(p, o) = gram(o, p) = sum;
    }
    for (int r : m.idx) dense[r] = 0;
    slot = p;
    return p;
  }

  bool newton_step(const std::vector<std::int8_t>& role, const std::vector<double>& d2,
                   const Eigen::VectorXd& rhs, double eps) {
    const std::size_t n = c.size();
    const auto size = static_cast<Eigen::Index>(n);
    auto same = [&](std::size_t k) { return in_k0[k] && role[k] == 0 && d2[k] == d2_k0[k]; };
    auto sets = [&] {  // (each ascending)
      R.clear();
      A.clear();
      if (have_k0)
        for (const std::int32_t k : k0_list)
          if (!same(static_cast<std::size_t>(k))) R.push_back(k);
      for (const std::int32_t k : free_list)
        if (!(have_k0 && same(static_cast<std::size_t>(k)))) A.push_back(k);
    };
    sets();
    refactored = false;
    std::size_t fresh = 0;  // Members still to make
    if (have_k0) {
      for (int k : R) fresh += member_r[k] < 0;
      for (int k : A) fresh += member_a[k] < 0;
    }
    if (!have_k0 || refactor || eps != eps_k0 || R.size() + A.size() > max_schur ||
        members.size() + fresh > max_members) {
      std::size_t curved = 0;
      for (const std::int32_t k : free_list) curved += d2[static_cast<std::size_t>(k)] != 0;
      in_k0.assign(n, 0);
      d2_k0.assign(n, 0.0);
      k0_list.clear();
      for (const std::int32_t fk : free_list) {
        const auto k = static_cast<std::size_t>(fk);
        if (d2[k] == 0 || 2 * curved > max_schur) {
          in_k0[k] = 1;
          d2_k0[k] = d2[k];
          k0_list.push_back(fk);
        }
      }
      // K0 over V alone, with a pattern and fill-reducing order of its own: the rows of the
      // other contacts, identity rows in W's pattern, would keep all of W's fill (a collapsing
      // column of 9,600 particles: 10,400 of 19,900 contacts free).
      const int* inner = pat->w.innerIndexPtr();
      const int* outer = pat->w.outerIndexPtr();
      // K0 with its rows in the order of `rows` (perm: each contact's row; a column's entries
      // put in ascending order by insertion, a column holding a few).
      auto build_k0 = [&](const std::vector<std::int32_t>& rows) {
        perm.assign(n, -1);
        int n0 = 0;
        std::size_t nnz = 0;
        for (const std::int32_t fk : rows) {
          const auto k = static_cast<std::size_t>(fk);
          perm[k] = n0++;
          for (int e = outer[k]; e < outer[k + 1]; ++e) nnz += in_k0[static_cast<std::size_t>(inner[e])];
        }
        k0.resize(n0, n0);
        k0.resizeNonZeros(static_cast<Eigen::Index>(nnz));
        Eigen::Index* ko = k0.outerIndexPtr();
        Eigen::Index* ki = k0.innerIndexPtr();
        double* kv = k0.valuePtr();
        Eigen::Index at = 0;
        ko[0] = 0;
        for (const std::int32_t fk : rows) {
          const auto k = static_cast<std::size_t>(fk);
          // Into a scratch column without a branch on the row's membership (half of W's rows are
          // out of V, in no pattern a predictor learns), then ascending (a column holds a few).
          const int deg = outer[k + 1] - outer[k];
          if (col_r.size() < static_cast<std::size_t>(deg)) {
            col_r.resize(static_cast<std::size_t>(deg));
            col_v.resize(static_cast<std::size_t>(deg));
          }
          Eigen::Index* __restrict cr = col_r.data();
          double* __restrict cv = col_v.data();
          int m = 0;
          for (int e = outer[k]; e < outer[k + 1]; ++e) {
            const int r = perm[static_cast<std::size_t>(inner[e])];
            cr[m] = r;
            cv[m] = wbase[static_cast<std::size_t>(e)];
            m += r >= 0;
          }
          for (int q = 1; q < m; ++q) {
            const Eigen::Index r = cr[q];
            const double v = cv[q];
            int to = q;
            for (; to > 0 && cr[to - 1] > r; --to) {
              cr[to] = cr[to - 1];
              cv[to] = cv[to - 1];
            }
            cr[to] = r;
            cv[to] = v;
          }
          cv[std::lower_bound(cr, cr + m, static_cast<Eigen::Index>(perm[k])) - cr] += d2_k0[k] + eps;
          std::copy(cr, cr + m, ki + at);
          std::copy(cv, cv + m, kv + at);
          at += m;
          ko[perm[k] + 1] = at;
        }
        return n0;
      };
      // The fill-reducing order: the last one's for the contacts still in V, the new ones after
      // them, while the contacts changed since V was last ordered afresh (AMD) are at most an
      // eighth of V and L's fill stays within 1.3 times that ordering's. A collapsing column of
      // 9,600 particles refactorises 13 times a kick, each V a few dozen contacts from the last:
      // ordering each afresh took more than the factorisations (40 steps from step 800: exact
      // solves 9.7 -> 6.7 s). Within one solve: a resumed run orders as the uninterrupted one.
      std::size_t changed = 0;
      if (!k0_order.empty()) {
        order_next.clear();
        for (const std::int32_t k : k0_order) {
          if (in_k0[static_cast<std::size_t>(k)]) order_next.push_back(k);
          else ++changed;
          in_k0[static_cast<std::size_t>(k)] |= 2;  // (listed: the bit cleared below)
        }
        for (const std::int32_t k : k0_list)
          if (!(in_k0[static_cast<std::size_t>(k)] & 2)) {
            order_next.push_back(k);
            ++changed;
          }
        for (const std::int32_t k : k0_order) in_k0[static_cast<std::size_t>(k)] &= 1;
      }
      const bool fresh = k0_order.empty() || 8 * (order_drift + changed) > k0_list.size();
      int n0;
      if (fresh) {
        n0 = build_k0(k0_list);
        Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, Eigen::Index> pinv;
        if (n0 > 0) {
          Eigen::AMDOrdering<Eigen::Index> amd;
          amd(k0, pinv);
        }
        order_next.resize(k0_list.size());
        for (std::size_t r = 0; r < k0_list.size(); ++r)
          order_next[r] = pinv.size() > 0 ? k0_list[static_cast<std::size_t>(pinv.indices()[static_cast<Eigen::Index>(r)])] : k0_list[r];
        order_drift = 0;
      } else {
        order_drift += changed;
      }
      std::swap(k0_order, order_next);
      n0 = build_k0(k0_order);
      have_k0 = false;
      if (n0 > 0) {
        ldlt.compute(k0);
        if (ldlt.info() != Eigen::Success) return false;
        const double fill = static_cast<double>(ldlt.matrixL().nestedExpression().nonZeros()) / n0;
        if (fresh) fresh_fill = fill;
        else if (fill > 1.3 * fresh_fill) order_drift = k0_list.size();  // (afresh the next time)
      }
      have_k0 = true;
      refactor = false;
      refactored = true;
      eps_k0 = eps;
      k0_size = static_cast<std::size_t>(n0);
      // The elimination tree (the first row below the diagonal of each column of L) and D^-1.
      parent.assign(k0_size, -1);
      inv_d.resize(k0_size);
      if (n0 > 0) {
        const auto& L = ldlt.matrixL().nestedExpression();
        for (std::size_t r = 0; r < k0_size; ++r)
          parent[r] = L.outerIndexPtr()[r] < L.outerIndexPtr()[r + 1] ? static_cast<int>(L.innerIndexPtr()[L.outerIndexPtr()[r]]) : -1;
        const Eigen::VectorXd D = ldlt.vectorD();  // (a copy: taken once)
        for (std::size_t r = 0; r < k0_size; ++r) inv_d[r] = 1.0 / D[static_cast<Eigen::Index>(r)];
      }
      tag.assign(k0_size, 0);
      stamp = 0;
      dense.assign(k0_size, 0.0);
      members.clear();
      member_r.assign(n, -1);
      member_a.assign(n, -1);
      pos.assign(n, -1);
      gram.resize(static_cast<Eigen::Index>(max_members), static_cast<Eigen::Index>(max_members));
      sets();
    }
    // t = L^-1 P b0
    const auto size0 = static_cast<Eigen::Index>(k0_size);
    t.setZero(size0);
    for (const std::int32_t fk : k0_list) {
      const auto k = static_cast<std::size_t>(fk);
      if (same(k)) t[perm[k]] = rhs[k];
    }
    if (size0 > 0) ldlt.matrixL().solveInPlace(t);
    const std::size_t nr = R.size(), na = A.size(), m = nr + na;
    used_schur = m > 0;
    if (m > 0) {
      slot.resize(m);
      for (std::size_t i = 0; i < nr; ++i) slot[i] = member_of(false, R[i]);
      for (std::size_t i = 0; i < na; ++i) slot[nr + i] = member_of(true, A[i]);
      for (std::size_t q = 0; q < na; ++q) pos[A[q]] = static_cast<int>(q);  // (reset below)
      const auto ms = static_cast<Eigen::Index>(m);
      S.resize(ms, ms);
      sr.resize(ms);
      for (std::size_t i = 0; i < m; ++i) {
        for (std::size_t j = 0; j < m; ++j) S(i, j) = gram(slot[i], slot[j]);
        const Member& g = members[slot[i]];
        double sum = 0;
        for (std::size_t q = 0; q < g.idx.size(); ++q) sum += g.val[q] * inv_d[g.idx[q]] * t[g.idx[q]];
        sr[i] = sum;
      }
      for (std::size_t i = 0; i < na; ++i) {
        const int a = A[i];
        for (int e = pat->w.outerIndexPtr()[a]; e < pat->w.outerIndexPtr()[a + 1]; ++e) {
          const int q = pos[pat->w.innerIndexPtr()[e]];
          if (q >= 0) S(nr + i, nr + q) -= wbase[e];
        }
        S(nr + i, nr + i) -= d2[a] + eps;
        sr[nr + i] -= rhs[a];
      }
      for (int a : A) pos[a] = -1;
      lambda = Eigen::FullPivLU<Eigen::Ref<Eigen::MatrixXd>>(S).solve(sr);  // (in place)
      if (!lambda.allFinite()) { refactor = true; return false; }
      for (std::size_t i = 0; i < m; ++i) {
        const Member& g = members[slot[i]];
        for (std::size_t q = 0; q < g.idx.size(); ++q) t[g.idx[q]] -= lambda[i] * g.val[q];
      }
    }
    // x = P^-1 L^-T D^-1 t
    for (Eigen::Index r = 0; r < size0; ++r) t[r] *= inv_d[r];
    if (size0 > 0) ldlt.matrixU().solveInPlace(t);
    df.setZero(size);  // (zero off the free contacts)
    for (const std::int32_t fk : k0_list) {
      const auto k = static_cast<std::size_t>(fk);
      if (role[k] == 0) df[fk] = t[perm[k]];
    }
    for (std::size_t i = 0; i < na; ++i) df[A[i]] = lambda[nr + i];
    return df.allFinite();
  }

  // When contact k meets a bound of its own along the step df from the present forces (in
  // steps; infinity when it moves towards none, or towards an asymptote).
  double time_to_bound(std::size_t k) const {
    const Limits& l = lim[k];
    const int s = dir(hot[k].prior);
    const double x = s * force[k], dx = s * df[k];
    if (dx < 0) return (l.lo - x) / dx;
    if (dx > 0 && !l.open) return (l.hi - x) / dx;
    return std::numeric_limits<double>::infinity();
  }
  std::vector<double> pin_time;
  std::vector<std::pair<double, std::int32_t>> breaks;
  std::vector<std::int32_t> free_list;  // polish's: the contacts of role 0, ascending
  std::vector<std::int32_t> k0_list;    // the contacts of K0 (in_k0), ascending
  // The projected path of the Newton step df from the present forces, x(t) = P[x + t dx] on the
  // free contacts (x = s f, dx = s df), up to t_end: the smallest t at which Phi's quadratic
  // model (W + phi'' + eps, gradient -rhs) stops falling along it, walking its breakpoints in
  // order (where a contact meets its bound and leaves the direction), as for the Cauchy point of
  // box-constrained quadratic programs. pin_time[k]: when contact k met its bound (infinity: it
  // did not). The model's slope and curvature are updated at each breakpoint from the column of
  // W of its contact alone.
  double cauchy_walk(const std::vector<double>& d2,
                     const Eigen::VectorXd& rhs, double eps, double t_end) {
    const std::size_t n = c.size();
    const int* outer = pat->w.outerIndexPtr();
    const int* inner = pat->w.innerIndexPtr();
    const double inf = std::numeric_limits<double>::infinity();
    pin_time.assign(n, inf);
    breaks.clear();
    double slope = 0, curve = 0;  // along dx: the model's first and second derivative
    for (const std::int32_t fk : free_list) {
      const auto k = static_cast<std::size_t>(fk);
      if (df[k] == 0) continue;
      const double t = time_to_bound(k);
      if (t < t_end) breaks.emplace_back(std::max(t, 0.0), static_cast<std::int32_t>(k));
      slope -= rhs[static_cast<Eigen::Index>(k)] * df[k];
      // (W df)_k over the free contacts: df is zero off them (no test of each one's role, a
      // branch no predictor learns)
      double wd = 0;
      for (int e = outer[k]; e < outer[k + 1]; ++e) wd += wbase[static_cast<std::size_t>(e)] * df[inner[e]];
      curve += df[k] * wd + (d2[k] + eps) * df[k] * df[k];
    }
    std::sort(breaks.begin(), breaks.end());
    double t = 0;
    for (const auto& [tb, b] : breaks) {
      if (slope >= 0) return t;
      if (curve > 0 && -slope / curve < tb - t) return t - slope / curve;
      slope += (tb - t) * curve;
      t = tb;
      // b leaves the direction: its part of the slope (its gradient at the present point) and of
      // the curvature go.
      const auto k = static_cast<std::size_t>(b);
      double hz = 0, hp = 0;
      for (int e = outer[k]; e < outer[k + 1]; ++e) {
        const auto q = static_cast<std::size_t>(inner[e]);
        const double wq = wbase[static_cast<std::size_t>(e)] * df[q];  // (zero off the free set)
        hz += wq * std::min(t, pin_time[q]);
        if (pin_time[q] == inf) hp += wq;
      }
      const double dk = df[k], diag = d2[k] + eps;
      hz += diag * dk * t;
      hp += diag * dk;
      slope -= dk * (-rhs[static_cast<Eigen::Index>(k)] + hz);
      curve += dk * dk * (w(k) + diag) - 2 * dk * hp;
      pin_time[k] = t;
    }
    if (slope >= 0) return t;
    if (curve > 0) return std::min(t_end, t - slope / curve);
    return t_end;
  }

  // Contact k's role in the exact solve from its present force: 2 out of the problem (no
  // mobility, or an empty box), -1 / +1 on the lower / upper bound of x, 0 free; x_new: x = s f
  // put exactly on that bound (or off an asymptote it reached by round-off).
  std::int8_t role_of(std::size_t k, double& x_new) const {
    x_new = dir(hot[k].prior) * force[k];
    if (w(k) <= 0) return 2;
    const Limits l = limits(k);
    if (!(l.hi > l.lo)) return 2;
    const double near = 1e-12 * std::max(std::abs(l.lo), std::abs(l.hi));
    if (x_new <= l.lo + near) {
      x_new = l.lo;
      return -1;
    }
    if (!l.open && x_new >= l.hi - near) {
      x_new = l.hi;
      return 1;
    }
    if (l.open && x_new >= l.hi) x_new = 0.5 * (l.c + l.hi);
    return 0;
  }
  // The contacts the exact solve would take as free.
  std::size_t count_free() const {
    std::size_t nfree = 0;
    double x;
    for (std::size_t k = 0; k < c.size(); ++k) nfree += role_of(k, x) == 0;
    return nfree;
  }

  // The active-set method from the present forces; true when every contact is then a fixed point
  // of its local rule within the tolerance (worst: the largest residual). Every step lowers Phi,
  // so what it did is kept even when it does not finish.
  bool polish(const FrictionParams& p, double& worst) {
    const std::size_t n = c.size();
    // role: 0 free, -1 / +1 on the lower / upper bound of x, 2 out of the problem
    std::vector<std::int8_t> role(n, 2);
    std::size_t nfree = 0;
    double diag = 0;
    for (std::size_t k = 0; k < n; ++k) {
      double x_new;
      role[k] = role_of(k, x_new);
      if (role[k] == 2) continue;
      diag = std::max(diag, w(k));
      nfree += role[k] == 0;
      const int s = dir(hot[k].prior);
      const double x = s * force[k];
      if (x_new != x) {
        apply(k, s * x_new - force[k]);
        force[k] = s * x_new;
      }
    }
    if (nfree > p.polish_max) return false;
    if (!pat) build_matrix();
    // The free contacts in ascending order (the loops of every step run over them alone: over
    // all contacts, testing each role, they were most of a step's time).
    auto list_free = [&] {
      free_list.clear();
      for (std::size_t k = 0; k < n; ++k)
        if (role[k] == 0) free_list.push_back(static_cast<std::int32_t>(k));
    };
    auto drop_bound = [&] {  // (the order kept)
      std::size_t at = 0;
      for (const std::int32_t k : free_list)
        if (role[static_cast<std::size_t>(k)] == 0) free_list[at++] = k;
      free_list.resize(at);
    };
    list_free();
    // The shift keeps round-off in W's null space (redundant contacts) from growing.
    const double eps = 1e-10 * diag;
    const double target = 0.25 * p.tolerance;
    // The limits are fixed through the call (the holds, u_start and priors are).
    lim.resize(n);
    for (std::size_t k = 0; k < n; ++k)
      if (role[k] != 2) lim[k] = limits(k);
    Eigen::VectorXd rhs(static_cast<Eigen::Index>(n));
    std::vector<double> d2(n, 0.0);
    bool done = false, full_step = false;
    double last_gmax = 0, best_gmax = std::numeric_limits<double>::infinity();  // (best: since the last freeing)
    int stalls = 0, idle = 0, futile = 0;
    bool just_freed = false;
    std::size_t free_before = 0;  // free contacts before the last freeing
    for (int it = 0; it < 200 && !done; ++it) {
      // The gradient of Phi on the free contacts.
      // (rhs and d2 are read on the free contacts alone)
      double gmax = 0;
      for (const std::int32_t fk : free_list) {
        const auto k = static_cast<std::size_t>(fk);
        const int s = dir(hot[k].prior);
        double d1;
        curve(k, lim[k], s * force[k], d1, d2[k]);
        const double g = rel_u(k) + s * d1;
        rhs[k] = -g;
        gmax = std::max(gmax, std::abs(g));
      }
      // A full step that did not halve the gradient: the Schur complement lost accuracy (then
      // factorise afresh), or round-off is reached (also when K0 was just made for it: curved
      // contacts kept out of K0 then refactorised it at every step until the iterations ran out).
      if (full_step && gmax > 0.5 * last_gmax && gmax > target) {
        if (used_schur && !refactored) refactor = true;
        else if (++stalls >= 3) break;
      }
      full_step = false;
      last_gmax = gmax;
      if (gmax <= target) {
        // Bound contacts whose velocity pulls them off their bound are freed.
        bool freed = false;
        for (std::size_t k = 0; k < n; ++k) {
          if (role[k] != -1 && role[k] != 1) continue;
          const double pull = role[k] * dir(hot[k].prior) * rel_u(k);  // -dPhi/dx, inwards
          if (pull > target) {
            role[k] = 0;
            freed = true;
          }
        }
        free_before = free_list.size();
        best_gmax = std::numeric_limits<double>::infinity();
        if (!freed) done = true;
        else list_free();
        just_freed = freed;
        continue;
      }
      // No new lowest largest gradient in 50 iterations since the last freeing (steps of length
      // zero, the same contacts pinned and freed again): the iterations left mostly end the same
      // way. A heuristic (the largest gradient may rise while Phi falls), but giving up is safe:
      // the sweeps go on and the exact solve is tried again after them. (Counting only an
      // unchanged gradient as no progress: the column's 60 steps from 600, 700, 800 took 37.5 s
      // against 33.9 s; after 25 iterations, examples/gouge.toml took 6.9 s against 5.3 s, the
      // column alike.)
      if (gmax < best_gmax) {
        best_gmax = gmax;
        idle = 0;
      } else if (++idle >= 50) {
        break;
      }
      if (!newton_step(role, d2, rhs, eps)) return false;
      // Contacts freed on their bound that the step pushes out again go back on it, together,
      // and the step is solved again without them (freeing several at once may overshoot).
      bool rebound = false;
      for (const std::int32_t fk : free_list) {
        const auto k = static_cast<std::size_t>(fk);
        const Limits& l = lim[k];
        const int s = dir(hot[k].prior);
        const double x = s * force[k], dx = s * df[k];
        if (dx < 0 && x <= l.lo) { role[k] = -1; rebound = true; }
        if (dx > 0 && !l.open && x >= l.hi) { role[k] = 1; rebound = true; }
      }
      if (rebound) {
        // The step after a freeing pushed every freed contact back (round-off in W's null space
        // gives a redundant contact's step either sign): three times, and the cycle is all
        // that is left. (Some freed contacts staying free is progress.)
        drop_bound();
        if (just_freed && free_list.size() <= free_before && ++futile >= 3) break;
        just_freed = false;
        continue;
      }
      just_freed = false;
      // The step stops where a contact enters its curved part (the Hessian changes) and halfway
      // to an asymptote; before that, it walks the projected path: each contact that meets a
      // bound is held there (from now on) and the others go on while Phi's quadratic model still
      // falls along the path (cauchy_walk): several a step where one at a time took a hundred
      // steps (a collapsing column of 9,600 particles: about a tenth fewer).
      double alpha = 1.0, first_bound = std::numeric_limits<double>::infinity();
      std::size_t bend = n;
      for (const std::int32_t fk : free_list) {
        const auto k = static_cast<std::size_t>(fk);
        if (df[k] == 0) continue;
        first_bound = std::min(first_bound, time_to_bound(k));
        const Limits& l = lim[k];
        const int s = dir(hot[k].prior);
        const double x = s * force[k], dx = s * df[k];
        if (dx > 0 && l.open) {
          if (x <= l.c && x + alpha * dx > l.c) { alpha = (l.c - x) / dx; bend = k; }
          if (x + alpha * dx > 0.5 * (x + l.hi)) { alpha = 0.5 * (l.hi - x) / dx; bend = n; }
        }
      }
      alpha = std::max(alpha, 0.0);
      const bool walked = first_bound <= alpha;  // (a bound met at alpha itself: onto it exactly)
      if (walked) {
        const double reached = cauchy_walk(d2, rhs, eps, alpha);
        if (reached < alpha) bend = n;
        alpha = reached;
      }
      full_step = alpha == 1.0 && !walked;
      for (const std::int32_t fk : free_list) {
        const auto k = static_cast<std::size_t>(fk);
        double step = alpha * df[k];
        if (walked && pin_time[k] <= alpha) {  // exactly onto the bound it met
          const Limits& l = lim[k];
          const int side = dir(hot[k].prior) * df[k] < 0 ? -1 : 1;
          step = dir(hot[k].prior) * (side < 0 ? l.lo : l.hi) - force[k];
          role[k] = static_cast<std::int8_t>(side);
        }
        if (k == bend) {  // just into the curved part, which the next step then sees
          const Limits& l = lim[k];
          step = dir(hot[k].prior) * std::nextafter(l.c, l.hi) - force[k];
        }
        if (step != 0) {
          apply(k, step);
          force[k] += step;
        }
      }
      if (walked) drop_bound();
    }
    if (!done) return false;
    worst = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double wk = w(k);
      if (wk <= 0) continue;
      const double u_excl = rel_u(k) - wk * force[k];
      worst = std::max(worst, std::abs(local_force(k, u_excl) - force[k]) * wk);
    }
    return worst <= p.tolerance;
  }

  // The end states and heat; returns the largest local-rule residual (the velocity change a
  // sweep would still make at any contact), which certifies the solve: a sweep's changes bound
  // its contacts' residuals only before the later contacts of the same sweep move them.
  // With `release`, holding contacts pushed to mu_s N give way in the same pass (from now on they
  // slip with mu_d N: start, bounce), and `released` tells whether any did: the solve then goes
  // on, and these states are overwritten by the next classification. A separate pass for the
  // releases cost as much as this one.
  double classify(double h, FrictionStats& st, bool release, bool& released) {
    // Local pointers, the outputs restrict: a store of an int8 may alias anything, and the
    // compiler would reload every array after each one. The arithmetic is that of rel_u,
    // local_force and stop_fraction.
    const std::size_t n = c.size();
    // Each contact alone, on the threads (counts are integers and worst a maximum: no order).
    std::int64_t counts[contact_state_count] = {0, 0, 0, 0, 0};
    double worst = 0;
    bool gave = false;
    [[maybe_unused]] const int nt = threads();
    auto range = [this, h, release](std::size_t k0, std::size_t k1, double& worst_out, std::int64_t* counts,
                                    bool& gave_out) {
      ContactHot* __restrict hc = hot;
      const BodyHot* __restrict bd = body;
      double* __restrict fc = force;
      const double* __restrict dn = dyn;
      const double* __restrict us0 = ust;
      const std::uint16_t* __restrict kd = c.kind.data();
      const FrictionKind* __restrict kt = c.kinds.data();
      double* __restrict u_end = c.u_end.data();
      double* __restrict heat_out = c.heat.data();
      ContactState* __restrict state_out = c.state.data();
      std::int8_t* __restrict next_out = c.next_prior.data();
      std::uint8_t* __restrict mark = c.scratch_mark.empty() ? nullptr : c.scratch_mark.data();
      // The worst residual, the release flag and the counts in registers: kept through the
      // references, each contact's update waited on the store of the one before.
      double worst = worst_out;
      bool gave = gave_out;
      std::int64_t n_stick = 0, n_slip = 0, n_start = 0, n_stop = 0, n_bounce = 0;
      // (Walls false: a stretch of pair contacts, whose visits need not ask; as in visit)
      auto each = [&]<bool Walls>(std::size_t k) {
        ContactHot& hk = hc[k];
        const Index a = hk.a;
        const bool pair = !Walls || a != no_particle;
        const BodyHot& B = bd[hk.b];
        const double wk = own_w<Walls>(bd, hk), inv_w = inverse_w(wk);
        double u = B.vx * hk.tx + B.vy * hk.ty;  // (- 0 for a pair: the same bits)
        if (pair) u -= bd[a].vx * hk.tx + bd[a].vy * hk.ty;
        else u -= kt[kd[k]].other_u;
        const double f = fc[k], dyn = dn[k], H = hk.hold;
        const int s = hk.prior;
        u_end[k] = u;
        ContactState state;
        double heat = 0;
        std::int8_t next;
        if (wk <= 0) {  // both sides imposed: friction cannot change the motion, it only heats
          const double fd = u > 0 ? -dyn : (u < 0 ? dyn : 0.0);
          fc[k] = fd;
          state = u == 0 ? ContactState::stick : ContactState::slip;
          heat = h * dyn * std::abs(u);
          next = static_cast<std::int8_t>(u > 0 ? 1 : (u < 0 ? -1 : 0));
        } else if (s == 0) {
          worst = std::max(worst, std::abs(std::clamp(f - u * inv_w, -H, H) - f) * wk);
          if (std::abs(f) < at_bound * H || H == 0) {
            state = ContactState::stick;  // held: no slip, no heat (a rotating contact frame is not slip)
            next = 0;
          } else {
            state = ContactState::start;
            heat = std::max(0.0, -0.5 * h * f * u);
            next = static_cast<std::int8_t>(f > 0 ? -1 : 1);
          }
        } else {
          const double u_excl = u - wk * f;
          // stop_fraction: where the line of u under dynamic friction crosses zero
          const double line_end = u_excl - wk * dyn * s;
          double theta = 1.0;
          const double ust = us0[k];
          if (s * line_end < 0) theta = s * ust > 0 ? ust / (ust - line_end) : 0.0;
          const double f0 = -theta * dyn * s, span = (1.0 - theta) * H;
          worst = std::max(worst, std::abs(std::clamp(-u_excl * inv_w, f0 - span, f0 + span) - f) * wk);
          const double us = std::max(0.0, s * ust);
          if (theta >= at_bound) {  // stops at the very end (or not at all): a slip, not noise
            state = ContactState::slip;
            heat = 0.5 * h * dyn * (us + std::max(0.0, s * u));
            next = static_cast<std::int8_t>(s);
          } else {
            heat = 0.5 * theta * h * dyn * us;  // dynamic part of the split kick
            if (std::abs(-u_excl * inv_w - f0) < at_bound * span) {
              state = ContactState::stop;  // held after the stop instant: no heat there
              next = 0;
            } else {
              state = ContactState::bounce;  // slips the other way after the stop instant
              heat += 0.5 * (1.0 - theta) * h * dyn * std::max(0.0, -s * u);
              next = static_cast<std::int8_t>(-s);
            }
          }
        }
        state_out[k] = state;
        heat_out[k] = heat;
        next_out[k] = next;
        n_stick += state == ContactState::stick;
        n_slip += state == ContactState::slip;
        n_start += state == ContactState::start;
        n_stop += state == ContactState::stop;
        n_bounce += state == ContactState::bounce;
        // Still on its static bound (hold = mu_s N > mu_d N, so mu_s > mu_d and N > 0): it gives
        // way when the holding force it would need is outside its box. Judged on that force, not
        // on its clamped one: near theta = 1 the box is narrow and its edge moves by round-off.
        if (release && wk > 0 && H > dyn) {
          double f0, span, theta;
          const double u_excl = u - wk * f;
          box_of(hk, wk, dyn, us0[k], u_excl, f0, span, theta);
          if (span > 0 && std::abs(-u_excl * inv_w - f0) >= at_bound * span) {
            hk.hold = dyn;
            if (mark) mark[k] = 1;  // (its hold goes back to mu_s N in the next solve's restart_block)
            gave = true;
          }
        }
      };
      const ContactSchedule& S = c.schedule;
      for (std::size_t q0 = k0; q0 < k1;) {  // tile by tile (whole sum blocks), with or without walls
        const std::size_t t = q0 / S.tile, q1 = std::min(k1, (t + 1) * S.tile);
        if (S.tile_walls[t]) {
          for (std::size_t k = q0; k < q1; ++k) each.template operator()<true>(k);
        } else {
          for (std::size_t k = q0; k < q1; ++k) each.template operator()<false>(k);
        }
        q0 = q1;
      }
      worst_out = worst;
      gave_out = gave;
      const std::int64_t made[contact_state_count] = {n_stick, n_slip, n_start, n_stop, n_bounce};
      for (int q = 0; q < contact_state_count; ++q) counts[q] += made[q];
    };
    if (share) {  // this rank's contacts, then the counts, the worst and the releases over the ranks
      const FrictionShare& R = *share;
      for (std::size_t q = 0; q < R.ranges.size(); ++q)
        range(static_cast<std::size_t>(R.ranges[q].first), static_cast<std::size_t>(R.ranges[q].second), worst,
              counts, gave);
      double total[contact_state_count + 1];
      for (int q = 0; q < contact_state_count; ++q) total[q] = static_cast<double>(counts[q]);
      total[contact_state_count] = gave ? 1.0 : 0.0;
      share->sum(total, contact_state_count + 1);
      for (int q = 0; q < contact_state_count; ++q) counts[q] = static_cast<std::int64_t>(total[q]);
      gave = total[contact_state_count] > 0;
      worst = share->max(worst);
    } else if (nt > 1 && n > sum_block) {  // (no region of one thread: for_blocks)
      const std::size_t blocks = block_count(n);
#pragma omp parallel for schedule(static, 1) num_threads(nt) reduction(max : worst) \
    reduction(+ : counts[:contact_state_count]) reduction(|| : gave)
      for (std::size_t b = 0; b < blocks; ++b)
        range(b * sum_block, std::min(n, (b + 1) * sum_block), worst, counts, gave);
    } else {
      range(0, n, worst, counts, gave);
    }
    for (int q = 0; q < contact_state_count; ++q) st.counts[q] = counts[q];
    released = gave;
    return worst;
  }
};

// The first pass over contacts k0..k1 (one sum block): start velocity and prior (when start_vx
// is given), the working copy, mu_d N, the warm start clamped to the widest box this kick can
// have, and (apply) its velocity change. A function of its own so that the pointers are restrict
// (through a lambda's captures every int8 store made the compiler reload them all). True when
// some contact has mu_s > mu_d. Walls false: a stretch of pair contacts (ContactSchedule::tile_walls).
template <bool Walls>
bool start_block(std::size_t k0, std::size_t k1, const Index* __restrict ci, const Index* __restrict cj,
                 const double* __restrict tx, const double* __restrict ty, const std::uint16_t* __restrict kd,
                 const FrictionKind* __restrict kt, const double* __restrict nrm,
                 const std::int8_t* __restrict memory, const double* __restrict sx,
                 const double* __restrict sy, std::int8_t* __restrict pr, double* __restrict ust,
                 double* __restrict force, ContactHot* __restrict hc, double* __restrict dn,
                 BodyHot* __restrict bd, const std::uint8_t* __restrict seam) {
  bool rel = false;
  for (std::size_t k = k0; k < k1; ++k) {
    const Index a = ci[k], b = cj[k];
    const double t_x = tx[k], t_y = ty[k];
    double f = force[k];
    std::int8_t prior;
    const bool pair = !Walls || a != no_particle;
    if (sx) {  // (the given prior and u_start are read only when not set here)
      // (a pair's other_u is +0, and x - +0 is x for every x: a stretch of pairs reads none)
      double us = sx[b] * t_x + sy[b] * t_y - (Walls ? kt[kd[k]].other_u : 0.0);
      if (pair) us -= sx[a] * t_x + sy[a] * t_y;
      prior = memory[k];
      // A contact that has just closed slips in the direction it arrives with.
      if (prior == 0 && f == 0 && us != 0) prior = static_cast<std::int8_t>(us > 0 ? 1 : -1);
      ust[k] = us;
      pr[k] = prior;
    } else {
      prior = pr[k];
    }
    const FrictionKind& law = kt[kd[k]];
    const double mu_s = law.mu_s, mu_d = law.mu_d, n = nrm[k];
    rel |= mu_s > mu_d;
    const ContactHot made{a, b, t_x, t_y, mu_s * n, prior};
    const double wmax = std::max(mu_s, mu_d) * n;
    f = own_w<Walls>(bd, made) > 0 ? std::clamp(f, -wmax, wmax) : 0.0;
    force[k] = f;
    hc[k] = made;
    dn[k] = mu_d * n;
    if (!seam[k] && f != 0) kick_along_tangent<Walls>(bd, made, f);
  }
  return rel;
}

inline void warm_start(const ContactHot* __restrict hc, const double* __restrict force,
                       BodyHot* __restrict bd, std::int32_t k) {
  if (force[k] != 0) kick_along_tangent(bd, hc[k], force[k]);
}

// The first pass of a solve that reuses the last one's warm start (FrictionCarry::reuse) over
// contacts k0..k1: start velocity (Gather; else u_start is the last solve's u_end, the particles
// having started from its end velocities) and prior as start_block sets them. The working copies
// are the last solve's: only a contact whose prior changed or that gave way (its hold back to
// mu_s N; marked, in c.scratch_mark) is touched. The warm start is the last forces, within this
// kick's widest box already; their velocity is applied per particle. (A contact whose sides are
// both imposed keeps the force its classification set: no sweep, line or exact solve reads it,
// and the next classification sets it again.)
template <bool Gather>
void restart_block(std::size_t k0, std::size_t k1, const Index* __restrict ci, const Index* __restrict cj,
                   const double* __restrict tx, const double* __restrict ty, const std::uint16_t* __restrict kd,
                   const FrictionKind* __restrict kt, const double* __restrict nrm,
                   const std::int8_t* __restrict memory, const double* __restrict sx,
                   const double* __restrict sy, std::int8_t* __restrict pr, double* __restrict ust,
                   double* __restrict force, ContactHot* __restrict hc, const std::uint8_t* __restrict mark) {
  for (std::size_t k = k0; k < k1; ++k) {
    double us;
    if constexpr (Gather) {
      const Index a = ci[k], b = cj[k];
      const double t_x = tx[k], t_y = ty[k];
      us = sx[b] * t_x + sy[b] * t_y - kt[kd[k]].other_u;
      if (a != no_particle) us -= sx[a] * t_x + sy[a] * t_y;
      ust[k] = us;
    }
    if constexpr (!Gather) us = ust[k];
    // (without branches: which contacts are stuck is a pattern no predictor learns)
    const std::int8_t m = memory[k];
    const auto arrives = static_cast<std::int8_t>((us > 0) - (us < 0));
    const std::int8_t prior = (m == 0) & (force[k] == 0) ? arrives : m;
    if ((mark[k] | (prior != pr[k])) != 0) [[unlikely]] {
      ContactHot& h = hc[k];
      h.hold = kt[kd[k]].mu_s * nrm[k];
      h.prior = prior;
      pr[k] = prior;
    }
  }
}

// The working copies of contacts k0..k1 as the last solve's first pass made them, from the
// contacts (a state read back from a checkpoint holds no working copies): the holding bound is
// mu_s N (restart_block resets it where it gave way).
void remake_block(std::size_t k0, std::size_t k1, const Index* __restrict ci, const Index* __restrict cj,
                  const double* __restrict tx, const double* __restrict ty,
                  const std::uint16_t* __restrict kd, const FrictionKind* __restrict kt, const double* __restrict nrm,
                  const std::int8_t* __restrict pr, ContactHot* __restrict hc, double* __restrict dn) {
  for (std::size_t k = k0; k < k1; ++k) {
    const Index a = ci[k], b = cj[k];
    hc[k] = {a, b, tx[k], ty[k], kt[kd[k]].mu_s * nrm[k], pr[k]};
    dn[k] = kt[kd[k]].mu_d * nrm[k];
  }
}

}  // namespace

namespace {
// body(q0, q1) over the particles: all, in sum blocks on the threads, or under ranks those whose
// bodies this rank keeps current (FrictionShare::over_particles).
template <class Body>
void over_bodies(const FrictionShare* share, std::size_t np, Body&& body) {
  if (share) share->over_particles(np, body);
  else for_blocks(np, [&](std::size_t q0, std::size_t q1, std::size_t) { body(q0, q1); });
}
}  // namespace

FrictionStats friction_solve(FrictionContacts& c, double* vx, double* vy, const double* mobility,
                             double h, const FrictionParams& params, const double* start_vx,
                             const double* start_vy, std::size_t particles) {
  const std::size_t n = c.size();
  if (n == 0) return friction_solve_bodies(c, h, params, start_vx, start_vy, 0);
  const auto t0 = wall_seconds();
  std::size_t np = particles;
  if (np == 0)
    for (std::size_t k = 0; k < n; ++k)
      np = std::max({np, static_cast<std::size_t>(c.i[k] + 1), static_cast<std::size_t>(c.j[k] + 1)});
  c.scratch_body.resize(np);
  BodyHot* __restrict body = c.scratch_body.data();
  for_blocks(np, [&](std::size_t q0, std::size_t q1, std::size_t) {
    for (std::size_t q = q0; q < q1; ++q) body[q] = {vx[q], vy[q], mobility[q], 0.0};
  });
  const double copy_in = since(t0);
  FrictionStats st = friction_solve_bodies(c, h, params, start_vx, start_vy, np);
  const auto t1 = wall_seconds();
  for_blocks(np, [&](std::size_t q0, std::size_t q1, std::size_t) {
    for (std::size_t q = q0; q < q1; ++q) {
      vx[q] = body[q].vx;
      vy[q] = body[q].vy;
    }
  });
  st.seconds_start += copy_in;
  st.seconds_classify += since(t1);
  return st;
}

FrictionStats friction_solve_bodies(FrictionContacts& c, double h, const FrictionParams& params,
                                    const double* start_vx, const double* start_vy,
                                    std::size_t particles, FrictionCarry carry, FrictionShare* share) {
  FrictionStats st;
  const std::size_t n = c.size();
  c.state.resize(n);
  c.next_prior.resize(n);
  c.heat.resize(n);
  c.u_end.resize(n);
  if (n == 0) return st;
  if (c.scratch_body.size() < particles)
    throw std::logic_error("friction_solve_bodies: fewer bodies than particles");
  auto t_part = wall_seconds();
  const std::size_t np = particles;
  c.scratch_hot.resize(n);
  c.scratch_dyn.resize(n);
  c.scratch_seen.resize(n);
  // The last solve's warm start is reused when it kept its carry on these contacts and every
  // particle's mobility is that of the last solve, to the bit; u_start is then the last u_end
  // when every particle starts from its end velocity there (else it is gathered).
  BodyHot* bd = c.scratch_body.data();
  FrictionContacts::Carry* cy = nullptr;
  bool reuse = carry.reuse && c.carry_kept && start_vx && c.scratch_carry.size() >= np;
  bool same_start = false;
  if (carry.keep || reuse) {
    c.scratch_carry.resize(std::max(c.scratch_carry.size(), np));
    cy = c.scratch_carry.data();
  }
  if (reuse && share) {  // (the owned particles are current; the counts over the ranks)
    double differ[2] = {0, 0};
    for (std::size_t q = share->owned_first(); q < std::min(np, share->owned_last()); ++q) {
      differ[0] += bd[q].mob != cy[q].mob;
      differ[1] += start_vx[q] != cy[q].ex || start_vy[q] != cy[q].ey;
    }
    share->sum(differ, 2);
    reuse = differ[0] == 0;
    same_start = differ[1] == 0;
  } else if (reuse) {
    std::size_t mobility = 0, start = 0;  // particles that differ
    for_blocks(np, [&](std::size_t q0, std::size_t q1, std::size_t) {
      std::size_t dm = 0, ds = 0;
      for (std::size_t q = q0; q < q1; ++q) {
        dm += bd[q].mob != cy[q].mob;
        ds += start_vx[q] != cy[q].ex || start_vy[q] != cy[q].ey;
      }
#pragma omp atomic
      mobility += dm;
#pragma omp atomic
      start += ds;
    });
    reuse = mobility == 0;
    same_start = start == 0;
  }
  if (carry.keep || reuse) {  // the free velocities kept; the last solve's velocity applied
    const bool keep = carry.keep;
    over_bodies(share, np, [&](std::size_t q0, std::size_t q1) {
      for (std::size_t q = q0; q < q1; ++q) {
        const double fx = bd[q].vx, fy = bd[q].vy;
        if (reuse) {
          bd[q].vx = fx + cy[q].dvx;
          bd[q].vy = fy + cy[q].dvy;
        }
        if (keep) {
          cy[q].dvx = fx;
          cy[q].dvy = fy;
          cy[q].mob = bd[q].mob;
        }
      }
    });
  }
  c.carry_kept = false;
  st.carried = reuse;
  if (reuse && same_start) std::swap(c.u_start, c.u_end);  // (u_end is rewritten by the classification)
  // Marks of this solve's contacts for the next one's restart (restart_block), set by the
  // classification; the last solve's are read first.
  std::swap(c.scratch_mark, c.scratch_mark_last);
  std::vector<std::uint8_t>& marks = c.scratch_mark_last;
  marks.resize(n);  // (read only when it is the last solve's, on these contacts; zeros on resume,
                    // where remake_block resets every hold)
  if (carry.keep) c.scratch_mark.assign(n, 0);
  else c.scratch_mark.clear();  // (none made: the classification then marks nothing)
  Solver s(c, share, np);
  bool may_release = false;  // some contact has mu_s > mu_d, so a pass can release contacts
  {
    // Start velocity and prior (when asked), the working copy of each contact and its warm start
    // through local restrict pointers (the velocity stores would make the compiler reload every
    // array). The arithmetic is that of rel_u and apply.
    const Index* __restrict ci = c.i.data();
    const Index* __restrict cj = c.j.data();
    const double* __restrict tx = c.tx.data();
    const double* __restrict ty = c.ty.data();
    const std::uint16_t* __restrict kd = c.kind.data();
    const FrictionKind* __restrict kt = c.kinds.data();
    const double* __restrict nrm = c.normal.data();
    const std::int8_t* __restrict memory = c.next_prior.data();
    std::int8_t* __restrict pr = c.prior.data();
    double* __restrict ust = c.u_start.data();
    double* __restrict force = c.force.data();
    ContactHot* __restrict hc = s.hot;
    double* __restrict dn = c.scratch_dyn.data();
    if (!c.schedule_built) {  // the sweeps' order, kept for the other kick on these contacts
      c.schedule.build(n, ci, cj, np);
      c.schedule_built = true;
    }
    if (share) share->plan(c.schedule, ci, cj, np, params.replicate_at_most);
    // Replicated, every rank runs the serial solve (on its threads) over every contact; only the
    // per-particle passes keep to the bodies it holds (over_bodies).
    if (share && share->replicated()) s.share = nullptr;
    const ContactSchedule& S = c.schedule;
    const std::uint8_t* seam = S.seam.data();
    const std::size_t tiles = S.tiles(), tile = S.tile;
    c.scratch_flags.assign(tiles, 0);
    std::uint8_t* releasing = c.scratch_flags.data();
    // Each tile's contacts with its inner contacts' warm starts applied as they are made, then
    // the seams' (in_seams): the sweeps' order, on any thread count.
    [[maybe_unused]] const int nt = threads();
    auto first = [&] {
      if (reuse) {
        const std::uint8_t* mk = marks.data();
        const bool remake = !c.hot_current;
#pragma omp for schedule(static)
        for (std::size_t t = 0; t < tiles; ++t) {
          const std::size_t k0 = t * tile, k1 = std::min(n, (t + 1) * tile);
          if (remake) remake_block(k0, k1, ci, cj, tx, ty, kd, kt, nrm, pr, hc, dn);
          if (same_start) restart_block<false>(k0, k1, ci, cj, tx, ty, kd, kt, nrm, memory, start_vx, start_vy, pr, ust, force, hc, mk);
          else restart_block<true>(k0, k1, ci, cj, tx, ty, kd, kt, nrm, memory, start_vx, start_vy, pr, ust, force, hc, mk);
          releasing[t] = c.carry_release;
        }
        return;
      }
#pragma omp for schedule(static)
      for (std::size_t t = 0; t < tiles; ++t)
        releasing[t] = S.tile_walls[t]
                           ? start_block<true>(t * tile, std::min(n, (t + 1) * tile), ci, cj, tx, ty, kd, kt,
                                               nrm, memory, start_vx, start_vy, pr, ust, force, hc, dn, bd, seam)
                           : start_block<false>(t * tile, std::min(n, (t + 1) * tile), ci, cj, tx, ty, kd, kt,
                                                nrm, memory, start_vx, start_vy, pr, ust, force, hc, dn, bd, seam);
      in_seams(
          S, [&](std::int32_t k) { warm_start(hc, force, bd, k); },
          [&](std::int32_t k) {
            __builtin_prefetch(hc + k);
            __builtin_prefetch(force + k);
          });
    };
    // Under ranks: this rank's contacts of each tile, each phase's changed bodies sent on after it.
    auto first_shared = [&] {
      const FrictionShare& R = *share;
      auto each = [&](std::size_t t, auto&& block) {
        for (auto q = static_cast<std::size_t>(R.range_start[t]); q < static_cast<std::size_t>(R.range_start[t + 1]); ++q)
          block(static_cast<std::size_t>(R.ranges[q].first), static_cast<std::size_t>(R.ranges[q].second));
      };
      if (reuse) {
        const std::uint8_t* mk = marks.data();
        const bool remake = !c.hot_current;
        for (std::size_t t = 0; t < tiles; ++t)
          each(t, [&](std::size_t k0, std::size_t k1) {
            if (remake) remake_block(k0, k1, ci, cj, tx, ty, kd, kt, nrm, pr, hc, dn);
            if (same_start) restart_block<false>(k0, k1, ci, cj, tx, ty, kd, kt, nrm, memory, start_vx, start_vy, pr, ust, force, hc, mk);
            else restart_block<true>(k0, k1, ci, cj, tx, ty, kd, kt, nrm, memory, start_vx, start_vy, pr, ust, force, hc, mk);
          });
        releasing[0] = c.carry_release;  // (decided by the last full first pass, over the ranks)
        return;
      }
      for (std::size_t t = 0; t < tiles; ++t)
        each(t, [&](std::size_t k0, std::size_t k1) {
          releasing[t] |= S.tile_walls[t]
                              ? start_block<true>(k0, k1, ci, cj, tx, ty, kd, kt, nrm, memory, start_vx, start_vy,
                                                  pr, ust, force, hc, dn, bd, seam)
                              : start_block<false>(k0, k1, ci, cj, tx, ty, kd, kt, nrm, memory, start_vx, start_vy,
                                                   pr, ust, force, hc, dn, bd, seam);
        });
      share->after_phase(0, bd);
      for (int ph = 0; ph < 3; ++ph) {
        for (std::int32_t g = S.phase_start[ph]; g < S.phase_start[ph + 1]; ++g) {
          if (!R.group_mine[static_cast<std::size_t>(g)]) continue;
          for (std::int32_t q = S.group_start[g]; q < S.group_start[g + 1]; ++q) warm_start(hc, force, bd, S.seam_order[q]);
        }
        share->after_phase(ph + 1, bd);
      }
      double any = 0;
      for (std::size_t t = 0; t < tiles; ++t) any = std::max(any, releasing[t] ? 1.0 : 0.0);
      std::fill(releasing, releasing + tiles, std::uint8_t{0});
      releasing[0] = share->max(any) > 0;
    };
    if (s.share) {
      first_shared();
    } else if (nt > 1 && tiles > 1) {  // (no region of one thread: for_blocks)
#pragma omp parallel num_threads(nt)
      first();
    } else {
      first();
    }
    for (std::size_t t = 0; t < tiles; ++t) may_release = may_release || releasing[t];
    c.carry_release = may_release;
    c.hot_current = true;
  }
  st.seconds_start = since(t_part);
  t_part = wall_seconds();
  bool polished_stalled = false;  // the last pass ended by the exact solve after stalled sweeps
  auto try_polish = [&] {  // the exact solve from the present forces (whole on every rank)
    const auto t0 = wall_seconds();
    double left = 0;
    const bool ok = s.polish(params, left);
    if (ok) st.residual = left;
    st.seconds_polish += since(t0);
    return ok;
  };
  for (int round = 0;; ++round) {
  double worst = 0;
  for (;;) {
    ++st.passes;
    s.full_next = true;
    // Sweeps settle most contacts quickly (a warm-started quasi-static kick takes a few) but crawl
    // on large held clusters; between batches the exact solve (active-set Newton) takes over, as
    // soon as a batch cut the largest change by less than 10x far above the tolerance (a dense
    // packing stalls at 100-1000 tolerances), else once the pass has run params.polish_after
    // sweeps: a crawl within 10 tolerances mostly ends by sweeps, which cost far less (a
    // consolidating gouge of 5,120 particles, bench/gouge_consolidation.toml: 9.8 s trying it
    // after every batch, 6.0 s so).
    constexpr int batch = 50;
    constexpr double far_above = 10, slow_cut = 10;
    bool ok = false;
    // A pass after a release whose last pass the exact solve finished where the sweeps had
    // stalled tries it first: the few contacts that gave way leave a solution the sweeps cannot
    // reach either. Once: the pass after that one sweeps first again (a collapsing column of
    // 9,600 particles, 1,000 steps: 5 min 20 s with no such try, 4 min 41 s trying it in every
    // pass, 3 min 43 s so; not after sweeps that were merely slow: examples/gouge.toml, 10%
    // slower so).
    if (polished_stalled && params.polish_max > 0) {
      s.make_whole(false);
      ok = try_polish();
    }
    polished_stalled = false;
    double last_batch = std::numeric_limits<double>::infinity();
    for (int done = 0; done < params.max_sweeps && !ok;) {
      const int count = std::min(batch, params.max_sweeps - done);
      ok = s.sweeps(count, params, st);
      done += count;
      const bool stalled = st.residual > far_above * params.tolerance && st.residual * slow_cut > last_batch;
      const bool slow = stalled || done >= params.polish_after || done >= params.max_sweeps;
      last_batch = st.residual;
      if (!ok && params.polish_max > 0 && slow) {
        // Sweeps that still converge steadily go on where the exact solve would cost more than
        // they do: its factorisations grow faster than the free set. 8,192 free contacts after
        // polish_after sweeps, twice as many after twice as many, and so on (a consolidating
        // gouge of 20,480 particles, 15,000 free and more, whose sweeps converge in 272 a solve:
        // 50 s, 76 s with the exact solve after 200).
        s.make_whole(false);
        const bool steady = !stalled && done < params.max_sweeps;
        if (steady && s.count_free() * static_cast<std::size_t>(params.polish_after) >
                          polish_free_per_sweeps * static_cast<std::size_t>(done))
          continue;
        ok = try_polish();
        polished_stalled = ok && stalled;
      }
    }
    if (!ok) st.converged = false;
    auto t_classify = wall_seconds();
    bool released = false;
    worst = s.classify(h, st, may_release, released);
    st.seconds_classify += since(t_classify);
    if (!released) break;
    if (st.passes > 64) {  // the states of the holds just lowered, unsolved
      st.converged = false;
      t_classify = wall_seconds();
      worst = s.classify(h, st, false, released);
      st.seconds_classify += since(t_classify);
      break;
    }
  }
    if (!st.converged) { st.residual = worst; break; }  // (how far from the tolerance it ended)
    if (worst <= params.tolerance) { st.residual = worst; break; }
    if (round >= 100) { st.residual = worst; st.converged = false; break; }
  }
  if (s.share) share->send_results(c);  // (booked with the classification)
  // The sweeps are what is left of the passes' time.
  st.seconds_sweeps = since(t_part) - st.seconds_lines - st.seconds_polish - st.seconds_classify;
  if (carry.keep) {  // each particle's velocity from friction, for the next solve (classification's time)
    const auto t0 = wall_seconds();
    over_bodies(share, np, [&](std::size_t q0, std::size_t q1) {
      for (std::size_t q = q0; q < q1; ++q) {
        const double ex = bd[q].vx, ey = bd[q].vy;
        cy[q] = {ex - cy[q].dvx, ey - cy[q].dvy, cy[q].mob, ex, ey};
      }
    });
    c.carry_kept = true;
    st.seconds_classify += since(t0);
  }
  return st;
}

}  // namespace lsm
