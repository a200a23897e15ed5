#include "lsm/model/packing.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numbers>
#include <numeric>

#include "lsm/core/error.hpp"
#include "lsm/core/random.hpp"

namespace lsm {
namespace {

// Cells of at least `width` over the region; on a walled axis particles pushed past a wall for a
// moment fall in the edge cell.
struct CellGrid {
  std::array<double, 2> lo{}, cell{};
  std::array<int, 2> n{};
  int coord(int a, double p) const {
    return std::clamp(static_cast<int>(std::floor((p - lo[a]) / cell[a])), 0, n[a] - 1);
  }
};

CellGrid make_cells(const std::array<double, 2>& lo, const std::array<double, 2>& len, double width) {
  CellGrid g;
  for (int a = 0; a < 2; ++a) {
    g.n[a] = std::max(1, static_cast<int>(std::floor(len[a] / width)));
    g.lo[a] = lo[a];
    g.cell[a] = len[a] / g.n[a];
  }
  return g;
}

// The soft-disc relaxation: FIRE (Bitzek et al. 2006) on unit masses, with a Verlet list of pairs
// closer than R_i + R_j + skin, rebuilt once the particles may have moved half the skin.
class Relaxation {
 public:
  Relaxation(const PackingSpec& s, std::vector<double>& x, std::vector<double>& y, std::vector<double>& r)
      : s_(s), x_(x), y_(y), r_(r), n_(x.size()) {
    lo_ = {s.region[0], s.region[1]};
    len_ = {s.region[2] - s.region[0], s.region[3] - s.region[1]};
    rmax_ = *std::max_element(r.begin(), r.end());
    rmin_ = *std::min_element(r.begin(), r.end());
    skin_ = 0.6 * rmax_;
    vx_.assign(n_, 0); vy_.assign(n_, 0); fx_.assign(n_, 0); fy_.assign(n_, 0);
  }

  // Relaxes until no overlap exceeds the tolerance, the energy stalls (jammed above the target),
  // or `budget` iterations are spent; returns the iterations used.
  std::int64_t run(std::int64_t budget) {
    std::fill(vx_.begin(), vx_.end(), 0.0);
    std::fill(vy_.begin(), vy_.end(), 0.0);
    build_pairs();
    double energy = forces();
    constexpr double f_inc = 1.1, f_dec = 0.5, alpha0 = 0.1, f_alpha = 0.99;
    constexpr int n_delay = 5;
    double dt = 0.05, alpha = alpha0, moved = 0, energy_before = energy;
    const double dt_max = 0.6, step_cap = 0.1 * rmin_;  // no particle moves more than this per step
    int n_positive = 0;
    std::int64_t it = 0;
    for (; it < budget && max_overlap_ > s_.overlap; ++it) {
      double power = 0, v2 = 0, f2 = 0;
      for (std::size_t k = 0; k < n_; ++k) power += fx_[k] * vx_[k] + fy_[k] * vy_[k];
      if (power > 0) {
        if (++n_positive > n_delay) { dt = std::min(dt * f_inc, dt_max); alpha *= f_alpha; }
      } else {
        n_positive = 0;
        dt = std::max(dt * f_dec, 1e-3);
        alpha = alpha0;
        std::fill(vx_.begin(), vx_.end(), 0.0);
        std::fill(vy_.begin(), vy_.end(), 0.0);
      }
      for (std::size_t k = 0; k < n_; ++k) {
        vx_[k] += dt * fx_[k];
        vy_[k] += dt * fy_[k];
        v2 += vx_[k] * vx_[k] + vy_[k] * vy_[k];
        f2 += fx_[k] * fx_[k] + fy_[k] * fy_[k];
      }
      // FIRE's mixing: turn the velocity towards the force, keeping its size.
      const double mix = f2 > 0 ? alpha * std::sqrt(v2 / f2) : 0.0;
      double fastest = 0;
      for (std::size_t k = 0; k < n_; ++k) {
        vx_[k] = (1 - alpha) * vx_[k] + mix * fx_[k];
        vy_[k] = (1 - alpha) * vy_[k] + mix * fy_[k];
        double step = dt * std::sqrt(vx_[k] * vx_[k] + vy_[k] * vy_[k]);
        if (step > step_cap) {  // the first steps from random positions would fling discs far
          const double c = step_cap / step;
          vx_[k] *= c; vy_[k] *= c; step = step_cap;
        }
        x_[k] += dt * vx_[k];
        y_[k] += dt * vy_[k];
        fastest = std::max(fastest, step);
      }
      moved += fastest;
      if (2.0 * moved > skin_) { build_pairs(); moved = 0; }
      energy = forces();
      // Jammed above the target: the energy stops falling; the caller shrinks the radii.
      if ((it + 1) % 500 == 0) {
        if (energy > 0.9 * energy_before) { ++it; break; }
        energy_before = energy;
      }
    }
    wrap();
    return it;
  }

  double max_overlap() const { return max_overlap_; }
  void scale_radii(double f) {
    for (double& r : r_) r *= f;
    rmax_ *= f;
    rmin_ *= f;
  }

 private:
  void wrap() {
    for (std::size_t k = 0; k < n_; ++k) {
      if (s_.periodic[0]) x_[k] -= len_[0] * std::floor((x_[k] - lo_[0]) / len_[0]);
      if (s_.periodic[1]) y_[k] -= len_[1] * std::floor((y_[k] - lo_[1]) / len_[1]);
    }
  }

  void build_pairs() {
    wrap();
    const CellGrid g = make_cells(lo_, len_, 2 * rmax_ + skin_);
    head_.assign(static_cast<std::size_t>(g.n[0]) * g.n[1], -1);
    next_.assign(n_, -1);
    for (std::size_t k = n_; k-- > 0;) {
      const int c = g.coord(0, x_[k]) + g.n[0] * g.coord(1, y_[k]);
      next_[k] = head_[c];
      head_[c] = static_cast<std::int32_t>(k);
    }
    pi_.clear(); pj_.clear(); ox_.clear(); oy_.clear();
    for (std::size_t ii = 0; ii < n_; ++ii) {
      const auto i = static_cast<std::int32_t>(ii);
      const int cx = g.coord(0, x_[i]), cy = g.coord(1, y_[i]);
      int cells[9], nc = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        int cyy = cy + dy;
        if (cyy < 0 || cyy >= g.n[1]) {
          if (!s_.periodic[1]) continue;
          cyy = (cyy + g.n[1]) % g.n[1];
        }
        for (int dx = -1; dx <= 1; ++dx) {
          int cxx = cx + dx;
          if (cxx < 0 || cxx >= g.n[0]) {
            if (!s_.periodic[0]) continue;
            cxx = (cxx + g.n[0]) % g.n[0];
          }
          const int c = cxx + g.n[0] * cyy;
          if (std::find(cells, cells + nc, c) == cells + nc) cells[nc++] = c;
        }
      }
      for (int q = 0; q < nc; ++q)
        for (std::int32_t j = head_[cells[q]]; j >= 0; j = next_[j]) {
          if (j <= i) continue;
          double dx = x_[j] - x_[i], dy = y_[j] - y_[i];
          const double ox = image(0, dx), oy = image(1, dy);
          dx += ox; dy += oy;
          const double reach = r_[i] + r_[j] + skin_;
          if (dx * dx + dy * dy < reach * reach) {
            pi_.push_back(i); pj_.push_back(j); ox_.push_back(ox); oy_.push_back(oy);
          }
        }
    }
  }

  // The shift that takes separation d along axis a to its nearest periodic image; fixed for a
  // pair between rebuilds, since positions are wrapped only at a rebuild.
  double image(int a, double d) const {
    return s_.periodic[a] ? -len_[a] * std::nearbyint(d / len_[a]) : 0.0;
  }

  // Forces of the overlap energy (unit stiffness); also the largest relative overlap of a pair (a
  // disc standing slightly out of a wall only shapes the block's edge, so walls do not count).
  double forces() {
    std::fill(fx_.begin(), fx_.end(), 0.0);
    std::fill(fy_.begin(), fy_.end(), 0.0);
    double energy = 0, worst = 0;
    for (std::size_t q = 0; q < pi_.size(); ++q) {
      const std::int32_t i = pi_[q], j = pj_[q];
      const double dx = x_[j] - x_[i] + ox_[q], dy = y_[j] - y_[i] + oy_[q];
      const double contact = r_[i] + r_[j], r2 = dx * dx + dy * dy;
      if (r2 >= contact * contact) continue;
      const double r = std::sqrt(r2), overlap = contact - r;
      const double f = r > 0 ? overlap / r : 0.0;
      fx_[i] -= f * dx; fy_[i] -= f * dy;
      fx_[j] += f * dx; fy_[j] += f * dy;
      energy += 0.5 * overlap * overlap;
      worst = std::max(worst, overlap / contact);
    }
    for (int a = 0; a < 2; ++a) {
      if (s_.periodic[a]) continue;
      auto& pos = a == 0 ? x_ : y_;
      auto& force = a == 0 ? fx_ : fy_;
      const double lo = lo_[a], hi = lo_[a] + len_[a];
      for (std::size_t k = 0; k < n_; ++k) {
        const double below = r_[k] - (pos[k] - lo), above = r_[k] - (hi - pos[k]);
        if (below > 0) { force[k] += below; energy += 0.5 * below * below; }
        if (above > 0) { force[k] -= above; energy += 0.5 * above * above; }
      }
    }
    max_overlap_ = worst;
    return energy;
  }

  const PackingSpec& s_;
  std::vector<double>& x_;
  std::vector<double>& y_;
  std::vector<double>& r_;
  std::size_t n_;
  std::array<double, 2> lo_{}, len_{};
  double rmax_ = 0, rmin_ = 0, skin_ = 0, max_overlap_ = INFINITY;
  std::vector<double> vx_, vy_, fx_, fy_, ox_, oy_;  // ox, oy: a pair's image shift
  std::vector<std::int32_t> pi_, pj_, head_, next_;
};

// Reorders the discs along rows of cells `width` high, left to right in each row.
void sort_by_rows(Packing& p, const std::array<double, 4>& region, double width) {
  const std::size_t n = p.x.size();
  const CellGrid g = make_cells({region[0], region[1]}, {region[2] - region[0], region[3] - region[1]}, width);
  std::vector<std::int64_t> key(n);
  for (std::size_t k = 0; k < n; ++k) key[k] = g.coord(1, p.y[k]) * std::int64_t{g.n[0]} + g.coord(0, p.x[k]);
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return key[a] != key[b] ? key[a] < key[b] : p.x[a] < p.x[b];
  });
  auto permute = [&](std::vector<double>& v) {
    std::vector<double> out(n);
    for (std::size_t k = 0; k < n; ++k) out[k] = v[order[k]];
    v = std::move(out);
  };
  permute(p.x); permute(p.y); permute(p.radius);
}

}  // namespace

Packing random_packing(const PackingSpec& s) {
  const double lx = s.region[2] - s.region[0], ly = s.region[3] - s.region[1];
  for (int a = 0; a < 2; ++a)
    if (!s.periodic[a] && (a == 0 ? lx : ly) < 2 * s.radius_max)
      throw InputError(fmt::format("packing.region: {} of {} is narrower than the largest disc ({})",
                                   a == 0 ? "the width" : "the height", a == 0 ? lx : ly, 2 * s.radius_max));
  // Radii, in draw order, until their discs cover the target fraction of the region.
  Packing p;
  const double target = s.solid_fraction * lx * ly;
  double area = 0;
  for (std::uint64_t k = 0; area < target; ++k) {
    const double u = uniform_open(s.seed, RandomStream::packing_radius, k);
    const double r = s.distribution == RadiusDistribution::uniform
                         ? s.radius_min + u * (s.radius_max - s.radius_min)
                         : s.radius_min * std::pow(s.radius_max / s.radius_min, u);
    area += std::numbers::pi * r * r;
    p.radius.push_back(r);
  }
  const std::size_t n = p.radius.size();
  if (n > 50'000'000) throw InputError(fmt::format("packing.region: {} discs is too many", n));
  p.x.resize(n);
  p.y.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double u = uniform_open(s.seed, RandomStream::packing_position, 2 * k);
    const double v = uniform_open(s.seed, RandomStream::packing_position, 2 * k + 1);
    const double r = p.radius[k];
    p.x[k] = s.periodic[0] ? s.region[0] + u * lx : s.region[0] + r + u * (lx - 2 * r);
    p.y[k] = s.periodic[1] ? s.region[1] + v * ly : s.region[1] + r + v * (ly - 2 * r);
  }
  sort_by_rows(p, s.region, 2 * s.radius_max);  // neighbours close in memory for the relaxation
  Relaxation relax(s, p.x, p.y, p.radius);
  // Jammed above the target (the energy stalls with overlaps left): shrink the discs a little and
  // relax again, so the packing ends just below jamming, not far below it.
  for (int round = 0; round < 30; ++round) {
    p.iterations += relax.run(s.max_iterations - p.iterations);
    if (relax.max_overlap() <= s.overlap || p.iterations >= s.max_iterations) break;
    const double f = 1.0 - 0.3 * (relax.max_overlap() - s.overlap);
    relax.scale_radii(f);
    p.shrink *= f;
  }
  p.max_overlap = relax.max_overlap();
  if (p.max_overlap > s.overlap) {
    // Out of iterations: every pair overlaps by at most max_overlap, so radii scaled by this much
    // meet the tolerance exactly (and walls likewise); by much, and the packing is not the one
    // asked for (it filled 0.4% of the region after one iteration, with no word said).
    const double f = (1.0 - p.max_overlap) / (1.0 - s.overlap);
    if (f * f < 0.8) {
      double now = 0;  // the discs' area as they are, before this scaling
      for (double r : p.radius) now += std::numbers::pi * r * r;
      throw InputError(fmt::format("packing.max_iterations: {} iterations left the discs overlapping by up to {:.3g} "
                                   "of their radius: shrunk to packing.overlap they would fill {:.3g} of the region, "
                                   "not the {:.3g} of packing.solid_fraction; raise packing.max_iterations",
                                   s.max_iterations, p.max_overlap, std::max(0.0, f) * std::max(0.0, f) * now / (lx * ly),
                                   s.solid_fraction));
    }
    p.shrink *= f;
    for (double& r : p.radius) r *= f;
    p.max_overlap = s.overlap;
  }
  sort_by_rows(p, s.region, 2 * s.radius_max);
  double covered = 0;
  for (double r : p.radius) covered += std::numbers::pi * r * r;
  p.solid_fraction = covered / (lx * ly);
  return p;
}

}  // namespace lsm
