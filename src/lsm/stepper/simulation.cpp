#include "lsm/stepper/simulation.hpp"

#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <limits>
#include <stdexcept>
#include <fmt/format.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "lsm/core/clock.hpp"
#include "lsm/core/error.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/dem/dem_forces.hpp"
#include "lsm/model/reorder.hpp"
#include "lsm/physics/interactions.hpp"
#include "lsm/stepper/forces.hpp"

namespace lsm {
namespace {

constexpr std::size_t contact_stride = 4;  // order of the contacts within a block (build_contacts)

// A touching pair's contact geometry from its separation (dx, dy), |d|^2 and contact distance:
// the tangent, e rotated by +90 degrees, and the normal force. One expression for every build
// (full, refilled, completed), so each gives the same bits.
inline void pair_contact_geometry(double dx, double dy, double r2, double r0, double k, double& tx,
                                  double& ty, double& normal) {
  const double r = std::sqrt(r2);
  tx = -dy / r;
  ty = dx / r;
  normal = k * (r0 - r);
}
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

namespace {
// The model is built: give back the slack that push_back growth left (up to half of each array).
void shrink_arrays(Model& m) {
  m.particles.shrink_to_fit();
  m.bonds.shrink_to_fit();
}
}  // namespace

Simulation::Simulation(Model model, const StepParams& params)
    : model_(std::move(model)), neighbours_(params.skin), params_(params), dt_(params.dt) {
  shrink_arrays(model_);
  const auto& p = model_.particles;
  for (std::size_t k = 0; k < p.size(); ++k) damped_ = damped_ || p.damping[k] > 0;
  friction_on_ = model_.mu_s > 0 || model_.mu_d > 0;
  for (const Wall& w : model_.walls) friction_on_ = friction_on_ || w.mu_s > 0 || w.mu_d > 0;
  if (model_.dem.params.on) {  // the DEM's shear springs carry friction; its discs turn
    friction_on_ = false;
    dem_prepare_rotation(model_.particles);
  }
  note_wall_speed();
  // Imposed velocities hold from the start, so the first kick's work is booked correctly.
  for (auto& g : model_.plates) {
    g.imposed = imposed_part(g, g.drive.at(0.0));
    for (Index i : g.members) {
      model_.particles.vx[i] = g.imposed[0] + g.load.speed * g.normal[0];
      model_.particles.vy[i] = g.imposed[1] + g.load.speed * g.normal[1];
    }
  }
  // Asked for the curve or the grid, a model starts in that order (the builders give rows, which
  // the rule keeps).
  sort_at_start_ = params_.sort == SortMode::automatic && params_.sort_order != SortOrder::rows;
  refresh_neighbours(0.0);
  sort_at_start_ = false;
  const ForcePass f = compute_forces(model_, neighbours_, 0.0, true, false);
  potential_ = f.potential;
  potential_fresh_ = true;
  build_contacts();
  for (std::size_t k = 0; k < p.size(); ++k)
    max_speed2_ = std::max(max_speed2_, p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k]);
  if (params_.adaptive) choose_dt();
  dt_min_used_ = dt_max_used_ = dt_;
}

namespace {

// The hot loops of kick and drift. Each does exactly the arithmetic of the plain per-particle
// formula, in the same order; with SSE2 (every x86-64) two particles at a time, whose lanes round
// exactly as scalar code does. The loss sum is added lane by lane in particle order, and the
// largest speed is a max, which does not depend on order (a NaN is skipped either way, as
// std::max(m, NaN) keeps m). So the results are bit-identical to the plain loops.

#if defined(__SSE2__)
inline double lane0(__m128d v) { return _mm_cvtsd_f64(v); }
inline double lane1(__m128d v) { return _mm_cvtsd_f64(_mm_unpackhi_pd(v, v)); }
// std::max(m, v) per lane: MAXPD returns its second operand when either is NaN.
inline __m128d max_keep(__m128d m, __m128d v) { return _mm_max_pd(v, m); }
#endif

// The velocity update of a damped kick (ViscousKick, Eq. (2)) and its viscous loss, returned; the
// largest speed after it (into vmax2_out) only when Second. The coefficients a, b depend on
// (h, nu, m) alone, so their two divisions are redone only when nu or m differs (bitwise) from
// the previous particle's: in a uniform material, never. Uniform: every particle has the mass and
// nu of pm[0], nu[0], which are then read once, not streamed (16 of the 64 bytes a particle). 1/m
// is formed from the mass here (the store keeps no copy of it: ParticleStore), the same bits.
template <bool Second, bool Uniform>
double damped_kick(double h, std::size_t n, double* __restrict vx, double* __restrict vy,
                   const double* __restrict fx, const double* __restrict fy,
                   const double* __restrict pm, const double* __restrict nu, double& vmax2_out) {
  const double sgn = Second ? 1.0 : -1.0;
  constexpr std::size_t mask = Uniform ? 0 : ~std::size_t{0};  // index of 1/m and nu: k & mask
  double loss = 0, vmax2 = 0;
  ViscousKick vk(h, 0.0, 1.0);
  std::uint64_t key_nu = 0, key_m = 0;
  bool have = false;
  auto same = [&](std::size_t k) {
    if constexpr (Uniform) return have;
    else return have && std::bit_cast<std::uint64_t>(nu[k]) == key_nu &&
           std::bit_cast<std::uint64_t>(pm[k]) == key_m;
  };
  auto one = [&](std::size_t k) {
    const double im_k = 1.0 / pm[k & mask], nu_k = nu[k & mask];
    if (!same(k)) [[unlikely]] {
      vk = ViscousKick(h, nu_k, im_k);
      key_nu = std::bit_cast<std::uint64_t>(nu_k);
      key_m = std::bit_cast<std::uint64_t>(pm[k & mask]);
      have = true;
    }
    const double ux = vk.a * vx[k] + vk.b * fx[k], uy = vk.a * vy[k] + vk.b * fy[k];
    const double mx = 0.5 * (vx[k] + ux), my = 0.5 * (vy[k] + uy);
    const double hx = 0.5 * h * im_k * fx[k], hy = 0.5 * h * im_k * fy[k];
    loss += h * nu_k * (mx * (mx + sgn * hx) + my * (my + sgn * hy));
    vx[k] = ux; vy[k] = uy;
    if constexpr (Second) vmax2 = std::max(vmax2, ux * ux + uy * uy);
  };
  std::size_t k = 0;
#if defined(__SSE2__)
  const __m128d half = _mm_set1_pd(0.5), half_h = _mm_set1_pd(0.5 * h), vh = _mm_set1_pd(h),
                vs = _mm_set1_pd(sgn), unit = _mm_set1_pd(1.0);
  __m128d va = _mm_set1_pd(vk.a), vb = _mm_set1_pd(vk.b), vm = _mm_setzero_pd();
  // With uniform coefficients the same products as below, formed once.
  const __m128d him_u = _mm_mul_pd(half_h, _mm_set1_pd(1.0 / pm[0])), hnu_u = _mm_mul_pd(vh, _mm_set1_pd(nu[0]));
  // Particles k, k + 1, their loss added to acc.
  auto two = [&](std::size_t k, __m128d& acc) {
    if (!same(k) || !same(k + 1)) [[unlikely]] {
      one(k);
      one(k + 1);
      va = _mm_set1_pd(vk.a);
      vb = _mm_set1_pd(vk.b);
      return;
    }
    const __m128d v0x = _mm_loadu_pd(vx + k), v0y = _mm_loadu_pd(vy + k);
    const __m128d f0x = _mm_loadu_pd(fx + k), f0y = _mm_loadu_pd(fy + k);
    const __m128d ux = _mm_add_pd(_mm_mul_pd(va, v0x), _mm_mul_pd(vb, f0x));
    const __m128d uy = _mm_add_pd(_mm_mul_pd(va, v0y), _mm_mul_pd(vb, f0y));
    const __m128d mx = _mm_mul_pd(half, _mm_add_pd(v0x, ux)), my = _mm_mul_pd(half, _mm_add_pd(v0y, uy));
    const __m128d him = Uniform ? him_u : _mm_mul_pd(half_h, _mm_div_pd(unit, _mm_loadu_pd(pm + k)));
    const __m128d hx = _mm_mul_pd(him, f0x), hy = _mm_mul_pd(him, f0y);
    const __m128d t = _mm_add_pd(_mm_mul_pd(mx, _mm_add_pd(mx, _mm_mul_pd(vs, hx))),
                                 _mm_mul_pd(my, _mm_add_pd(my, _mm_mul_pd(vs, hy))));
    const __m128d term = _mm_mul_pd(Uniform ? hnu_u : _mm_mul_pd(vh, _mm_loadu_pd(nu + k)), t);
    acc = _mm_add_pd(acc, term);
    _mm_storeu_pd(vx + k, ux);
    _mm_storeu_pd(vy + k, uy);
    if constexpr (Second)
      vm = max_keep(vm, _mm_add_pd(_mm_mul_pd(ux, ux), _mm_mul_pd(uy, uy)));
  };
  // The loss in four running sums (pairs of particles taken in turn into acc0 and acc1), not one:
  // a single sum waits an addition's latency per particle, the kick's critical path.
  __m128d acc0 = _mm_setzero_pd(), acc1 = _mm_setzero_pd();
  for (; k + 4 <= n; k += 4) {
    two(k, acc0);
    two(k + 2, acc1);
  }
  if (k + 2 <= n) {
    two(k, acc0);
    k += 2;
  }
  loss += (lane0(acc0) + lane1(acc0)) + (lane0(acc1) + lane1(acc1));
  if constexpr (Second) vmax2 = std::max(vmax2, std::max(lane0(vm), lane1(vm)));
#endif
  for (; k < n; ++k) one(k);
  vmax2_out = vmax2;
  return loss;
}

// The undamped kick v += h F / m; the largest speed after it only when Second (Uniform: see
// damped_kick).
template <bool Second, bool Uniform>
double free_kick(double h, std::size_t n, double* __restrict vx, double* __restrict vy,
                 const double* __restrict fx, const double* __restrict fy,
                 const double* __restrict pm) {
  constexpr std::size_t mask = Uniform ? 0 : ~std::size_t{0};
  double vmax2 = 0;
  std::size_t k = 0;
#if defined(__SSE2__)
  const __m128d vh = _mm_set1_pd(h), unit = _mm_set1_pd(1.0);
  const __m128d him_u = _mm_mul_pd(vh, _mm_set1_pd(1.0 / pm[0]));
  __m128d vm = _mm_setzero_pd();
  for (; k + 2 <= n; k += 2) {
    const __m128d him = Uniform ? him_u : _mm_mul_pd(vh, _mm_div_pd(unit, _mm_loadu_pd(pm + k)));
    const __m128d ux = _mm_add_pd(_mm_loadu_pd(vx + k), _mm_mul_pd(him, _mm_loadu_pd(fx + k)));
    const __m128d uy = _mm_add_pd(_mm_loadu_pd(vy + k), _mm_mul_pd(him, _mm_loadu_pd(fy + k)));
    _mm_storeu_pd(vx + k, ux);
    _mm_storeu_pd(vy + k, uy);
    if constexpr (Second) vm = max_keep(vm, _mm_add_pd(_mm_mul_pd(ux, ux), _mm_mul_pd(uy, uy)));
  }
  if constexpr (Second) vmax2 = std::max(lane0(vm), lane1(vm));
#endif
  for (; k < n; ++k) {
    vx[k] += h * (1.0 / pm[k & mask]) * fx[k];
    vy[k] += h * (1.0 / pm[k & mask]) * fy[k];
    if constexpr (Second) vmax2 = std::max(vmax2, vx[k] * vx[k] + vy[k] * vy[k]);
  }
  return vmax2;
}

// One kick over particles [0, m) of the given arrays: its viscous loss (damped only) into loss,
// the largest speed after it (second kick only) into vmax2.
template <bool Uniform>
void kick_block(bool damped, bool first_half, double h, std::size_t m, double* vx, double* vy,
                const double* fx, const double* fy, const double* pm, const double* nu,
                double& loss, double& vmax2) {
  loss = vmax2 = 0;
  if (damped) {
    if (first_half) loss = damped_kick<false, Uniform>(h, m, vx, vy, fx, fy, pm, nu, vmax2);
    else loss = damped_kick<true, Uniform>(h, m, vx, vy, fx, fy, pm, nu, vmax2);
  } else {
    vmax2 = first_half ? free_kick<false, Uniform>(h, m, vx, vy, fx, fy, pm)
                       : free_kick<true, Uniform>(h, m, vx, vy, fx, fy, pm);
  }
}

// x += dt v; returns the largest speed.
double drift_positions(double dt, std::size_t n, double* __restrict x, double* __restrict y,
                       const double* __restrict vx, const double* __restrict vy) {
  double vmax2 = 0;
  std::size_t k = 0;
#if defined(__SSE2__)
  const __m128d vdt = _mm_set1_pd(dt);
  __m128d vm = _mm_setzero_pd();
  for (; k + 2 <= n; k += 2) {
    const __m128d ux = _mm_loadu_pd(vx + k), uy = _mm_loadu_pd(vy + k);
    _mm_storeu_pd(x + k, _mm_add_pd(_mm_loadu_pd(x + k), _mm_mul_pd(vdt, ux)));
    _mm_storeu_pd(y + k, _mm_add_pd(_mm_loadu_pd(y + k), _mm_mul_pd(vdt, uy)));
    vm = max_keep(vm, _mm_add_pd(_mm_mul_pd(ux, ux), _mm_mul_pd(uy, uy)));
  }
  vmax2 = std::max(lane0(vm), lane1(vm));
#endif
  for (; k < n; ++k) {
    x[k] += dt * vx[k];
    y[k] += dt * vy[k];
    vmax2 = std::max(vmax2, vx[k] * vx[k] + vy[k] * vy[k]);
  }
  return vmax2;
}

// Runs body(k0, k1, b) over the sum blocks [k0, k1) of n particles on the threads (b: the block's
// index, where the body leaves its partial sums; they are added in block order after it). Blocks
// go out a few at a time to whichever thread is free (on a shared machine a thread that lost
// its core for a while does not hold up the loop's end by a fixed half).
template <class Body>
void over_blocks(std::size_t b0, std::size_t b1, std::size_t n, Body&& body) {
  const int nt = threads();
  if (nt > 1 && b1 > b0 + 1) {  // (no region of one thread: for_blocks)
#pragma omp parallel for schedule(dynamic, 4) num_threads(nt)
    for (std::size_t b = b0; b < b1; ++b) body(b * sum_block, std::min(n, (b + 1) * sum_block), b);
  } else {
    for (std::size_t b = b0; b < b1; ++b) body(b * sum_block, std::min(n, (b + 1) * sum_block), b);
  }
}
template <class Body>
void over_blocks(std::size_t n, Body&& body) {
  over_blocks(0, block_count(n), n, std::forward<Body>(body));
}

// A contact's frictional heat q to its particles (all of it to j against a wall, half to each of
// a pair), to those for which mine(particle) holds.
template <class Mine>
inline void add_contact_heat(double* __restrict ph, Index a, Index b, double q, Mine&& mine) {
  if (a == no_particle) {
    if (mine(b)) ph[b] += q;
  } else {
    if (mine(a)) ph[a] += 0.5 * q;
    if (mine(b)) ph[b] += 0.5 * q;
  }
}

}  // namespace

void Simulation::kick(double h, bool first_half) {
  if (model_.dem.params.on)  // (under ranks their own particles: their torques alone are current)
    dem_kick_rotation(model_.particles, h, first_block() * sum_block, last_block(model_.particles.size()) * sum_block);
  if (friction_on_ && contacts_.size() > 0) {
    kick_with_friction(h, first_half);
    return;
  }
  if (dist_) full_current_ = false;  // each rank kicks its own particles only
  if (first_half && fusable_step()) {  // the particles' kick is done block by block in the drift
    kick_in_drift_ = h;
    first_kick_pending_ = true;
    drive_plates(h, first_half);
    book_wall_work(h, first_half);
    return;
  }
  ParticleStore& p = model_.particles;
  const std::size_t n = p.size();
  double loss = 0, vmax2 = 0;
  double* vx = p.vx.data();
  double* vy = p.vy.data();
  const double* fx = p.fx.data();
  const double* fy = p.fy.data();
  const double* pm = p.mass.data();
  const double* nu = p.damping.data();
  const std::size_t blocks = block_count(n);
  partials_.assign(2 * blocks, 0.0);  // per block: the viscous loss, the largest speed
  if (first_half) first_kick_loss_.assign(blocks, 0.0);
  // The largest speed is wanted after the second kick only.
  const bool uniform = uniform_coefficients();
  over_blocks(first_block(), last_block(n), n, [&](std::size_t k0, std::size_t k1, std::size_t b) {
    const std::size_t m = k1 - k0;
    double l = 0, vm = 0;
    if (uniform) kick_block<true>(damped_, first_half, h, m, vx + k0, vy + k0, fx + k0, fy + k0, pm, nu, l, vm);
    else kick_block<false>(damped_, first_half, h, m, vx + k0, vy + k0, fx + k0, fy + k0, pm + k0, nu + k0, l, vm);
    if (first_half) first_kick_loss_[b] = l;
    partials_[2 * b] = l;
    partials_[2 * b + 1] = vm;
  });
  // The first kick's loss is booked in the drift, whose block sums it joins (one collective fewer).
  first_kick_pending_ = first_half;
  if (first_half) {
    drive_plates(h, first_half);
    book_wall_work(h, first_half);
    return;
  }
  if (dist_) dist_->gather_blocks(partials_, 2);
  for (std::size_t b = 0; b < blocks; ++b) {
    loss += partials_[2 * b];
    vmax2 = std::max(vmax2, partials_[2 * b + 1]);
  }
  book_second_kick(loss, vmax2, h);
}

// The second kick's totals (its blocks' sums in block order) and the drivers' part of it.
void Simulation::book_second_kick(double loss, double vmax2, double h) {
  accounts_.viscous += loss;
  drive_plates(h, false);
  book_wall_work(h, false);
  max_speed2_ = vmax2;
}

// The first kick, the drift and the force reset of a step in one pass over each sum block (the
// block's velocities and forces are read from memory once, not three times), where nothing
// between them reads the forces or needs the reset to hold more than zeros: no plates (their
// kick sums their members' forces), friction, DEM, gravity, cell deformation or MPI.
bool Simulation::fusable_step() const { return !dist_ && plain_forces(); }

bool Simulation::plain_forces() const {
  const auto& g = model_.gravity;
  return !friction_on_ && !model_.dem.params.on && model_.plates.empty() &&
         std::bit_cast<std::uint64_t>(g[0]) == 0 && std::bit_cast<std::uint64_t>(g[1]) == 0 &&
         model_.cell_strain_rate[0] == 0 && model_.cell_strain_rate[1] == 0;
}

bool Simulation::uniform_coefficients() {
  if (!coefficients_checked_) {
    const ParticleStore& p = model_.particles;
    const std::size_t n = p.size();
    uniform_coefficients_ = n > 0;
    for (std::size_t k = 1; k < n && uniform_coefficients_; ++k)
      uniform_coefficients_ = std::bit_cast<std::uint64_t>(p.mass[k]) == std::bit_cast<std::uint64_t>(p.mass[0]) &&
                              std::bit_cast<std::uint64_t>(p.damping[k]) == std::bit_cast<std::uint64_t>(p.damping[0]);
    coefficients_checked_ = true;
  }
  return uniform_coefficients_;
}

// The velocity a plate's drive imposes: all of it, or with a normal load only its part along the plate.
std::array<double, 2> Simulation::imposed_part(const Plate& g, std::array<double, 2> v) {
  if (!g.load.on) return v;
  const auto t = g.tangent();
  const double along = v[0] * t[0] + v[1] * t[1];
  return {along * t[0], along * t[1]};
}

// One kick of a normally loaded body (a plate or a wall) along its normal: total force fn, the
// same trapezoid with damping as a particle (ViscousKick), and its viscous loss (see damped_kick).
double Simulation::kick_normal_load(NormalLoad& load, double h, double fn, bool first_half) {
  const ViscousKick vk(h, load.damping, 1.0 / load.mass);
  const double v0 = load.speed, v1 = vk.a * v0 + vk.b * fn;
  const double mean = 0.5 * (v0 + v1), half = 0.5 * h * fn / load.mass;
  load.speed = v1;
  return h * load.damping * mean * (mean + (first_half ? -half : half));
}

// Plates override the kick of their particles. The imposed part of their motion does work: the
// kinetic energy it adds minus the work of the other forces on the same motion (trapezoid over
// the kick, as for free particles). A normally loaded plate kicks its normal speed as one body;
// friction on plate particles is booked by the friction kick.
void Simulation::drive_plates(double h, bool first_half, BodyHot* into) {
  ParticleStore& p = model_.particles;
  double work = 0, loss = 0;
  const double t0 = time_, t1 = time_ + dt_;
  for (auto& g : model_.plates) {
    double fx = 0, fy = 0;
    for (Index i : g.members) { fx += p.fx[i]; fy += p.fy[i]; }
    if (!first_half) g.force = {fx, fy};  // at the step's new positions
    // The half-step velocity is the exact mean velocity over the step.
    const auto mean = g.drive.mean(t0, t1);
    const auto s = imposed_part(g, first_half ? g.drive.at(t0) : mean);
    const auto e = imposed_part(g, first_half ? mean : g.drive.at(t1));
    if (first_half)
      work += 0.5 * g.member_mass * (s[0] * s[0] + s[1] * s[1] - g.imposed[0] * g.imposed[0] - g.imposed[1] * g.imposed[1]);
    else
      g.imposed = e;
    work += 0.5 * g.member_mass * (e[0] * e[0] + e[1] * e[1] - s[0] * s[0] - s[1] * s[1]) -
            h * (fx * 0.5 * (s[0] + e[0]) + fy * 0.5 * (s[1] + e[1]));
    if (g.load.on) loss += kick_normal_load(g.load, h, normal_force(g), first_half);
    const double vx = e[0] + g.load.speed * g.normal[0], vy = e[1] + g.load.speed * g.normal[1];
    for (Index i : g.members) {
      if (into) {
        into[i].vx = vx;
        into[i].vy = vy;
      } else {
        p.vx[i] = vx;
        p.vy[i] = vy;
      }
    }
  }
  accounts_.work += work;
  accounts_.viscous += loss;
}

// Total force along the normal on a loaded plate: the sample's, the load's and gravity's.
double Simulation::normal_force(const Plate& g) const {
  const ParticleStore& p = model_.particles;
  double fn = 0;
  for (Index i : g.members) fn += p.fx[i] * g.normal[0] + p.fy[i] * g.normal[1];
  return fn + g.load.force() + g.load.mass * (model_.gravity[0] * g.normal[0] + model_.gravity[1] * g.normal[1]);
}
double Simulation::normal_force(std::size_t w) const {
  const Wall& wall = model_.walls[w];
  const auto& f = neighbours_.walls()[w].force;  // the wall's push on the particles
  return -(f[0] * wall.normal[0] + f[1] * wall.normal[1]) + wall.load.force() +
         wall.load.mass * (model_.gravity[0] * wall.normal[0] + model_.gravity[1] * wall.normal[1]);
}

// A wall works on the particles through its normal force along its imposed velocity (trapezoid
// over the kicks); a loaded wall's normal motion is a body of the system, kicked here.
void Simulation::book_wall_work(double h, bool first_half) {
  for (std::size_t w = 0; w < model_.walls.size(); ++w) {
    Wall& wall = model_.walls[w];
    const auto& v = wall.velocity;
    const auto& f = neighbours_.walls()[w].force;
    accounts_.work += h * (f[0] * v[0] + f[1] * v[1]);
    if (wall.load.on) accounts_.viscous += kick_normal_load(wall.load, h, normal_force(w), first_half);
  }
}

void Simulation::note_wall_speed() {
  wall_speed_ = 0;
  for (const Wall& w : model_.walls)
    wall_speed_ = std::max(wall_speed_, std::hypot(w.velocity[0], w.velocity[1]) + std::abs(w.load.speed));
}

// Touching unbonded pairs and particle-wall contacts at the current positions: normal force and
// tangent, fixed for the kick that follows and the one after it (same positions). Each contact's
// memory is gathered here once (into next_prior and force, what the next kick starts from); the
// arrays are written in place (pairs in a strided order, then walls), so a build allocates
// nothing once sizes settle. When the same pairs touch as at the last build (a packing sheared
// quasi-statically: every build of bench_friction's), only the geometry and memory are rewritten.
void Simulation::build_contacts() {
  if (!friction_on_) {
    contacts_.clear();
    contact_wall_.clear();
    contact_slot_.clear();
    built_.valid = false;
    return;
  }
  FrictionShare* share = dist_ ? dist_->friction_share() : nullptr;
  geometry_positions_ = true;
  const bool kept = refill_contacts(share);
  if (!kept && local_refill_) dist_->sync_positions_of_pairs(model_, pair_particles());  // (what the full build reads)
  if (kept && local_refill_) dist_->kept_contacts_locally();
  local_refill_ = false;
  ++friction_times_.builds;
  friction_times_.kept += kept;
  if (!kept) {
    store_pair_memory();  // (the full build takes each pair's memory from the pair list)
    const std::size_t n = fill_contacts();
    contacts_.resize(n);
    contact_wall_.resize(n);
    contact_slot_.resize(n);
    geometry_partial_ = false;
  }
  const std::size_t n = contacts_.size();
  // Under ranks the sweeps' order and the ranks' plan now (the solve keeps them), then the memory
  // of this rank's contacts that another solved last.
  // (also under a kept plan: a wall's contacts have no particle i, so a contact with the same ends
  // may be another wall's, solved elsewhere; the fetch costs two small collectives when none lacks.
  // Not after a refill: the same contacts, each solved by the same rank, which holds its memory.)
  if (share && n > 0) {
    plan_shared_contacts(*share);
    if (!kept) share->fetch_memory(contacts_);
  }
  if (share && exchange_after_build_) {  // (positions alone synced: the kick's particles now)
    ParticleStore& ps = model_.particles;
    double* arrays[4] = {ps.vx.data(), ps.vy.data(), ps.fx.data(), ps.fy.data()};
    share->exchange_needed(arrays, 4);
    friction_partial_ = true;  // (the kick starts from these, not a full sync)
  }
  exchange_after_build_ = false;
}

// The wall contacts from index n on (written in place; the arrays hold enough room or the
// contacts stop at their end); same: each is the contact already at its index (its wall and slot).
std::size_t Simulation::fill_wall_contacts(std::size_t n, bool& same) {
  const ParticleStore& p = model_.particles;
  FrictionContacts& fc = contacts_;
  const double* px = p.x.data();
  const double* py = p.y.data();
  const double t = time_;
  same = true;
  for (std::size_t w = 0; w < model_.walls.size(); ++w) {
    const Wall& wall = model_.walls[w];
    const auto tan = wall.tangent();
    const double other_u = wall.velocity[0] * tan[0] + wall.velocity[1] * tan[1];
    const std::uint16_t law = fc.kind_of(wall.mu_s, wall.mu_d, other_u);
    const WallCandidates& c = neighbours_.walls()[w];
    for (std::size_t q = 0; q < c.particle.size(); ++q) {
      const Index i = c.particle[q];
      const double d = wall.distance(px[i], py[i], t);
      if (d >= p.radius[i]) continue;
      if (n >= fc.size()) {
        same = false;
        return n;
      }
      same = same && contact_wall_[n] == static_cast<std::int32_t>(w) && contact_slot_[n] == static_cast<std::int32_t>(q);
      fc.i[n] = no_particle; fc.j[n] = i; fc.tx[n] = tan[0]; fc.ty[n] = tan[1];
      fc.normal[n] = wall.k * (p.radius[i] - d);
      fc.kind[n] = law;
      fc.next_prior[n] = c.prior[q];
      fc.force[n] = c.friction[q];
      contact_wall_[n] = static_cast<std::int32_t>(w);
      contact_slot_[n] = static_cast<std::int32_t>(q);
      ++n;
    }
  }
  return n;
}

std::size_t Simulation::fill_contacts() {
  const ParticleStore& p = model_.particles;
  const PairList& pl = neighbours_.pairs();
  std::size_t most = pl.size();
  for (const WallCandidates& c : neighbours_.walls()) most += c.particle.size();
  contacts_.resize(most);
  contact_wall_.resize(most);
  contact_slot_.resize(most);
  FrictionContacts& fc = contacts_;
  const double lx = model_.box.length[0], ly = model_.box.length[1];
  const double k = model_.contact_k, mu_s = model_.mu_s, mu_d = model_.mu_d;
  const double* px = p.x.data();
  const double* py = p.y.data();
  // Pairs are taken in blocks of contact_stride^2, each read with that stride (0, 4, 8, 12, 1, 5,
  // ...; the last partial block in order): the solve's sweeps are a chain through the particles
  // that consecutive contacts share, and in pair order (a particle's pairs together) each contact
  // waits for the one before; strided, the core overlaps them, and a block's particles stay in
  // cache (distant stretches interleaved were slower). A pure function of the pair list.
  const std::size_t pairs = pl.size(), block = contact_stride * contact_stride;
  const std::size_t whole = pairs / block * block;
  auto pair_at = [&](std::size_t e) {
    const std::size_t slot = e % block;
    return e < whole ? e - slot + (slot % contact_stride) * contact_stride + slot / contact_stride : e;
  };
  // (the arrays through local pointers: through the vectors every int8 store made the compiler
  // reload each one)
  Index* __restrict ci = fc.i.data();
  Index* __restrict cj = fc.j.data();
  double* __restrict ctx = fc.tx.data();
  double* __restrict cty = fc.ty.data();
  double* __restrict nrm = fc.normal.data();
  // The pairs' friction law is the contacts' first kind; the walls' follow (fill_wall_contacts).
  fc.kinds.clear();
  const std::uint16_t pair_law = fc.kind_of(mu_s, mu_d, 0.0);
  std::uint16_t* __restrict ckind = fc.kind.data();
  std::int8_t* __restrict cprior = fc.next_prior.data();
  double* __restrict cforce = fc.force.data();
  std::int32_t* __restrict cwall = contact_wall_.data();
  std::int32_t* __restrict cslot = contact_slot_.data();
  const Index* __restrict pi = pl.i.data();
  const Index* __restrict pj = pl.j.data();
  const double* __restrict pr0 = pl.r0.data();
  const std::int8_t* __restrict pprior = pl.prior.data();
  const double* __restrict pfriction = pl.friction.data();
  auto write = [&](std::size_t c, std::size_t q, double dx, double dy, double r2) {
    // (the friction memory is carried by the pair)
    ci[c] = pi[q]; cj[c] = pj[q];
    pair_contact_geometry(dx, dy, r2, pr0[q], k, ctx[c], cty[c], nrm[c]);
    ckind[c] = pair_law;
    cprior[c] = pprior[q];
    cforce[c] = pfriction[q];
    cwall[c] = -1;
    cslot[c] = static_cast<std::int32_t>(q);
  };
  // On the threads by sum blocks of that order: each block's touching pairs (listed at the
  // block's own offset in touching_), then their contacts at the block's place, the blocks'
  // counts added in block order. On one thread the blocks run in order and write at once. The
  // pairs apart are listed too, at the block's offset (the next build tests them: refill_contacts).
  const bool in_order = threads() == 1;
  const std::size_t blocks = block_count(pairs);
  touching_.resize(in_order ? 0 : pairs);
  touching_start_.assign(blocks + 1, 0);
  apart_.resize(pairs);
  apart_count_.assign(blocks, 0);
  apart_lo_.assign(blocks, 0);
  apart_hi_.assign(blocks, -1);
  std::size_t written = 0;
  over_blocks(pairs, [&](std::size_t e0, std::size_t e1, std::size_t b) {
    std::size_t m = 0, a = 0;
    Index lo = std::numeric_limits<Index>::max(), hi = -1;
    for (std::size_t e = e0; e < e1; ++e) {
      const std::size_t q = pair_at(e);
      const Index i = pl.i[q], j = pl.j[q];
      const double dx = px[j] - px[i] + pl.image_x[q] * lx;
      const double dy = py[j] - py[i] + pl.image_y[q] * ly;
      const double r2 = dx * dx + dy * dy;
      if (r2 >= pl.r0[q] * pl.r0[q]) {
        apart_[e0 + a++] = static_cast<std::int32_t>(q);
        lo = std::min({lo, i, j});
        hi = std::max({hi, i, j});
        continue;
      }
      if (in_order) write(written + m, q, dx, dy, r2);
      else touching_[e0 + m] = static_cast<std::int32_t>(q);
      ++m;
    }
    touching_start_[b + 1] = m;
    apart_count_[b] = static_cast<std::int32_t>(a);
    apart_lo_[b] = lo;
    apart_hi_[b] = hi;
    if (in_order) written += m;
  });
  for (std::size_t b = 0; b < blocks; ++b) touching_start_[b + 1] += touching_start_[b];
  if (!in_order)
    over_blocks(pairs, [&](std::size_t e0, std::size_t, std::size_t b) {
      const std::size_t c0 = touching_start_[b], c1 = touching_start_[b + 1];
      for (std::size_t c = c0; c < c1; ++c) {
        const auto q = static_cast<std::size_t>(touching_[e0 + (c - c0)]);
        const Index i = pl.i[q], j = pl.j[q];
        const double dx = px[j] - px[i] + pl.image_x[q] * lx;
        const double dy = py[j] - py[i] + pl.image_y[q] * ly;
        write(c, q, dx, dy, dx * dx + dy * dy);
      }
    });
  const std::size_t pair_contacts = touching_start_[blocks];
  bool same_walls;
  const std::size_t n = fill_wall_contacts(pair_contacts, same_walls);
  built_ = {pl.stamp, k, mu_s, mu_d, p.size(), pair_contacts, n, true};
  return n;
}

// The last build's pair list, laws and particles are the ones now (refill_contacts may keep its
// contacts); a function of the replicated state, so the same on every rank.
bool Simulation::refill_matches() const {
  const PairList& pl = neighbours_.pairs();
  return built_.valid && built_.pairs_stamp == pl.stamp && built_.k == model_.contact_k &&
         built_.mu_s == model_.mu_s && built_.mu_d == model_.mu_d && built_.particles == model_.particles.size() &&
         contacts_.size() == built_.contacts && contacts_.schedule_built;
}

const std::vector<Index>& Simulation::wall_particles() {
  if (wall_particles_builds_ != neighbours_.builds()) {
    wall_particles_.clear();
    for (const WallCandidates& c : neighbours_.walls())
      wall_particles_.insert(wall_particles_.end(), c.particle.begin(), c.particle.end());
    std::sort(wall_particles_.begin(), wall_particles_.end());
    wall_particles_.erase(std::unique(wall_particles_.begin(), wall_particles_.end()), wall_particles_.end());
    wall_particles_builds_ = neighbours_.builds();
  }
  return wall_particles_;
}

// What a full contact build reads: the positions of the pair list's particles and the walls'
// candidates (kept while the pair list and the walls' lists are the same).
const std::vector<Index>& Simulation::pair_particles() {
  const PairList& pl = neighbours_.pairs();
  if (pair_particles_builds_ != neighbours_.builds() || pair_particles_stamp_ != pl.stamp) {
    // (marks, then one pass in index order: the list changes with every broken bond)
    const std::size_t n = model_.particles.size();
    std::vector<std::uint8_t>& mark = pair_particles_mark_;
    mark.assign(n, 0);
    for (Index k : wall_particles()) mark[static_cast<std::size_t>(k)] = 1;
    for (std::size_t q = 0; q < pl.size(); ++q) mark[static_cast<std::size_t>(pl.i[q])] = mark[static_cast<std::size_t>(pl.j[q])] = 1;
    pair_particles_.clear();
    for (std::size_t k = 0; k < n; ++k)
      if (mark[k]) pair_particles_.push_back(static_cast<Index>(k));
    pair_particles_builds_ = neighbours_.builds();
    pair_particles_stamp_ = pl.stamp;
  }
  return pair_particles_;
}

// The last build's contacts again, when its pair list, laws and particles are the ones now and
// every contact's pair still touches, no pair it found apart touches, and the walls touch the
// same candidates: each pair contact's geometry and memory rewritten in place (the same values as
// a full build's), its ends, laws and slots kept, so the sweeps' order (a function of the ends)
// and the ranks' plan are kept too. Under ranks each rank rewrites the contacts it solves or
// accounts and tests its share of the pairs apart (after sync_positions_of, local_refill_: those
// with an end it owns, the positions of its contacts' particles taken from their owners), and the
// ranks agree (one reduction); the geometry of the others' contacts is made when something reads
// it (complete_geometry, FrictionShare::whole). False, on every rank alike, when the full build
// must follow.
bool Simulation::refill_contacts(FrictionShare* share) {
  ParticleStore& p = model_.particles;
  const PairList& pl = neighbours_.pairs();
  FrictionContacts& fc = contacts_;
  const double k = model_.contact_k;
  if (!refill_matches()) return false;
  // Where contacts change at most builds (a gouge, a fracture) a failed try costs a pass over the
  // contacts: after one, the next 1, 2, 4, ... 16 builds do not try (the same on every rank: the
  // ranks agree on each outcome).
  if (refill_wait_ > 0) {
    --refill_wait_;
    return false;
  }
  if (share && local_refill_) {  // the positions of the particles of this rank's contacts, from their owners
    double* xy[2] = {p.x.data(), p.y.data()};
    share->exchange_needed(xy, 2);
  }
  const double lx = model_.box.length[0], ly = model_.box.length[1];
  const double* px = p.x.data();
  const double* py = p.y.data();
  const std::size_t npc = built_.pair_contacts;
  // Contacts c0..c1: false when one of their pairs is now apart.
  auto refill = [&](std::size_t c0, std::size_t c1) {
    const Index* __restrict ci = fc.i.data();
    const Index* __restrict cj = fc.j.data();
    const std::int32_t* __restrict slot = contact_slot_.data();
    double* __restrict tx = fc.tx.data();
    double* __restrict ty = fc.ty.data();
    double* __restrict nrm = fc.normal.data();
    const std::int8_t* __restrict ix = pl.image_x.data();
    const std::int8_t* __restrict iy = pl.image_y.data();
    const double* __restrict r0 = pl.r0.data();
    bool touch = true;
    for (std::size_t c = c0; c < c1; ++c) {
      const auto q = static_cast<std::size_t>(slot[c]);
      const Index i = ci[c], j = cj[c];
      const double dx = px[j] - px[i] + ix[q] * lx;
      const double dy = py[j] - py[i] + iy[q] * ly;
      const double r2 = dx * dx + dy * dy;
      touch = touch && r2 < r0[q] * r0[q];
      pair_contact_geometry(dx, dy, r2, r0[q], k, tx[c], ty[c], nrm[c]);
    }
    return touch;
  };
  // The pairs block b found apart: false when one of them touches now. With `owned`, those with
  // an end this rank owns (the other is its ghost: both positions are current here).
  auto still_apart = [&](std::size_t b, bool owned = false) {
    const std::int32_t* list = apart_.data() + b * sum_block;
    bool apart = true;
    for (std::int32_t a = 0; a < apart_count_[b]; ++a) {
      const auto q = static_cast<std::size_t>(list[a]);
      const Index i = pl.i[q], j = pl.j[q];
      if (owned && !share->owns(i) && !share->owns(j)) continue;
      const double dx = px[j] - px[i] + pl.image_x[q] * lx;
      const double dy = py[j] - py[i] + pl.image_y[q] * ly;
      apart = apart && dx * dx + dy * dy >= pl.r0[q] * pl.r0[q];
    }
    return apart;
  };
  const std::size_t blocks = apart_count_.size();
  bool same = true;
  if (share) {  // this rank's contacts (solved or accounted here) and every ranks-th block apart
    const ContactSchedule& S = fc.schedule;
    const std::size_t tile = S.tile;
    for (std::size_t t = 0; t < S.tiles(); ++t)
      if (share->owns_tile(t)) same = refill(std::min(npc, t * tile), std::min(npc, (t + 1) * tile)) && same;
    // (the ranges of the tiles not its own: its own tiles' were refilled whole just above; the
    // packing on 2 ranks refilled each of its contacts twice, 0.96 ms a step instead of 0.51)
    for (std::size_t t = 0; t < S.tiles(); ++t) {
      if (share->owns_tile(t)) continue;
      for (auto q = static_cast<std::size_t>(share->range_start[t]); q < static_cast<std::size_t>(share->range_start[t + 1]); ++q) {
        const auto [k0, k1] = share->ranges[q];
        same = refill(std::min(npc, static_cast<std::size_t>(k0)), std::min(npc, static_cast<std::size_t>(k1))) && same;
      }
    }
    if (local_refill_) {  // (the blocks whose pairs apart reach this rank's particles)
      const auto lo = static_cast<Index>(share->owned_first()), hi = static_cast<Index>(share->owned_last());
      for (std::size_t b = 0; b < blocks; ++b)
        if (apart_hi_[b] >= lo && apart_lo_[b] < hi) same = still_apart(b, true) && same;
    } else {
      for (std::size_t b = static_cast<std::size_t>(share->rank()); b < blocks; b += static_cast<std::size_t>(share->ranks()))
        same = still_apart(b) && same;
    }
  } else {
    const std::size_t cblocks = block_count(npc);
    if (threads() == 1) {  // (stops at the first block that finds a change)
      for (std::size_t b = 0; same && b < cblocks; ++b) same = refill(b * sum_block, std::min(npc, (b + 1) * sum_block));
      for (std::size_t b = 0; same && b < blocks; ++b) same = still_apart(b);
    } else {
      std::vector<std::uint8_t>& ok = fc.scratch_flags;  // (the solve reassigns it)
      ok.assign(std::max(cblocks, blocks), 1);
      over_blocks(npc, [&](std::size_t c0, std::size_t c1, std::size_t b) { ok[b] = refill(c0, c1); });
      for (std::size_t b = 0; b < cblocks; ++b) same = same && ok[b];
      if (same) {
        over_blocks(0, blocks, blocks * sum_block, [&](std::size_t, std::size_t, std::size_t b) { ok[b] = still_apart(b); });
        for (std::size_t b = 0; b < blocks; ++b) same = same && ok[b];
      }
    }
  }
  bool same_walls = false;
  contacts_.kinds.resize(1);  // (the pairs' law, kept; the walls' again, their speeds may have changed)
  if (same && fill_wall_contacts(npc, same_walls) != built_.contacts) same_walls = false;
  same = same && same_walls;
  if (share) same = share->max(same ? 0.0 : 1.0) == 0.0;
  if (!same) {
    refill_backoff_ = std::min(16, std::max(1, 2 * refill_backoff_));
    refill_wait_ = refill_backoff_;
    return false;
  }
  refill_backoff_ = 0;
  fc.new_geometry();
  geometry_partial_ = share != nullptr;
  return true;
}

// After a shared refill each rank holds the geometry of its own contacts: the others' from the
// positions, for a sync's readers of every contact (a checkpoint, outputs). (A line pass or an
// exact solve takes the tangents from the gathered working copies: FrictionShare::whole.) Not
// after the drift: the contacts are then stale until the next build, which nothing reads before.
void Simulation::complete_geometry() {
  if (!geometry_partial_ || !geometry_positions_) return;
  geometry_partial_ = false;
  const ParticleStore& p = model_.particles;
  const PairList& pl = neighbours_.pairs();
  FrictionContacts& fc = contacts_;
  const double lx = model_.box.length[0], ly = model_.box.length[1], k = model_.contact_k;
  for (std::size_t c = 0; c < built_.pair_contacts; ++c) {
    const auto q = static_cast<std::size_t>(contact_slot_[c]);
    const Index i = fc.i[c], j = fc.j[c];
    const double dx = p.x[j] - p.x[i] + pl.image_x[q] * lx;
    const double dy = p.y[j] - p.y[i] + pl.image_y[q] * ly;
    pair_contact_geometry(dx, dy, dx * dx + dy * dy, pl.r0[q], k, fc.tx[c], fc.ty[c], fc.normal[c]);
  }
}

// Under ranks, the most contacts whose solve every rank runs whole: friction.mpi_replicate_at_most
// times the sweeps the recent solves took. Sharing a solve costs four message rounds a sweep,
// while the sweeps after the first visit the few contacts not at rest: the more sweeps, the more
// contacts it takes for the shared solve's split work to pay for its messages (examples/fracture.toml
// at 256 x 256 on 2 ranks, ~56 sweeps a solve: 233 s shared past 8,192 contacts, 56.8 s replicated).
std::size_t Simulation::replicate_limit() const {
  const double base = static_cast<double>(params_.friction.replicate_at_most);
  const double limit = base * std::max(1.0, recent_sweeps_);
  return limit >= 1e18 ? static_cast<std::size_t>(1e18) : static_cast<std::size_t>(limit);
}

// The sweeps' order of the contacts and the ranks' plan for them (both kept while the contacts'
// ends are the same); true when the plan is new.
bool Simulation::plan_shared_contacts(FrictionShare& share) {
  FrictionContacts& fc = contacts_;
  const std::size_t np = model_.particles.size();
  if (fc.size() == 0) return false;
  if (!fc.schedule_built) {
    fc.schedule.build(fc.size(), fc.i.data(), fc.j.data(), np);
    fc.schedule_built = true;
  }
  return share.plan(fc.schedule, fc.i.data(), fc.j.data(), np, replicate_limit());
}

// Each contact's memory back to the pair list (it must survive a rebuild) or its wall.
// The pairs' and walls' memory that shared kicks left NaN here (another rank solved them last) from
// the rank holding it: the whole memory on every rank, as a checkpoint or a resumed run reads it.
void Simulation::complete_pair_memory() {
  store_pair_memory();
  if (!dist_ || !pair_memory_partial_) return;
  sync_full_state();
  pair_memory_partial_ = false;
  PairList& pl = neighbours_.pairs();
  auto& walls = neighbours_.walls();
  std::vector<std::int64_t> want;
  for (std::size_t q = 0; q < pl.size(); ++q)
    if (std::isnan(pl.friction[q])) want.push_back(static_cast<std::int64_t>(q));
  for (std::size_t w = 0; w < walls.size(); ++w)
    for (std::size_t q = 0; q < walls[w].friction.size(); ++q)
      if (std::isnan(walls[w].friction[q])) want.push_back(static_cast<std::int64_t>((w + 1) << 32 | q));
  auto at = [&](std::int64_t key) -> std::pair<double*, std::int8_t*> {
    const auto w = static_cast<std::size_t>(key >> 32), q = static_cast<std::size_t>(key & 0xffffffff);
    if (w == 0) return {&pl.friction[q], &pl.prior[q]};
    return {&walls[w - 1].friction[q], &walls[w - 1].prior[q]};
  };
  dist_->friction_share()->exchange_memory(
      want,
      [&](std::int64_t key, double& f, std::int8_t& prior) {
        const auto [pf, pp] = at(key);
        f = *pf;
        prior = *pp;
        return !std::isnan(f);
      },
      [&](std::int64_t key, double f, std::int8_t prior) {
        const auto [pf, pp] = at(key);
        if (!std::isnan(*pf)) return;
        *pf = f;
        *pp = prior;
      });
  // (a memory no rank holds is a NaN a solve made, kept as the serial run keeps it)
}

// With a share, the memory of the contacts this rank solved, and NaN for the others'.
void Simulation::store_contact_memory(const FrictionShare* share, std::size_t from, std::size_t to) const {
  const FrictionContacts& fc = contacts_;
  PairList& pl = neighbours_.pairs();
  auto& walls = neighbours_.walls();
  const double none = std::numeric_limits<double>::quiet_NaN();
  const int me = share ? share->rank() : 0;
  const std::size_t end = std::min(to, fc.size());
  if (from >= end) return;
  over_blocks(from / sum_block, block_count(end), end, [&](std::size_t c0, std::size_t c1, std::size_t) {
    c0 = std::max(c0, from);
    // (local pointers: through the vectors every int8 store made the compiler reload each one)
    const std::int32_t* __restrict cslot = contact_slot_.data();
    const std::int32_t* __restrict cwall = contact_wall_.data();
    const double* __restrict cforce = fc.force.data();
    const std::int8_t* __restrict cnext = fc.next_prior.data();
    std::int8_t* __restrict pprior = pl.prior.data();
    double* __restrict pfriction = pl.friction.data();
    for (std::size_t c = c0; c < c1; ++c) {
      const auto slot = static_cast<std::size_t>(cslot[c]);
      const int w = cwall[c];
      const double f = !share || share->owner(c) == me ? cforce[c] : none;
      if (w < 0) {
        pprior[slot] = cnext[c];
        pfriction[slot] = f;
      } else {
        walls[w].prior[slot] = fc.next_prior[c];
        walls[w].friction[slot] = f;
      }
    }
  });
}

// The last serial kicks' pair memory, kept in the contacts, into the pair list (every contact of
// the kick, read from a checkpoint too; the walls' get the memory they have already).
void Simulation::store_pair_memory() const {
  // A shared kick's: each rank its own pair contacts', NaN for the others'. The walls' were
  // stored at the kick, and a failed refill may have rewritten the wall contacts since.
  if (share_memory_unstored_) {
    share_memory_unstored_ = false;
    store_contact_memory(dist_->friction_share(), 0, built_.pair_contacts);
  }
  if (!pair_memory_unstored_) return;
  pair_memory_unstored_ = false;
  store_contact_memory();
}

// Under MPI the ranks share the solve (FrictionShare: each solves the contacts of its tiles and
// seam groups, in the serial order, and accounts the heat and work of its tiles' contact blocks
// and the heat of its particles), starting from the synced state or, for the kick after such a
// kick on the same contacts, from the bodies it left; the memory goes to the pair list at the next
// sync. Without a share every rank runs this whole kick on the whole, synced state.
void Simulation::kick_with_friction(double h, bool first_half) {
  FrictionShare* share = dist_ ? dist_->friction_share() : nullptr;
  if (!friction_partial_) sync_full_state();  // (after a shared kick its bodies are what the next needs)
  ParticleStore& p = model_.particles;
  const std::size_t n = p.size();
  // The solve works on its bodies (BodyHot: velocity and mobility), made here from the particles,
  // whose velocities stay the kick's start velocities until the loss pass at the end copies the
  // bodies' end velocities back: no copies of the velocities besides.
  FrictionContacts& fc = contacts_;
  fc.scratch_body.resize(n);
  BodyHot* bd = fc.scratch_body.data();
  double* vx = p.vx.data();
  double* vy = p.vy.data();
  const double* fx = p.fx.data();
  const double* fy = p.fy.data();
  const double* nu = p.damping.data();
  const double* pm = p.mass.data();
  const std::int16_t* group = p.motion_group.data();
  // Velocities at the end of the kick without friction: forces and viscosity (trapezoid). The
  // coefficients depend on (h, nu, m) alone, so their divisions are redone only when nu or m
  // differs (bitwise) from the previous particle's, as in damped_kick.
  if (share) plan_shared_contacts(*share);  // (after a resume the first kick plans)
  // With one nu and m for every particle (uniform_coefficients) the coefficients are made once:
  // the same bits, no test or division a particle (bench_friction 256 x 256, the free velocities
  // and the loss pass below: 153.0 -> 149.0 M instructions a step).
  const bool uniform = uniform_coefficients() && n > 0;
  auto free_velocities = [&](std::size_t k0, std::size_t k1) {
    ViscousKick vk(h, 0.0, 1.0);
    if (uniform) {
      vk = ViscousKick(h, nu[0], 1.0 / pm[0]);
      for (std::size_t q = k0; q < k1; ++q)
        bd[q] = group[q] != free_motion ? BodyHot{vx[q], vy[q], 0.0, 0.0}
                                        : BodyHot{vk.a * vx[q] + vk.b * fx[q], vk.a * vy[q] + vk.b * fy[q], vk.b, 0.0};
      return;
    }
    std::uint64_t key_nu = 0, key_m = 0;
    bool have = false;
    for (std::size_t q = k0; q < k1; ++q) {
      if (group[q] != free_motion) {
        bd[q] = {vx[q], vy[q], 0.0, 0.0};
        continue;
      }
      const auto b_nu = std::bit_cast<std::uint64_t>(nu[q]), b_m = std::bit_cast<std::uint64_t>(pm[q]);
      if (!have || b_nu != key_nu || b_m != key_m) [[unlikely]] {
        vk = ViscousKick(h, nu[q], 1.0 / pm[q]);
        key_nu = b_nu;
        key_m = b_m;
        have = true;
      }
      bd[q] = {vk.a * vx[q] + vk.b * fx[q], vk.a * vy[q] + vk.b * fy[q], vk.b, 0.0};
    }
  };
  if (share) share->over_particles(n, free_velocities);
  else over_blocks(n, [&](std::size_t k0, std::size_t k1, std::size_t) { free_velocities(k0, k1); });
  drive_plates(h, first_half, bd);
  // Each contact starts from its memory (gathered when the contacts were built, or left by the
  // previous kick on the same contacts) and the kick's start velocities: the solve's first pass
  // sets u_start and prior from them.
  const std::size_t nc = fc.size();
  const auto t_solve = std::chrono::steady_clock::now();
  // The kick ending a step hands its forces' velocities on to the one starting the next (same
  // contacts; checkpoints keep what it hands on), where contacts are at least as many as
  // particles: the hand-over costs four passes over the particles and saves most of a pass over
  // the contacts (examples/default.toml, a fault with 0.1 contacts a particle: 2.43 -> 2.65 s).
  const bool carry_pays = nc >= n;
  const FrictionCarry carry{carry_pays && !first_half, carry_pays && first_half};
  FrictionParams fp = params_.friction;
  fp.replicate_at_most = replicate_limit();
  const FrictionStats st = friction_solve_bodies(contacts_, h, fp, vx, vy, n, carry, share);
  times_.friction += seconds_since(t_solve);
  friction_times_.start += st.seconds_start;
  friction_times_.sweeps += st.seconds_sweeps;
  friction_times_.lines += st.seconds_lines;
  friction_times_.line_build += st.seconds_line_build;
  friction_times_.polish += st.seconds_polish;
  friction_times_.classify += st.seconds_classify;
  friction_times_.carried += st.carried;
  const double t_back = wall_seconds();
  ++friction_totals_.solves;
  friction_totals_.sweeps += st.sweeps;
  recent_sweeps_ += (st.sweeps - recent_sweeps_) / 8;  // (the same on every rank: the sweeps are)
  friction_totals_.sweeps_max = std::max(friction_totals_.sweeps_max, st.sweeps);
  if (!st.converged) {
    ++friction_totals_.unconverged;
    friction_totals_.unconverged_residual = std::max(friction_totals_.unconverged_residual, st.residual);
  }
  for (int s = 0; s < contact_state_count; ++s) friction_totals_.counts[s] += st.counts[s];
  changed_ += st.counts[static_cast<int>(ContactState::start)] +
              st.counts[static_cast<int>(ContactState::stop)] +
              st.counts[static_cast<int>(ContactState::bounce)];
  contact_kicks_ += static_cast<std::int64_t>(nc);

  // The walls' memory back to their lists (the next build takes it from there), heat and the
  // drivers' work, in one pass; the pairs' memory stays in the contacts until something reads
  // the pair list's (store_pair_memory). Pair contacts come first (build_contacts).
  auto& walls = neighbours_.walls();
  double heat = 0, work = 0;
  const bool driven = !model_.plates.empty();
  // Each contact's memory, and per sum block of contacts its heat and work, on the threads (the
  // blocks' sums added in block order); then the particles' heat in contact order.
  const std::size_t cblocks = block_count(nc);
  partials_.assign(2 * cblocks, 0.0);
  // (local restrict pointers: through the captures every int8 store of the memory made the
  // compiler reload every array) On one thread the particles' heat is added here too, in contact
  // order as the loop after it adds it.
  // Owned: under a share, the heat of the particles this rank owns alone.
  auto account = [&]<bool Owned>(std::size_t c0, std::size_t c1, std::size_t b, bool memory, bool particle_heat) {
    const auto mine = [&](Index q) { return !Owned || share->owns(q); };
    const std::int32_t* __restrict cslot = contact_slot_.data();
    const std::int32_t* __restrict cwall = contact_wall_.data();
    const Index* __restrict ci = fc.i.data();
    const Index* __restrict cj = fc.j.data();
    const double* __restrict cf = fc.force.data();
    const double* __restrict cq = fc.heat.data();
    const double* __restrict ctx = fc.tx.data();
    const double* __restrict cty = fc.ty.data();
    const std::int8_t* __restrict cnext = fc.next_prior.data();
    double* __restrict ph = p.heat.data();
    double bh = 0, bw = 0;
    for (std::size_t c = c0; c < c1; ++c) {
      const int w = cwall[c];
      const Index i = ci[c], j = cj[c];
      const double q = cq[c];
      bh += q;
      if (w < 0 && !driven) {  // a pair with no plate to do work on: its heat alone (fewer loads)
        if (particle_heat) {
          if (mine(i)) ph[i] += 0.5 * q;
          if (mine(j)) ph[j] += 0.5 * q;
        }
        continue;
      }
      const auto slot = static_cast<std::size_t>(cslot[c]);
      const double f = cf[c];
      const double fx_c = f * ctx[c], fy_c = f * cty[c];  // on j; -f t on i
      if (w < 0) {
        if (driven && bd[i].mob == 0 && p.motion_group[i] != free_motion)  // (vx: the start)
          bw -= h * (-fx_c * 0.5 * (vx[i] + bd[i].vx) - fy_c * 0.5 * (vy[i] + bd[i].vy));
      } else {
        if (memory) {
          walls[w].prior[slot] = cnext[c];
          walls[w].friction[slot] = f;
        }
        const auto& v = model_.walls[w].velocity;  // the wall's push along its motion
        bw -= h * (-fx_c * v[0] - fy_c * v[1]);
      }
      if (driven && bd[j].mob == 0 && p.motion_group[j] != free_motion)
        bw -= h * (fx_c * 0.5 * (vx[j] + bd[j].vx) + fy_c * 0.5 * (vy[j] + bd[j].vy));
      if (particle_heat) add_contact_heat(ph, i, j, q, mine);
    }
    partials_[2 * b] = bh;
    partials_[2 * b + 1] = bw;
  };
  const bool in_order = !share && threads() == 1;  // (over_blocks then runs the blocks in order)
  if (share) {  // the blocks of this rank's tiles (whole sum blocks), zeros elsewhere: exact sums
    // The owned particles' heat in contact order, tile by tile: its own tiles' as they are
    // accounted, the others' from the contacts there that touch them (FrictionShare::heat_contacts).
    const ContactSchedule& S = fc.schedule;
    const Index* ci = fc.i.data();
    const Index* cj = fc.j.data();
    const double* cq = fc.heat.data();
    double* ph = p.heat.data();
    for (std::size_t t = 0; t < S.tiles(); ++t) {
      if (!share->owns_tile(t)) {
        for (auto q = static_cast<std::size_t>(share->heat_start[t]); q < static_cast<std::size_t>(share->heat_start[t + 1]); ++q) {
          const auto c = static_cast<std::size_t>(share->heat_contacts[q]);
          add_contact_heat(ph, ci[c], cj[c], cq[c], [&](Index k) { return share->owns(k); });
        }
        continue;
      }
      const std::size_t e = std::min(nc, (t + 1) * S.tile);
      for (std::size_t c0 = t * S.tile; c0 < e; c0 += sum_block)
        account.template operator()<true>(c0, std::min(e, c0 + sum_block), c0 / sum_block, false, true);
    }
    share->sum_solved(partials_.data(), static_cast<int>(2 * cblocks));
  } else {
    over_blocks(nc, [&](std::size_t c0, std::size_t c1, std::size_t b) { account.template operator()<false>(c0, c1, b, true, in_order); });
    pair_memory_unstored_ = true;  // (the pairs' memory stays in the contacts: store_pair_memory)
  }
  for (std::size_t b = 0; b < cblocks; ++b) {
    heat += partials_[2 * b];
    work += partials_[2 * b + 1];
  }
  if (!share && !in_order) {
    const Index* ci = fc.i.data();
    const Index* cj = fc.j.data();
    const double* cq = fc.heat.data();
    double* ph = p.heat.data();
    for (std::size_t c = 0; c < nc; ++c) add_contact_heat(ph, ci[c], cj[c], cq[c], [](Index) { return true; });
  }
  friction_times_.write_back += wall_seconds() - t_back;
  if (dist_) {
    const FrictionTimes& ft = friction_times_;
    dist_->note_friction_times({ft.build, ft.start, ft.sweeps + ft.lines + ft.polish, ft.classify, ft.write_back});
  }
  // Viscous loss with the kick's actual mean velocity, as in the frictionless kick; the end
  // velocities go back to the particles here.
  double loss = 0, vmax2 = 0;
  const double sgn = first_half ? -1.0 : 1.0;
  const std::size_t blocks = block_count(n);
  block_sum_.assign(blocks, 0.0);
  block_max_.assign(blocks, 0.0);
  // (Uniform: 1 / m and h nu made once; the products in the same order: the same bits)
  const double im0 = uniform ? 1.0 / pm[0] : 0.0, hnu0 = uniform ? h * nu[0] : 0.0;
  const double half_h_im0 = 0.5 * h * im0;
  const bool viscous0 = uniform && nu[0] != 0;  // (a local: nu[0] would be reloaded after each store)
  auto loss_range = [&]<bool Uniform>(std::size_t k0, std::size_t k1, std::size_t b) {
    double l = 0, vm = 0;
    for (std::size_t k = k0; k < k1; ++k) {
      const double ex = bd[k].vx, ey = bd[k].vy, sx = vx[k], sy = vy[k];
      vx[k] = ex;
      vy[k] = ey;
      vm = std::max(vm, ex * ex + ey * ey);
      if (Uniform ? !viscous0 : nu[k] == 0) continue;
      const double mx = 0.5 * (sx + ex), my = 0.5 * (sy + ey);
      const double half_h_im = Uniform ? half_h_im0 : 0.5 * h * (1.0 / pm[k]);
      const double hx = half_h_im * fx[k], hy = half_h_im * fy[k];
      l += (Uniform ? hnu0 : h * nu[k]) * (mx * (mx + sgn * hx) + my * (my + sgn * hy));
    }
    block_sum_[b] = l;
    block_max_[b] = vm;
  };
  auto loss_pass = [&](std::size_t k0, std::size_t k1, std::size_t b) {
    if (uniform) loss_range.template operator()<true>(k0, k1, b);
    else loss_range.template operator()<false>(k0, k1, b);
  };
  if (share) {  // the owned blocks, and the end velocities of the other particles it needs
    over_blocks(first_block(), last_block(n), n, loss_pass);
    for (Index k : share->needed()) {
      vx[k] = bd[k].vx;
      vy[k] = bd[k].vy;
    }
    for (const Plate& g : model_.plates)  // (imposed alike on every rank; the drift reads one)
      for (Index k : g.members) {
        vx[k] = bd[k].vx;
        vy[k] = bd[k].vy;
      }
  } else {
    over_blocks(n, loss_pass);
  }
  if (share) {  // the owned blocks' loss and speed to every rank
    partials_.resize(2 * blocks);
    for (std::size_t b = 0; b < blocks; ++b) {
      partials_[2 * b] = block_sum_[b];
      partials_[2 * b + 1] = block_max_[b];
    }
    dist_->gather_blocks(partials_, 2);
    for (std::size_t b = 0; b < blocks; ++b) {
      block_sum_[b] = partials_[2 * b];
      block_max_[b] = partials_[2 * b + 1];
    }
    full_current_ = false;
    friction_partial_ = true;
    // The memory into the pair list now, while the contacts' slots hold (the force pass to come
    // may reorder the pairs): this rank's contacts', NaN for the others' (the next build fetches
    // the memory of its contacts that another rank solved: FrictionShare::fetch_memory). A
    // step's second kick leaves it to the next sync or first kick.
    if (first_half) {
      store_contact_memory(share, built_.pair_contacts);  // (the next build reads the walls')
      share_memory_unstored_ = true;  // the pairs' memory, when something reads it (store_pair_memory)
      pair_memory_partial_ = true;
    }
    memory_pending_ = !first_half;
  }
  for (std::size_t b = 0; b < blocks; ++b) {
    loss += block_sum_[b];
    vmax2 = std::max(vmax2, block_max_[b]);
  }
  accounts_.viscous += loss;
  accounts_.heat += heat;
  accounts_.work += work;
  book_wall_work(h, first_half);
  if (!first_half) max_speed2_ = vmax2;
}

void Simulation::drift() {
  geometry_positions_ = false;  // (the contacts are built again before anything reads them)
  ParticleStore& p = model_.particles;
  const std::size_t n = p.size();
  double* x = p.x.data();
  double* y = p.y.data();
  const double* vx = p.vx.data();
  const double* vy = p.vy.data();
  const std::size_t blocks = block_count(n);
  const bool gravity = model_.gravity[0] != 0 || model_.gravity[1] != 0;
  // Per block: the largest speed, the momentum of free particles, the first kick's viscous loss.
  partials_.assign(4 * blocks, 0.0);
  const std::int16_t* group = p.motion_group.data();
  const double* mass = p.mass.data();
  const bool kick_loss = first_kick_pending_;
  if (dist_) full_current_ = false;  // each rank moves its own particles only
  // The first kick left to this pass (see fusable_step): same arithmetic, block by block.
  const double h = kick_in_drift_;
  const bool kick_here = h > 0, uniform = kick_here && uniform_coefficients();
  kick_in_drift_ = 0;
  forces_reset_ = kick_here;
  double* fx = p.fx.data();
  double* fy = p.fy.data();
  const double* pm = p.mass.data();
  const double* nu = p.damping.data();
  over_blocks(first_block(), last_block(n), n, [&](std::size_t k0, std::size_t k1, std::size_t b) {
    if (kick_here) {
      double l = 0, vm = 0;
      if (uniform) kick_block<true>(damped_, true, h, k1 - k0, p.vx.data() + k0, p.vy.data() + k0, fx + k0, fy + k0, pm, nu, l, vm);
      else kick_block<false>(damped_, true, h, k1 - k0, p.vx.data() + k0, p.vy.data() + k0, fx + k0, fy + k0, pm + k0, nu + k0, l, vm);
      partials_[4 * b + 3] = l;
    }
    partials_[4 * b] = drift_positions(dt_, k1 - k0, x + k0, y + k0, vx + k0, vy + k0);
    if (kick_here) {  // the force pass's reset (no gravity: zeros), while the block is in cache
      std::fill(fx + k0, fx + k1, 0.0);
      std::fill(fy + k0, fy + k1, 0.0);
    } else if (kick_loss) {
      partials_[4 * b + 3] = first_kick_loss_[b];
    }
    if (!gravity) return;
    double mx = 0, my = 0;
    for (std::size_t k = k0; k < k1; ++k) {
      if (group[k] != free_motion) continue;
      mx += mass[k] * vx[k];
      my += mass[k] * vy[k];
    }
    partials_[4 * b + 1] = mx;
    partials_[4 * b + 2] = my;
  });
  finish_drift();
}

// The drift's totals from its blocks' partials (largest speed, momentum, first kick's loss), and
// what follows from them: work, plates' and walls' motion, the neighbour lists' skin.
void Simulation::finish_drift(bool gathered) {
  const ParticleStore& p = model_.particles;
  const std::size_t n = p.size(), blocks = block_count(n);
  const double* vx = p.vx.data();
  const double* vy = p.vy.data();
  const bool gravity = model_.gravity[0] != 0 || model_.gravity[1] != 0;
  const bool kick_loss = first_kick_pending_;
  if (dist_ && !gathered) dist_->gather_blocks(partials_, 4);
  double vmax2 = 0, px = 0, py = 0, loss = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    vmax2 = std::max(vmax2, partials_[4 * b]);
    px += partials_[4 * b + 1];
    py += partials_[4 * b + 2];
    loss += partials_[4 * b + 3];
  }
  if (kick_loss) accounts_.viscous += loss;
  first_kick_pending_ = false;
  // Work of the body force on this step's displacement, exact for a constant force.
  if (gravity) accounts_.work += dt_ * (model_.gravity[0] * px + model_.gravity[1] * py);
  // Loaded plates and walls: the load and gravity work on their normal motion (constant forces).
  for (auto& g : model_.plates) {
    const Index i = g.members.front();
    g.displacement[0] += dt_ * vx[i];
    g.displacement[1] += dt_ * vy[i];
    if (g.load.on)
      accounts_.work += dt_ * g.load.speed *
                        (g.load.force() + g.load.mass * (model_.gravity[0] * g.normal[0] + model_.gravity[1] * g.normal[1]));
  }
  for (Wall& w : model_.walls) {
    const auto v = w.full_velocity();
    w.displacement[0] += dt_ * v[0];
    w.displacement[1] += dt_ * v[1];
    if (!w.load.on) continue;
    w.offset += dt_ * w.load.speed;
    accounts_.work += dt_ * w.load.speed *
                      (w.load.force() + w.load.mass * (model_.gravity[0] * w.normal[0] + model_.gravity[1] * w.normal[1]));
  }
  note_wall_speed();
  // A moving wall closes on its candidates as a moving particle would.
  wall_travel_ += dt_ * wall_speed_;
  if (neighbours_.note_step_displacement(dt_ * (std::sqrt(vmax2) + wall_speed_))) {
    const double moved = dist_ ? dist_->max(neighbours_.max_displacement_since_build(
                                     p, first_block() * sum_block, std::min(n, last_block(n) * sum_block)))
                               : neighbours_.max_displacement_since_build(p);
    const double d = moved + wall_travel_;
    neighbours_.set_displacement_bound(d);
    if (d > 0.5 * neighbours_.skin()) {
      sync_for_rebuild();  // the lists are built from every particle, on every rank
      refresh_neighbours(time_ + dt_);
    }
  }
}

void Simulation::refresh_neighbours(double t) {
  store_pair_memory();  // (the rebuild carries each pair's memory over)
  const auto t0 = std::chrono::steady_clock::now();
  sort_particles();
  neighbours_.build(model_.particles, model_.box, model_.bonds, model_.broken, model_.walls, t);
  times_.neighbour += seconds_since(t0);
  wall_travel_ = 0;
}

// Before a rebuild (the positions whole on every rank, the last kick's memory in the pair list;
// the rest of the state synced here when it renumbers): the particles renumbered in rows of cells
// (or along the Hilbert curve) when their order has scattered. The decision and the order come
// from the positions alone, so every rank and thread count renumber alike.
void Simulation::sort_particles() {
  const ParticleStore& p = model_.particles;
  const std::size_t n = p.size();
  if (params_.sort == SortMode::never || sorting_held_ || n < 2) return;
  const double spacing = model_.typical_spacing > 0 ? model_.typical_spacing : 1.0;
  if (params_.sort == SortMode::automatic && !sort_at_start_ &&
      (block_count(n) < 4 || order_spread(p, model_.box, spacing) <= sort_threshold(block_count(n))))
    return;
  const std::vector<Index> order = spatial_order(p, model_.box, spacing, params_.sort_order, params_.sort_grid);
  bool same = true;
  for (std::size_t k = 0; k < n && same; ++k) same = order[k] == static_cast<Index>(k);
  if (same) return;
  sync_full_state();  // (every array is permuted, on every rank; a rebuild's sync gathered the positions alone)
  apply_order(order);
}

void Simulation::apply_order(const std::vector<Index>& order) {
  neighbours_.renumber(renumber(model_, order));
  ++sorts_;
  built_.valid = false;  // the contacts name the old numbers
  geometry_partial_ = geometry_positions_ = false;
  if (dist_) dist_->order_changed(model_);
}

// The adaptive step of MODEL.md section 3, chosen between steps: no particle moves more than
// alpha r0 in a step, halved while many contacts change state; the change of the step
// correction it causes is booked, not counted as error.
void Simulation::choose_dt() {
  const double vmax = std::sqrt(max_speed2_);
  double target = params_.dt;
  if (vmax > 0) target = std::min(target, params_.alpha * model_.typical_spacing / vmax);
  if (params_.refine_fraction > 0 && changed_fraction_ > params_.refine_fraction)
    target = std::min(target, 0.5 * dt_);
  target = std::max(target, params_.dt_min);
  if (target == dt_) return;
  const double before = correction_term();
  dt_ = target;
  accounts_.bookkeeping += before - correction_term();
}

// Homogeneous deformation of a periodic cell: box and particles stretched about the box corner.
// Its work is the change of potential energy it causes (evaluated on both sides of the remap).
void Simulation::deform_cell() {
  const auto& rate = model_.cell_strain_rate;
  if (rate[0] == 0 && rate[1] == 0) return;
  sync_full_state();  // every particle is remapped, on every rank (a full sync each step under MPI)
  const double t1 = time_ + dt_;
  ForcePass before = compute_forces(model_, neighbours_, t1, true, false);
  const double c_before = correction_term();
  ParticleStore& p = model_.particles;
  Box& box = model_.box;
  double strain_step = 0;
  for (int a = 0; a < 2; ++a) {
    const double target = model_.cell_length0[a] * (1.0 + rate[a] * t1);
    const double factor = target / box.length[a];
    strain_step = std::max(strain_step, std::abs(factor - 1.0));
    auto& pos = a == 0 ? p.x : p.y;
    for (auto& q : pos) q = box.lo[a] + factor * (q - box.lo[a]);
    box.length[a] = target;
  }
  ForcePass after = compute_forces(model_, neighbours_, t1, true, false);
  accounts_.work += after.potential - before.potential;
  accounts_.bookkeeping += c_before - correction_term();
  // Relative motion of neighbours from the stretch counts against the skin.
  if (neighbours_.note_step_displacement(strain_step * neighbours_.cutoff()))
    refresh_neighbours(t1);
}

// A step whose force pass can finish the step and start the next one (step()'s next_follows):
// nothing between the passes reads the forces (plain_forces), a fixed dt, and forces from bonds
// alone whose every particle is complete once the pass is past it (bonds_finish_in_order): no
// contacts, no walls, nothing that breaks. Not an energy step (which the runner never chains: its
// sample reads the state at the step's end).
bool Simulation::chainable(bool want_energy) const {
  return plain_forces() && !want_energy && !params_.adaptive && model_.walls.empty() &&
         neighbours_.pairs().size() == 0 && bonds_finish_in_order(model_);
}

// Step n's bond forces, and per block of particles as its forces complete: step n's second kick,
// step n + 1's first kick and drift, and the reset of its forces, each the arithmetic of kick(),
// drift() and their fused pass on that block. Then both kicks' and the drift's totals, from
// their blocks' partials in block order, as the separate passes book them.
void Simulation::chained_force_pass(double h) {
  ParticleStore& p = model_.particles;
  const std::size_t n = p.size(), blocks = block_count(n);
  const std::size_t b0 = first_block(), b1 = last_block(n);
  if (!forces_reset_) body_forces(model_, b0 * sum_block, std::min(n, b1 * sum_block));
  forces_reset_ = false;
  // Per block: the second kick's loss and largest speed, then the drift's four (largest speed,
  // momentum: none, the first kick's loss), gathered under MPI in one collective.
  block_partials_.assign(6 * blocks, 0.0);
  finish_block_seconds_.assign(blocks, 0.0);  // (the phase times: kicks and drift as integration)
  const bool uniform = uniform_coefficients();
  struct Finish final : BlockFinisher {
    Simulation& s;
    ParticleStore& p;
    double h;
    bool uniform;
    std::size_t b0, b1;  // this rank's blocks
    Finish(Simulation& sim, ParticleStore& ps, double half, bool u, std::size_t first, std::size_t last)
        : s(sim), p(ps), h(half), uniform(u), b0(first), b1(last) {}
    void finish(std::size_t b) override {
      if (b < b0 || b >= b1) return;  // another rank's (its ghosts here)
      const auto t0 = std::chrono::steady_clock::now();
      const std::size_t k0 = b * sum_block, m = std::min(p.size(), k0 + sum_block) - k0;
      double* vx = p.vx.data() + k0;
      double* vy = p.vy.data() + k0;
      double* fx = p.fx.data() + k0;
      double* fy = p.fy.data() + k0;
      const double* pm = p.mass.data() + (uniform ? 0 : k0);
      const double* nu = p.damping.data() + (uniform ? 0 : k0);
      double loss_b = 0, vmax_b = 0, loss_a = 0, unused = 0;
      if (uniform) {
        kick_block<true>(s.damped_, false, h, m, vx, vy, fx, fy, pm, nu, loss_b, vmax_b);
        kick_block<true>(s.damped_, true, h, m, vx, vy, fx, fy, pm, nu, loss_a, unused);
      } else {
        kick_block<false>(s.damped_, false, h, m, vx, vy, fx, fy, pm, nu, loss_b, vmax_b);
        kick_block<false>(s.damped_, true, h, m, vx, vy, fx, fy, pm, nu, loss_a, unused);
      }
      double* out = s.block_partials_.data() + 6 * b;
      out[0] = loss_b;
      out[1] = vmax_b;
      out[2] = drift_positions(s.dt_, m, p.x.data() + k0, p.y.data() + k0, vx, vy);
      out[5] = loss_a;
      std::fill(fx, fx + m, 0.0);
      std::fill(fy, fy + m, 0.0);
      s.finish_block_seconds_[b] = seconds_since(t0);
    }
  } finish(*this, p, h, uniform, b0, b1);
  if (dist_) {
    full_current_ = false;  // each rank moves its own particles only
    dist_->force_pass(model_, neighbours_, time_ + dt_, h, &finish);
    dist_->gather_blocks(block_partials_, 6);
  } else {
    bond_forces_finishing(model_, model_.bonds, finish);
  }
  double loss = 0, vmax2 = 0;
  partials_.resize(4 * blocks);
  finish_seconds_ = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    loss += block_partials_[6 * b];
    vmax2 = std::max(vmax2, block_partials_[6 * b + 1]);
    finish_seconds_ += finish_block_seconds_[b];
    std::copy_n(block_partials_.data() + 6 * b + 2, 4, partials_.data() + 4 * b);
  }
  finish_seconds_ /= std::min<double>(threads(), static_cast<double>(b1 - b0));  // on the threads at once
  book_second_kick(loss, vmax2, h);
}

void Simulation::step(bool want_energy, bool next_follows) {
  if (params_.adaptive && step_ > 0) choose_dt();
  dt_min_used_ = std::min(dt_min_used_, dt_);
  dt_max_used_ = std::max(dt_max_used_, dt_);
  changed_ = contact_kicks_ = 0;
  const double h = 0.5 * dt_;
  const auto t_step = std::chrono::steady_clock::now();
  const double before = times_.friction + times_.neighbour;
  if (!pre_kicked_) {
    kick(h, true);
    // (before the drift, whose rebuild may sync the state: under ranks the owned angles alone turn)
    if (model_.dem.params.on)
      dem_drift_rotation(model_.particles, dt_, first_block() * sum_block, last_block(model_.particles.size()) * sum_block);
    drift();
    deform_cell();
  }
  pre_kicked_ = false;
  if (next_follows && chainable(want_energy)) {
    const auto t_forces = std::chrono::steady_clock::now();
    chained_force_pass(h);
    potential_ = 0.0;
    potential_fresh_ = false;
    // The kicks and drift inside the pass count as integration.
    const double forces = std::max(0.0, seconds_since(t_forces) - finish_seconds_);
    times_.forces += forces;
    times_.integration += seconds_since(t_step) - forces;
    changed_fraction_ = 0.0;
    advance_time();
    // Step n + 1's first kick and drift are done: their drivers' part and totals.
    kick_in_drift_ = 0;
    first_kick_pending_ = true;
    drive_plates(h, true);
    book_wall_work(h, true);
    finish_drift(true);
    forces_reset_ = true;
    pre_kicked_ = true;
    return;
  }
  const auto t_forces = std::chrono::steady_clock::now();
  // Under MPI each rank evaluates the owned forces; a step that samples the potential energy sums
  // it over the ranks in the pass (StepDistribution::force_pass's want_energy). In the DEM each
  // rank advances the shear springs of the pairs and wall contacts of its own particles: those of
  // the pairs it shares with a rank are the same on both, the others' are stale here until a sync
  // fetches them from their first particle's owner (dem_partial_).
  if (dist_) {
    full_current_ = false;  // only the owned forces are evaluated
    dem_partial_ = model_.dem.params.on;
  }
  const ForcePass f = dist_ ? dist_->force_pass(model_, neighbours_, time_ + dt_, h, nullptr, want_energy)
                            : compute_forces(model_, neighbours_, time_ + dt_, want_energy, true, h, forces_reset_);
  forces_reset_ = false;
  const double forces = seconds_since(t_forces);
  times_.forces += forces;
  accounts_.fracture += f.fracture;
  accounts_.heat += f.heat;
  broken_total_ += f.broken;
  potential_ = want_energy ? f.potential : 0.0;  // (a pass without energy may hold the walls' part)
  potential_fresh_ = want_energy;
  const auto t_order = std::chrono::steady_clock::now();  // (booked as neighbour search)
  if (neighbours_.pairs_may_reorder()) store_pair_memory();  // (the memory moves with its pair)
  neighbours_.order_pairs();  // the broken bonds' contacts back into particle order, now and then
  times_.neighbour += seconds_since(t_order);
  const auto t_contacts = std::chrono::steady_clock::now();
  const double c_contacts = wall_seconds();
  // The contacts are built from, and the frictional kick runs on, the whole state on every rank.
  // Under a friction share the build needs every position, the kick the needed particles alone
  // (exchanged once the contacts are planned: build_contacts); else the whole state.
  // A shared build that may keep the last contacts needs the positions of its own contacts'
  // particles and the wall candidates' alone (and the rest only if the contacts changed).
  FrictionShare* share = dist_ && friction_on_ ? dist_->friction_share() : nullptr;
  exchange_after_build_ = share && !full_current_;
  local_refill_ = exchange_after_build_ && refill_matches() && refill_wait_ == 0;
  if (local_refill_) dist_->sync_positions_of(model_, wall_particles());
  else if (exchange_after_build_) dist_->sync_positions_of_pairs(model_, pair_particles());
  else if (friction_on_) sync_full_state();
  build_contacts();
  times_.friction += seconds_since(t_contacts);
  friction_times_.build += wall_seconds() - c_contacts;
  kick(h, false);
  times_.integration += seconds_since(t_step) - forces - (times_.friction + times_.neighbour - before);
  changed_fraction_ = contact_kicks_ > 0 ? static_cast<double>(changed_) / contact_kicks_ : 0.0;
  advance_time();
}

void Simulation::advance_time() {
  // Compensated sum, so that time after n fixed steps is n dt to the last bit, not n rounding errors.
  const double y = dt_ - time_carry_, t = time_ + y;
  time_carry_ = (t - time_) - y;
  time_ = t;
  ++step_;
}

void Simulation::sync_full_state() {
  if (!dist_) return;
  if (!full_current_) {
    dist_->sync_full_state(model_);
    full_current_ = true;
    if (dem_partial_) {  // the shear springs of every pair and wall contact, from its particle's owner
      dist_->sync_dem_history(neighbours_.pairs(), neighbours_.walls());
      dem_partial_ = false;
    }
    if (friction_partial_) {  // the shared kick's contacts and particles' heat and carry, everywhere
      const double t0 = wall_seconds();
      dist_->friction_share()->gather_results(contacts_, model_.particles.heat.data(), model_.particles.size());
      if (memory_pending_ || share_memory_unstored_) store_contact_memory();  // (all current now)
      memory_pending_ = share_memory_unstored_ = false;
      friction_partial_ = false;
      friction_times_.write_back += wall_seconds() - t0;
    }
  }
  complete_geometry();  // (the positions are whole here)
}

void Simulation::sync_for_rebuild() {
  if (!dist_ || full_current_) return;
  if (friction_on_) {
    sync_full_state();
    return;
  }
  dist_->sync_positions(model_);
  if (dem_partial_) {  // (the rebuild carries each pair's spring over)
    dist_->sync_dem_history(neighbours_.pairs(), neighbours_.walls());
    dem_partial_ = false;
  }
}

void Simulation::sync_particles(const std::vector<GlobalId>& ids, bool plates) {
  if (!dist_ || full_current_) return;
  std::vector<Index> sorted;
  if (plates)
    for (const Plate& g : model_.plates) sorted.insert(sorted.end(), g.members.begin(), g.members.end());
  for (GlobalId id : ids) sorted.push_back(model_.particles.index_of.at(id));
  std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  dist_->sync_state_of(model_, sorted);
}

double Simulation::correction_term() const {
  const ParticleStore& p = model_.particles;
  const std::size_t n = p.size(), blocks = block_count(n);
  const bool spread = dist_ && !full_current_;  // only the owned forces are current here
  const bool dem = model_.dem.params.on;  // the spin follows the torques: a second partial a block
  const std::size_t per = dem ? 2 : 1;
  partials_.assign(per * blocks, 0.0);
  over_blocks(spread ? first_block() : 0, spread ? last_block(n) : blocks, n,
              [&](std::size_t k0, std::size_t k1, std::size_t b) {
                double sb = 0;
                for (std::size_t k = k0; k < k1; ++k) {
                  if (p.motion_group[k] != free_motion) continue;  // imposed motion does not follow the forces
                  sb += (p.fx[k] * p.fx[k] + p.fy[k] * p.fy[k]) * (1.0 / p.mass[k]);
                }
                partials_[per * b] = sb;
                if (dem) partials_[per * b + 1] = rotational_force_term(p, k0, k1);
              });
  if (spread) dist_->gather_blocks(partials_, per);
  double s = 0;
  for (std::size_t b = 0; b < blocks; ++b) s += partials_[per * b];
  if (dem)
    for (std::size_t b = 0; b < blocks; ++b) s += partials_[per * b + 1];
  // Loaded plates and walls follow their normal force as one body each.
  for (const Plate& g : model_.plates)
    if (g.load.on) s += normal_force(g) * normal_force(g) / g.load.mass;
  for (std::size_t w = 0; w < model_.walls.size(); ++w)
    if (model_.walls[w].load.on) s += normal_force(w) * normal_force(w) / model_.walls[w].load.mass;
  return dt_ * dt_ / 8.0 * s;
}

EnergySample Simulation::energy() {
  if (pre_kicked_) throw std::logic_error("energy of a step that began the next one (Simulation::mid_step)");
  // Under MPI a sample after a split pass reads the owned particles alone (the potential was
  // summed over the ranks by the pass).
  const bool spread = dist_ && !full_current_ && potential_fresh_;
  if (!spread) sync_full_state();
  if (!potential_fresh_) {
    // An observer: the pass that sums U rewrites the forces, which the next kick reads, and the
    // walls' (their positions at time_, summed with a carry, differ from the step's time_ + dt_ in
    // the last bit): put back as the step left them, so a sample changes no later bit.
    ParticleStore& q = model_.particles;
    std::vector<double> fx = q.fx, fy = q.fy, torque = q.torque;
    std::vector<std::array<double, 2>> walls;
    for (const WallCandidates& c : neighbours_.walls()) walls.push_back(c.force);
    potential_ = compute_forces(model_, neighbours_, time_, true, false).potential;
    potential_fresh_ = true;
    q.fx.swap(fx);
    q.fy.swap(fy);
    q.torque.swap(torque);
    for (std::size_t w = 0; w < walls.size(); ++w) neighbours_.walls()[w].force = walls[w];
  }
  EnergySample s;
  s.step = step_;
  s.time = time_;
  s.dt = dt_;
  const ParticleStore& p = model_.particles;
  // Per sum block of particles, the blocks added in order (any rank split, the same bits).
  const std::size_t n = p.size(), blocks = block_count(n);
  // (the DEM's spin, I omega^2, beside each block's m v^2)
  const bool spin = model_.dem.params.on;
  const std::size_t per = spin ? 2 : 1;
  partials_.assign(per * blocks, 0.0);
  over_blocks(spread ? first_block() : 0, spread ? last_block(n) : blocks, n,
              [&](std::size_t k0, std::size_t k1, std::size_t b) {
                double kb = 0;
                for (std::size_t q = k0; q < k1; ++q) kb += p.mass[q] * (p.vx[q] * p.vx[q] + p.vy[q] * p.vy[q]);
                partials_[per * b] = kb;
                if (spin) partials_[per * b + 1] = rotational_kinetic_sum(p, k0, k1);
              });
  if (spread) dist_->gather_blocks(partials_, per);
  double k = 0, rotation = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    k += partials_[per * b];
    if (spin) rotation += partials_[per * b + 1];
  }
  // A loaded plate's normal motion has the plate's mass, its particles carry theirs; a loaded
  // wall's motion is kinetic energy of the system too.
  for (const Plate& g : model_.plates)
    if (g.load.on) k += (g.load.mass - g.member_mass) * g.load.speed * g.load.speed;
  for (const Wall& w : model_.walls)
    if (w.load.on) k += w.load.mass * w.load.speed * w.load.speed;
  s.kinetic_rotational = 0.5 * rotation;
  s.kinetic = 0.5 * k + s.kinetic_rotational;
  s.elastic = potential_;
  s.correction = correction_term();
  s.accounts = accounts_;
  return s;
}

double Simulation::speed_square_sum() {
  const ParticleStore& p = model_.particles;
  const std::size_t n = p.size(), blocks = block_count(n);
  const bool spread = dist_ && !full_current_;
  partials_.assign(blocks, 0.0);
  over_blocks(spread ? first_block() : 0, spread ? last_block(n) : blocks, n,
              [&](std::size_t k0, std::size_t k1, std::size_t b) {
                double v2 = 0;
                for (std::size_t q = k0; q < k1; ++q) v2 += p.vx[q] * p.vx[q] + p.vy[q] * p.vy[q];
                partials_[b] = v2;
              });
  if (spread) dist_->gather_blocks(partials_, 1);
  double v2 = 0;
  for (std::size_t b = 0; b < blocks; ++b) v2 += partials_[b];
  return v2;
}

const std::vector<double>& Simulation::block_partials(
    std::size_t per, const std::function<void(std::size_t, std::size_t, double*)>& f) const {
  const std::size_t n = model_.particles.size(), blocks = block_count(n);
  const bool spread = dist_ && !full_current_;
  partials_.assign(per * blocks, 0.0);
  for (std::size_t b = spread ? first_block() : 0; b < (spread ? last_block(n) : blocks); ++b)
    f(b * sum_block, std::min(n, (b + 1) * sum_block), partials_.data() + per * b);
  if (spread) dist_->gather_blocks(partials_, per);
  return partials_;
}

std::optional<Instability> Simulation::check_stability(bool full_scan) {
  const double limit = 0.25 * model_.typical_spacing / dt_;
  if (!full_scan && std::isfinite(max_speed2_) && max_speed2_ <= limit * limit) return std::nullopt;
  sync_full_state();
  const ParticleStore& p = model_.particles;
  std::size_t worst = 0;
  double w = -1;
  bool overflow = false;  // a speed whose square is not finite (NaN, inf, or finite but past 1e154)
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double v2 = p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k];
    if (!std::isfinite(v2) || !std::isfinite(p.x[k]) || !std::isfinite(p.y[k])) { worst = k; overflow = true; break; }
    if (v2 > w) { w = v2; worst = k; }
  }
  if (!overflow && w <= limit * limit) return std::nullopt;
  const double speed = overflow ? std::hypot(p.vx[worst], p.vy[worst]) : std::sqrt(w);
  const bool nan = !std::isfinite(speed + p.x[worst] + p.y[worst]);
  return Instability{step_, p.gid[worst],
                     nan ? std::string("non-finite position or velocity")
                         : fmt::format("speed {:.3g} r0/sqrt(m/k) moves it more than a quarter "
                                       "spacing per step",
                                       speed)};
}

void Simulation::set_viscosity(double nu) {
  if (!(std::isfinite(nu) && nu >= 0)) throw InputError(fmt::format("viscosity must be a finite number >= 0, got {}", nu));
  ParticleStore& p = model_.particles;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.motion_group[k] == free_motion) p.damping[k] = nu;
  damped_ = nu > 0;
  coefficients_checked_ = false;
}

namespace {
template <class Drivers>
auto* find_named(Drivers& list, const std::string& name) {
  for (auto& d : list)
    if (d.name == name) return &d;
  return static_cast<decltype(&list.front())>(nullptr);
}
}  // namespace

void Simulation::set_velocity(const std::string& driver, std::array<double, 2> velocity, double ramp_time) {
  if (!std::isfinite(velocity[0]) || !std::isfinite(velocity[1]) || !(std::isfinite(ramp_time) && ramp_time >= 0))
    throw InputError(fmt::format("velocity of '{}' must be finite and its ramp time finite and >= 0, got [{}, {}] over {}",
                                 driver, velocity[0], velocity[1], ramp_time));
  if (Plate* g = find_named(model_.plates, driver)) {
    g->drive.from = g->drive.at(time_);
    g->drive.velocity = velocity;
    g->drive.ramp_start = time_;
    g->drive.ramp_time = ramp_time;
    return;
  }
  if (Wall* w = find_named(model_.walls, driver)) {
    // The line stays where it is: re-anchor it for the new velocity.
    std::array<double, 2> v = velocity;
    if (w->load.on) {
      const double vn = v[0] * w->normal[0] + v[1] * w->normal[1];
      v = {v[0] - vn * w->normal[0], v[1] - vn * w->normal[1]};
    }
    w->point = {w->point[0] + (w->velocity[0] - v[0]) * time_, w->point[1] + (w->velocity[1] - v[1]) * time_};
    w->velocity = v;
    note_wall_speed();
    return;
  }
  throw InputError(fmt::format("no plate or wall is named '{}'", driver));
}

void Simulation::set_pressure(const std::string& driver, double pressure) {
  if (!(std::isfinite(pressure) && pressure >= 0))
    throw InputError(fmt::format("pressure of '{}' must be a finite number >= 0, got {}", driver, pressure));
  if (Plate* g = find_named(model_.plates, driver)) {
    if (!g->load.on) {
      // The normal motion goes on at its current speed, now as the loaded body's.
      const Index i = g->members.front();
      g->load.speed = model_.particles.vx[i] * g->normal[0] + model_.particles.vy[i] * g->normal[1];
      g->load.on = true;
      g->imposed = imposed_part(*g, g->imposed);
    }
    g->load.pressure = pressure;
    return;
  }
  if (Wall* w = find_named(model_.walls, driver)) {
    if (!w->load.on) {
      const double vn = w->velocity[0] * w->normal[0] + w->velocity[1] * w->normal[1];
      const std::array<double, 2> along = {w->velocity[0] - vn * w->normal[0], w->velocity[1] - vn * w->normal[1]};
      w->point = {w->point[0] + (w->velocity[0] - along[0]) * time_, w->point[1] + (w->velocity[1] - along[1]) * time_};
      w->velocity = along;
      w->load.speed = vn;
      w->load.on = true;
    }
    w->load.pressure = pressure;
    note_wall_speed();
    return;
  }
  throw InputError(fmt::format("no plate or wall is named '{}'", driver));
}

Simulation::DriverState Simulation::driver_state(const std::string& driver) const {
  const ParticleStore& p = model_.particles;
  if (const Plate* g = find_named(model_.plates, driver)) {
    double x = 0, y = 0;
    for (Index i : g->members) { x += p.x[i]; y += p.y[i]; }
    const double n = static_cast<double>(g->members.size());
    const Index i = g->members.front();
    return {{x / n, y / n}, {p.vx[i], p.vy[i]}, g->force, g->displacement};
  }
  if (const Wall* w = find_named(model_.walls, driver)) {
    const auto& f = neighbours_.walls()[static_cast<std::size_t>(w - model_.walls.data())].force;
    return {{w->point[0] + w->velocity[0] * time_ + w->offset * w->normal[0],
             w->point[1] + w->velocity[1] * time_ + w->offset * w->normal[1]},
            w->full_velocity(), {-f[0], -f[1]}, w->displacement};
  }
  throw InputError(fmt::format("no plate or wall is named '{}'", driver));
}

// Potential and step correction before and after a scripted change, booked as described in the
// header; `fracture` is the stored energy of bonds the change removed.
template <class Change>
void Simulation::scripted_change(Change&& change, double fracture) {
  sync_full_state();
  const double u0 = energy().elastic, c0 = correction_term();
  change();
  refresh_neighbours(time_);
  potential_ = compute_forces(model_, neighbours_, time_, true, false).potential;
  potential_fresh_ = true;
  build_contacts();
  accounts_.fracture += fracture;
  accounts_.work += potential_ - u0 + fracture;
  accounts_.bookkeeping += c0 - correction_term();
}

bool Simulation::break_bond(GlobalId a, GlobalId b) {
  ParticleStore& p = model_.particles;
  const Index ia = p.index_of.find(a), ib = p.index_of.find(b);
  if (ia == IdIndex::none || ib == IdIndex::none) return false;
  BondList& bl = model_.bonds;
  for (std::size_t q = 0; q < bl.size(); ++q) {
    const bool match = (bl.i[q] == ia && bl.j[q] == ib) || (bl.i[q] == ib && bl.j[q] == ia);
    if (!match || !bl.alive(q)) continue;
    const Index i = bl.i[q], j = bl.j[q];
    const double dx = p.x[j] - p.x[i] + bl.image_x[q] * model_.box.length[0];
    const double dy = p.y[j] - p.y[i] + bl.image_y[q] * model_.box.length[1];
    const double stored = model_.dem.params.on ? dem_bond_energy(model_, q)
                                               : bond_energy(bl.k(q), bl.r0[q], std::sqrt(dx * dx + dy * dy));
    scripted_change([&] {
      if (model_.dem.params.on) model_.dem.bonds.remove(q);
      model_.broken.add(pair_key(a, b), bl.r0[q]);
      ++p.broken_bonds[i];
      ++p.broken_bonds[j];
      bl.remove(q);
      ++broken_total_;
    }, stored);
    return true;
  }
  return false;
}

void Simulation::displace(const std::vector<GlobalId>& ids, double dx, double dy) {
  if (!std::isfinite(dx) || !std::isfinite(dy)) throw InputError(fmt::format("displacement must be finite, got [{}, {}]", dx, dy));
  for (GlobalId g : ids)
    if (model_.particles.index_of.find(g) == IdIndex::none) throw InputError(fmt::format("no particle has id {}", g));
  scripted_change([&] {
    ParticleStore& p = model_.particles;
    for (GlobalId g : ids) {
      const Index i = p.index_of.find(g);
      p.x[i] += dx;
      p.y[i] += dy;
    }
  }, 0.0);
}

void Simulation::refresh() {
  // Velocities edited by hand change K directly; positions change U, booked as work. Masses
  // edited through a view kept from before: the kicks' test for one shared 1/m is made again.
  coefficients_checked_ = false;
  scripted_change([] {}, 0.0);
}

void Simulation::renumber_particles(const std::vector<Index>& order) {
  if (pre_kicked_) throw std::logic_error("renumber_particles between a chained step's passes");
  sync_full_state();
  apply_order(order);  // (renumber refuses an order that is not a permutation, changing nothing)
  sorting_held_ = true;  // (the refresh's rebuild keeps the caller's order)
  struct Release {
    bool& held;
    ~Release() { held = false; }
  } release{sorting_held_};
  scripted_change([] {}, 0.0);  // (U changes by rounding alone: the sums' order)
}

GlobalId Simulation::fastest_particle() const {
  const ParticleStore& p = model_.particles;
  std::size_t best = 0;
  double w = -1;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double v2 = p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k];
    if (v2 > w) { w = v2; best = k; }
  }
  return p.size() > 0 ? p.gid[best] : -1;
}

std::array<double, 3> Simulation::virial_stress(bool include_kinetic) const {
  const ParticleStore& p = model_.particles;
  const BondList& b = model_.bonds;
  const PairList& pl = neighbours_.pairs();
  const double lx = model_.box.length[0], ly = model_.box.length[1];
  double sxx = 0, syy = 0, sxy = 0;
  // Pair term: -sum F_i (x_j - x_i) for a force F_i = s d on i (a tension gives positive stress).
  auto add = [&](double s, double dx, double dy) {
    sxx += s * dx * dx; syy += s * dy * dy; sxy += s * dx * dy;
  };
  for (std::size_t q = 0; q < b.size(); ++q) {
    if (!b.alive(q)) continue;
    const double dx = p.x[b.j[q]] - p.x[b.i[q]] + b.image_x[q] * lx;
    const double dy = p.y[b.j[q]] - p.y[b.i[q]] + b.image_y[q] * ly;
    add(bond_force_factor(b.k(q), b.r0[q], std::sqrt(dx * dx + dy * dy)), dx, dy);
  }
  for (std::size_t q = 0; q < pl.size(); ++q) {
    const double dx = p.x[pl.j[q]] - p.x[pl.i[q]] + pl.image_x[q] * lx;
    const double dy = p.y[pl.j[q]] - p.y[pl.i[q]] + pl.image_y[q] * ly;
    add(repulsion_force_factor(model_.contact_k, pl.r0[q], std::sqrt(dx * dx + dy * dy)), dx, dy);
  }
  if (model_.dem.params.on) {  // the shear springs' part
    const auto d = dem_virial_sum(model_, pl);
    sxx += d[0]; syy += d[1]; sxy += d[2];
  }
  if (include_kinetic)
    for (std::size_t k = 0; k < p.size(); ++k) {
      sxx -= p.mass[k] * p.vx[k] * p.vx[k];
      syy -= p.mass[k] * p.vy[k] * p.vy[k];
      sxy -= p.mass[k] * p.vx[k] * p.vy[k];
    }
  const double area = lx * ly;
  return {sxx / area, syy / area, sxy / area};
}

}  // namespace lsm
